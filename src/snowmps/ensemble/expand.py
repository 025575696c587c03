"""An ensemble file -> its members: validated scenarios, each with a content hash as its id.

Members are the full factorial product of the release options and the ``values``/``range``
fields, each crossed with the ``n`` points drawn jointly for the ``sample`` fields. In order:
release option (outermost), the factorial fields in file order, then the sample points.

A member's scenario is built as: base scenario (all fields, defaults included) <- ``set`` <-
release option <- varied values; then validated by the scenario schema, so that a bad value
is reported with the member and the field. Data paths (DEM, release shapefiles) are made
absolute, relative to the file that names them, so that the member is complete in itself.

The member id is the first 16 hex digits of the SHA-256 of the resolved scenario as canonical
JSON: the same physics gives the same id whichever ensemble file (or order of fields) made it,
and a re-run finds the member's finished results under ``members/ID``.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from pydantic import ValidationError

from ..scenario.paths import resolve_path
from ..scenario.load import (ScenarioError, format_errors, load_scenario, parse_scenario,
                             read_toml, scenario_path, shipped_names, shipped_path)
from ..scenario.schema import Scenario
from .schema import MAX_MEMBERS, Ensemble, EnsembleFile


@dataclass(frozen=True)
class Member:
    index: int
    id: str
    parameters: dict  # varied field -> value; "release" -> the release option's name
    scenario: Scenario

    def scenario_data(self) -> dict:
        return self.scenario.model_dump(mode="json", exclude_none=True)

    def label(self) -> str:
        return _label(self.parameters)


@dataclass
class Plan:
    """An expanded ensemble: the validated file and its members, in order."""

    spec: Ensemble
    source: Path  # the ensemble file
    base_path: Path  # the base scenario file
    members: list[Member]
    parameters: list[str] = field(default_factory=list)  # the varied columns, in order
    shape: dict = field(default_factory=dict)  # releases, factorial, samples


def _short(v) -> str:
    return f"{v:.6g}" if isinstance(v, float) else str(v)


def _label(parameters: dict) -> str:
    return ", ".join(f"{k}={_short(v)}" for k, v in parameters.items()) or "base"


def member_id(sc: Scenario) -> str:
    """First 16 hex digits of the SHA-256 of the resolved scenario (sorted JSON), name and
    description left out: the same physics gets the same id whatever it is called."""
    data = sc.model_dump(mode="json", exclude={"name", "description"})
    text = json.dumps(data, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def builtin_names() -> list[str]:
    return shipped_names("ensembles")


def ensemble_path(name_or_path: str | Path) -> Path:
    """A file path, or the shipped ensemble file of that name (src/snowmps/ensembles)."""
    return shipped_path(name_or_path, "ensembles", "ensemble")


def is_ensemble_file(name: str | Path) -> bool:
    """A readable TOML file (or built-in ensemble name) with a top-level [ensemble] table;
    anything else is left to the scenario reader and its errors."""
    try:
        p = ensemble_path(name)
        return p.is_file() and "ensemble" in read_toml(p)
    except ScenarioError:
        return False


def load_ensemble(path: str | Path) -> Ensemble:
    path = Path(path)
    try:
        return EnsembleFile.model_validate(read_toml(path)).ensemble
    except ValidationError as e:
        raise ScenarioError(format_errors(str(path), e)) from None


def _base_path(spec: Ensemble, folder: Path) -> Path:
    candidate = folder / spec.base
    if spec.base.endswith(".toml") or candidate.exists():
        return candidate
    return scenario_path(spec.base)  # a built-in name, or a clear error listing them


def _merge(target, changes, where: str):
    """Deep merge ``changes`` into ``target`` (in place): tables merge, values replace; a table
    whose keys are list indices edits those items of a list; missing tables are created (the
    schema then rejects unknown names), missing list items are an error."""
    for k, v in changes.items():
        here = f"{where}.{k}" if where else k
        if isinstance(target, list):
            if not (k.isdigit() and int(k) < len(target)):
                raise KeyError(f"{here}: no item {k} (the list has {len(target)})")
            k = int(k)
        old = target[k] if isinstance(target, list) or k in target else None
        if isinstance(v, dict) and isinstance(old, (dict, list)):
            _merge(old, v, here)
        elif isinstance(v, dict) and old is not None:
            raise KeyError(f"{here}: not a table or list")
        else:
            target[k] = copy.deepcopy(v)


def _set_path(data: dict, path: str, value) -> None:
    """Set the dotted ``path`` (list items by index) in a scenario dict, as ``set`` would."""
    for k in reversed(path.split(".")):
        value = {k: value}
    _merge(data, value, "")


def _absolute_paths(data: dict, folder: Path) -> None:
    """Data paths (terrain.path, release.N.path, cover.path, obstacles.N.path) relative to
    ``folder`` -> absolute, so that every worker finds them whatever its working folder."""
    items = ([data.get("terrain") or {}] + list(data.get("release") or [])
             + [data.get("cover") or {}] + list(data.get("obstacles") or []))
    for item in items:
        if isinstance(item, dict) and isinstance(item.get("path"), str):
            item["path"] = str(resolve_path(item["path"], folder).resolve())


def _axis_values(v) -> list:
    if v.kind == "values":
        return list(v.values)
    r = v.range
    # 15 significant digits: 0.1 * 3 from linspace is 0.3, the value a user would write,
    # so a range and a list of the same values give the same member ids
    return [float(f"{x:.15g}") for x in np.linspace(r.start, r.stop, r.num)]


def draw_samples(method: str, n: int, seed: int, lows, highs) -> np.ndarray:
    """(n, d) points in the box [lows, highs]: a Latin hypercube (scipy.stats.qmc, one point
    in each of n strata of every axis) or independent uniform draws; the seed fixes them."""
    d = len(lows)
    if method == "latin_hypercube":
        from scipy.stats import qmc

        try:
            unit = qmc.LatinHypercube(d, rng=seed).random(n)
        except TypeError:  # scipy < 1.15 names it seed
            unit = qmc.LatinHypercube(d, seed=seed).random(n)
    else:
        unit = np.random.default_rng(seed).random((n, d))
    lows, highs = np.asarray(lows, float), np.asarray(highs, float)
    return lows + unit * (highs - lows)


def _check_rules(spec: Ensemble, src: str) -> None:
    seen = {}
    for k, v in enumerate(spec.vary):
        if v.field in seen:
            raise ScenarioError(f"{src}: ensemble.vary.{k}.field: {v.field} already varies in "
                                f"ensemble.vary.{seen[v.field]}")
        seen[v.field] = k
    sampled = [k for k, v in enumerate(spec.vary) if v.kind == "sample"]
    if sampled and spec.sampling is None:
        raise ScenarioError(f"{src}: ensemble.sampling: ensemble.vary.{sampled[0]} is sampled; "
                            "add [ensemble.sampling] with n and seed")
    if spec.sampling is not None and not sampled:
        raise ScenarioError(f"{src}: ensemble.sampling: given, but no ensemble.vary entry "
                            "has sample = {low, high}")
    names = [r.name for r in spec.releases]
    for k, n in enumerate(names):
        if names.index(n) != k:
            raise ScenarioError(f"{src}: ensemble.releases.{k}.name: {n!r} is used twice")


def expand(path: str | Path) -> Plan:
    """Read, validate and expand an ensemble file (ScenarioError: one line naming the field,
    or the member and the field)."""
    path = ensemble_path(path)
    spec = load_ensemble(path)
    src = str(path)
    _check_rules(spec, src)
    folder = path.parent
    base_path = _base_path(spec, folder)
    base = load_scenario(base_path).model_dump(mode="json", exclude_none=True)
    _absolute_paths(base, base_path.parent)
    try:
        _merge(base, spec.set, "")
    except KeyError as e:
        raise ScenarioError(f"{src}: ensemble.set.{e.args[0]}") from None
    _absolute_paths(base, folder)
    parse_scenario(base, f"{src}: base + ensemble.set")  # errors of set, before any member

    # (name, release list) per release option; (None, None): the base's release
    options = [(r.name, [x.model_dump(mode="json", exclude_none=True) for x in r.release])
               for r in spec.releases] or [(None, None)]
    factorial = [v for v in spec.vary if v.kind != "sample"]
    sampled = [v for v in spec.vary if v.kind == "sample"]
    grids = [_axis_values(v) for v in factorial]
    points = [()]
    if sampled:
        s = spec.sampling
        points = [tuple(float(x) for x in p) for p in draw_samples(
            s.method, s.n, s.seed, [v.sample.low for v in sampled],
            [v.sample.high for v in sampled])]
    n_factorial = math.prod(len(g) for g in grids)
    count = len(options) * n_factorial * len(points)
    if count > MAX_MEMBERS:
        raise ScenarioError(f"{src}: ensemble: {count:,} members, more than {MAX_MEMBERS:,}")

    members, ids = [], {}
    fields = [v.field for v in factorial] + [v.field for v in sampled]
    for name, release in options:
        for combo in itertools.product(*grids):
            for point in points:
                data = copy.deepcopy(base)
                if release is not None:
                    data["release"] = copy.deepcopy(release)
                params = {} if name is None else {"release": name}
                for f, value in zip(fields, combo + point):
                    try:
                        _set_path(data, f, value)
                    except KeyError as e:
                        n = [v.field for v in spec.vary].index(f)
                        raise ScenarioError(f"{src}: ensemble.vary.{n}.field: {e.args[0]}"
                                            + (f" (release option {name})" if name else "")
                                            ) from None
                    params[f] = value
                _absolute_paths(data, folder)
                index = len(members)
                label = _label(params)
                sc = parse_scenario(data, f"{src}: member {index} ({label})")
                mid = member_id(sc)
                if mid in ids:
                    raise ScenarioError(f"{src}: members {ids[mid]} and {index} are the same "
                                        f"scenario ({label}); remove the repeated value")
                ids[mid] = index
                members.append(Member(index, mid, params, sc))
    columns = (["release"] if spec.releases else []) + fields
    return Plan(spec, path, base_path, members, columns,
                dict(releases=len(options), factorial=n_factorial, samples=len(points)))
