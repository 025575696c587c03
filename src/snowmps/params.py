"""Declared parameters: a dataclass field with its range, unit and documentation, checked when
the dataclass is made (a leaf module: the settings groups, the rheology and Eq. 23's
thresholds declare their parameters with it, and the scenario schema reads the same
declarations, so a range is written once; snowmps/settings.py)."""

from __future__ import annotations

import math
from dataclasses import MISSING, dataclass, field, fields

import numpy as np


@dataclass(frozen=True)
class Param:
    """One parameter's declaration (see :func:`param`)."""

    doc: str
    unit: str = ""
    lo: float | None = None  # lowest value
    lo_open: bool = False  # the lowest value itself is excluded
    hi: float | None = None
    hi_open: bool = False
    choices: tuple | None = None  # the valid values of a named choice
    integer: bool = False
    optional: bool = False  # None is valid (meaning documented in ``doc``)
    key: str | None = None  # its key in a scenario table, when that differs from the name
    label: str | None = None  # its name in messages, when that differs from the field's

    def range_text(self) -> str:
        if self.choices is not None:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        lo = "-inf" if self.lo is None else f"{self.lo:g}"
        hi = "inf" if self.hi is None else f"{self.hi:g}"
        left = "(" if self.lo is None or self.lo_open else "["
        right = ")" if self.hi is None or self.hi_open else "]"
        return f"in {left}{lo}, {hi}{right}" + (f" {self.unit}" if self.unit else "")

    def check(self, name: str, value):
        """``value`` normalised (a float, an int, a bool or a choice), or a ValueError that names
        ``name`` and what would be valid; NaN and infinities never pass a range."""
        if value is None:
            if self.optional:
                return None
            raise ValueError(f"{name} must be {self.range_text()}, got None")
        if self.choices is not None:
            # True == 1 in Python: a flag matches only the flags, a number only the numbers
            matches = [c for c in self.choices if c == value
                       and isinstance(c, bool) == isinstance(value, (bool, np.bool_))]
            if not matches:
                raise ValueError(f"{name} must be {self.range_text()}, got {value!r}")
            return matches[0]
        if isinstance(value, bool) or isinstance(value, (str, bytes)):
            raise ValueError(f"{name} must be a number {self.range_text()}, got {value!r}")
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a number {self.range_text()}, "
                             f"got {value!r}") from None
        if self.integer and not (math.isfinite(v) and v == int(v)):
            raise ValueError(f"{name} must be a whole number {self.range_text()}, "
                             f"got {value!r}")
        inside = not math.isnan(v)
        if self.lo is not None:
            inside = inside and (v > self.lo if self.lo_open else v >= self.lo)
        if self.hi is not None:
            inside = inside and (v < self.hi if self.hi_open else v <= self.hi)
        if self.lo is None or self.hi is None:
            inside = inside and math.isfinite(v)
        if not inside:
            raise ValueError(f"{name} must be {self.range_text()}, got {value!r}")
        return int(v) if self.integer else v


def param(default, doc: str, **declaration):
    """A dataclass field with its :class:`Param` declaration (keywords as in Param)."""
    return field(default=default, metadata={"param": Param(doc, **declaration)})


def flag(default: bool, doc: str, key: str | None = None):
    """A boolean setting."""
    return field(default=default, metadata={"param": Param(doc, choices=(False, True),
                                                           key=key)})


def declarations(group) -> dict:
    """name -> (Param, default) of a group class or instance, in declaration order."""
    out = {}
    for f in fields(group):
        if "param" in f.metadata:
            default = None if f.default is MISSING else f.default
            out[f.name] = (f.metadata["param"], default)
    return out


class Settings:
    """Base of the groups: every declared field is checked (and normalised) when made."""

    def __post_init__(self) -> None:
        for name, (p, _) in declarations(self).items():
            object.__setattr__(self, name, p.check(p.label or name, getattr(self, name)))

    def as_dict(self) -> dict:
        return {f.name: getattr(self, f.name) for f in fields(self)}


def scenario_key(name: str, p: Param) -> str:
    """The parameter's key in a scenario table."""
    return p.key or name
