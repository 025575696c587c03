"""The reproducibility record of a run folder (issue 7): what it takes to repeat the run.

``run.json`` holds the command line and working folder, the versions of snowmps, Python and
every dependency snowmps declares, the platform, the thread settings (runs are bitwise
reproducible at a fixed numba thread count), the case's parameters and the frozen model.
A run built from a scenario also gets ``scenario.toml``: the scenario as resolved, every
default filled in and data paths made absolute, so ``snowmps run RUN/scenario.toml`` repeats
the run (tests/test_record.py checks that it does, bit for bit).
"""

from __future__ import annotations

import json
import os
import platform
import re
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path

from .atomic import write_text

THREAD_VARIABLES = ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS",
                    "MKL_NUM_THREADS")


def versions() -> dict:
    """snowmps, Python and each declared dependency (extras excluded) with its version."""
    from .. import __version__

    out = {"snowmps": __version__, "python": platform.python_version()}
    for req in metadata.requires("snowmps") or []:
        if "extra ==" in req:
            continue
        name = re.split(r"[<>=!~;\[ ]", req, maxsplit=1)[0]
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


def _without_none(value):
    """TOML has no null: drop the unset optional fields (they mean "the default")."""
    if isinstance(value, dict):
        return {k: _without_none(v) for k, v in value.items() if v is not None}
    if isinstance(value, list):
        return [_without_none(v) for v in value]
    return value


def write_record(out_dir: Path, case, model, command: list[str]) -> None:
    import numba

    record = {
        "started_utc": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "command": command,
        "cwd": os.getcwd(),
        "versions": versions(),
        "platform": platform.platform(),
        "numba_threads": numba.get_num_threads(),
        "environment": {k: os.environ.get(k) for k in THREAD_VARIABLES},
        "case": case.name,
        "parameters": case.parameters,
        "model": model.as_dict(),
    }
    write_text(out_dir / "run.json", json.dumps(record, indent=2, default=str))
    scenario = case.parameters.get("scenario")
    if scenario is not None:
        write_text(out_dir / "scenario.toml", scenario_toml(
            scenario, "the resolved scenario of this run (defaults filled in, paths "
                      "absolute): snowmps run this file to repeat it"))


def scenario_toml(data: dict, header: str = "") -> str:
    """A scenario (plain data) as TOML text, ``header`` as comment lines. tomli-w writes
    floats with repr, the shortest text that reads back to the same double, so the file
    gives the scenario's values bit for bit."""
    import tomli_w

    comments = "".join(f"# {line}\n" for line in header.splitlines())
    return comments + tomli_w.dumps(_without_none(data))
