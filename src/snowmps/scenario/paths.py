"""Where a scenario's data files are found (a leaf module: nothing here builds anything).

A relative path in a scenario (``terrain.path``, ``release.N.path``, ``cover.path``,
``obstacles.N.path``) is looked up, in this order, in

1. the scenario file's own folder (a user's scenario beside the user's DEM; for a scenario
   given as data, without a file, the working folder),
2. the package's data folder, ``snowmps/data`` (the inputs of the shipped scenarios, each
   folder with its licence: ``snowmps/data/README.md``),
3. ``$SNOWMPS_DATA``, when it is set (a folder of the user's own data sets).

An absolute path is taken as it is. A file found nowhere is one ScenarioError naming the
field and every place that was searched.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path

from .errors import ScenarioError


def package_data() -> Path:
    """The folder of the data that ships with the package (``snowmps/data``)."""
    return Path(str(resources.files("snowmps") / "data"))


def search_roots(base_dir: Path | None) -> list[Path]:
    """The folders a relative data path is looked up in, in order (module docstring)."""
    roots = [Path(base_dir) if base_dir is not None else Path.cwd(), package_data()]
    if os.environ.get("SNOWMPS_DATA"):
        roots.append(Path(os.environ["SNOWMPS_DATA"]))
    return roots


def resolve_path(name: str, base_dir: Path | None, what: str = "path") -> Path:
    """The file a scenario's data path ``name`` refers to; ``what`` names the field in the
    error raised when it is found nowhere."""
    p = Path(name)
    places = [p] if p.is_absolute() else [root / p for root in search_roots(base_dir)]
    for place in places:
        if place.is_file():
            return place
    if p.is_absolute():
        raise ScenarioError(f"{what}: {p} not found")
    raise ScenarioError(f"{what}: {name} not found; looked in "
                        + ", ".join(str(root) for root in search_roots(base_dir)))
