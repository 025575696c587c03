"""Reading scenario files: TOML -> :class:`Scenario`, every problem as one clear line."""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path

from pydantic import ValidationError

from .errors import ScenarioError
from .schema import Scenario, type_tags


def shipped_names(folder: str = "scenarios") -> list[str]:
    """Names of the TOML files shipped in the package folder ``folder``."""
    root = resources.files("snowmps") / folder
    return sorted(p.name[:-5] for p in root.iterdir() if p.name.endswith(".toml"))


def shipped_path(name_or_path, folder: str = "scenarios", what: str = "scenario") -> Path:
    """A file path, or the file of that name shipped in the package folder ``folder``."""
    p = Path(name_or_path)
    if p.suffix == ".toml" or p.exists():
        return p
    candidate = resources.files("snowmps") / folder / f"{name_or_path}.toml"
    if candidate.is_file():
        return Path(str(candidate))
    raise ScenarioError(f"no {what} file or built-in {what} {str(name_or_path)!r}; built-in: "
                        f"{', '.join(shipped_names(folder))}")


def builtin_names() -> list[str]:
    return shipped_names("scenarios")


def scenario_path(name_or_path: str) -> Path:
    """A file path, or the shipped scenario of that name."""
    return shipped_path(name_or_path, "scenarios", "scenario")


def read_toml(path: Path) -> dict:
    """The TOML file's data; unreadable or invalid is a ScenarioError naming the file."""
    try:
        return tomllib.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ScenarioError(f"{path}: file not found") from None
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(f"{path}: cannot read ({e})") from None
    except tomllib.TOMLDecodeError as e:
        raise ScenarioError(f"{path}: not valid TOML ({e})") from None


def _where(loc) -> str:
    tags = type_tags()
    return ".".join(str(x) for x in loc if not (isinstance(x, str) and x in tags))


def format_errors(source: str, error: ValidationError) -> str:
    parts = []
    for e in error.errors():
        field = _where(e["loc"]) or "(top level)"
        msg = e["msg"]
        if e["type"] == "extra_forbidden":
            msg = "unknown key (misspelled?)"
        elif "input" in e and e["type"] not in ("missing",):
            msg += f" (got {e['input']!r})"
        parts.append(f"{field}: {msg}")
    return f"{source}: " + "; ".join(parts)


def parse_scenario(data: dict, source: str = "scenario") -> Scenario:
    try:
        return Scenario.model_validate(data)
    except ValidationError as e:
        raise ScenarioError(format_errors(source, e)) from None


def load_scenario(name_or_path: str) -> Scenario:
    path = scenario_path(str(name_or_path))
    return parse_scenario(read_toml(path), str(path))
