"""What the command lines share: the usage error, argument parsers for numbers, and the check
that an output folder can be written (cli.py and ensemble/cli.py)."""

from __future__ import annotations

import argparse
import math
from pathlib import Path


class UsageError(Exception):
    pass


def _finite_number(name, least: float, strict: bool):
    """argparse type: a finite float above ``least`` (or at least it, when not ``strict``)."""
    bound = f"{'>' if strict else '>='} {least:g}"

    def parse(text):
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if not (math.isfinite(value) and (value > least if strict else value >= least)):
            raise argparse.ArgumentTypeError(f"{name} must be a finite number {bound}, got {text}")
        return value
    return parse


def positive(name):
    return _finite_number(name, 0.0, strict=True)


def non_negative(name):
    return _finite_number(name, 0.0, strict=False)


def check_writable(folder: Path) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / ".snowmps-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as e:
        raise UsageError(f"output folder {folder} is not writable: {e.strerror}") from None


def count(name):
    def parse(text):
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a whole number, got "
                                             f"{text!r}") from None
        if value < 1:
            raise argparse.ArgumentTypeError(f"{name} must be >= 1, got {text}")
        return value
    return parse
