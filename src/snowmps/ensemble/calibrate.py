"""``snowmps calibrate``: a scenario's unknown parameters fitted to an observed propagation
curve (docs/ensembles.md, "Calibration").

The parameters that a chute experiment or a field event does not give (the switching shear
rate, k, m, phi, c of Eqs. 20-22) are varied over a full-factorial grid, ``--vary
NAME=LO:HI[:N]`` (N values from LO to HI, both included; 3 by default). The grid is written as
an ensemble file (``calibration.toml``) and run with the ensemble machinery (ensemble/run.py:
Dask tasks, finished members skipped on a re-run). Each member's propagation curve
(``front_m`` against ``time_s`` in its timeseries.csv, docs/results.md) is interpolated at the
observed times; the misfit is the root mean square of the differences (m). The best member is
the one of least misfit: the fit is only as fine as the grid, so the result states the grid's
spacing beside the best values. ``calibration.csv`` holds every member's parameters and misfit,
``calibration.json`` the best fit, ``calibration.png`` the curves against the observation and
the misfit against each parameter (the smallest misfit over the other parameters: the
sensitivity).
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..output.atomic import write_text
from ..output.figures import save_figure, write_table
from ..scenario.errors import ScenarioError


@dataclass(frozen=True)
class Axis:
    """One varied field: ``num`` values from ``low`` to ``high``."""

    field: str
    low: float
    high: float
    num: int

    @property
    def step(self) -> float:
        return (self.high - self.low) / (self.num - 1) if self.num > 1 else 0.0


def parse_vary(text: str) -> Axis:
    """``NAME=LO:HI[:N]``; a NAME without a dot is a key of [snow] (friction_angle_deg)."""
    name, eq, spec = text.partition("=")
    parts = spec.split(":")
    if not eq or not name or len(parts) not in (2, 3):
        raise ValueError(f"--vary {text!r}: expected NAME=LO:HI or NAME=LO:HI:N, e.g. "
                         "friction_angle_deg=20:28:5")
    try:
        low, high = float(parts[0]), float(parts[1])
        num = int(parts[2]) if len(parts) == 3 else 3
    except ValueError:
        raise ValueError(f"--vary {text!r}: LO and HI must be numbers and N a whole "
                         "number") from None
    if not (math.isfinite(low) and math.isfinite(high) and high > low):
        raise ValueError(f"--vary {text!r}: needs finite LO < HI")
    if num < 2:
        raise ValueError(f"--vary {text!r}: N must be at least 2")
    return Axis(name if "." in name else f"snow.{name}", low, high, num)


def read_observed(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """An observed propagation curve: a CSV with the columns ``time_s`` and ``front_m`` (the
    propagation distance as snowmps measures it: docs/results.md), times increasing."""
    path = Path(path)
    try:
        with open(path, newline="") as f:
            rows = list(csv.DictReader(f))
    except OSError as e:
        raise ValueError(f"--observed {path}: cannot read ({e.strerror or e})") from None
    if not rows or not {"time_s", "front_m"} <= set(rows[0]):
        raise ValueError(f"--observed {path}: needs a header with the columns time_s and "
                         "front_m and at least two rows")
    try:
        t = np.array([float(r["time_s"]) for r in rows])
        x = np.array([float(r["front_m"]) for r in rows])
    except (TypeError, ValueError):
        raise ValueError(f"--observed {path}: time_s and front_m must be numbers") from None
    if len(t) < 2 or not (np.isfinite(t).all() and np.isfinite(x).all()):
        raise ValueError(f"--observed {path}: needs at least two rows of finite numbers")
    if not (np.diff(t) > 0).all() or t[0] < 0:
        raise ValueError(f"--observed {path}: time_s must be >= 0 and increasing")
    return t, x


def ensemble_text(name: str, base: str, axes: list[Axis], sets: dict) -> str:
    """The calibration grid as an ensemble file (ensemble/schema.py)."""
    lines = ["# written by snowmps calibrate", "[ensemble]", f"name = {json.dumps(name)}",
             f"base = {json.dumps(base)}"]
    if sets:
        lines.append("set = { " + ", ".join(f"{k} = {json.dumps(v)}" for k, v in sets.items())
                     + " }")
    for a in axes:
        lines += ["", "[[ensemble.vary]]", f"field = {json.dumps(a.field)}",
                  f"range = {{ start = {a.low!r}, stop = {a.high!r}, num = {a.num} }}"]
    return "\n".join(lines) + "\n"


def member_curve(folder: Path) -> tuple[np.ndarray, np.ndarray]:
    """(time_s, front_m) of a finished member's timeseries.csv."""
    with open(Path(folder) / "timeseries.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    t = np.array([float(r["time_s"]) for r in rows])
    x = np.array([float(r["front_m"]) for r in rows])
    keep = np.isfinite(x)
    return t[keep], x[keep]


def misfit(t_sim, x_sim, t_obs, x_obs) -> float:
    """RMS (m) of the simulated front at the observed times minus the observed front; inf when
    the run does not cover the observation."""
    if len(t_sim) < 2 or t_sim[-1] < t_obs[-1] - 1e-9:
        return math.inf
    return float(np.sqrt(np.mean((np.interp(t_obs, t_sim, x_sim) - x_obs) ** 2)))


def calibrate(scenario: str, observed: str | Path, axes: list[Axis], out: str | Path, *,
              sets: dict | None = None, workers: int | None = None,
              threads: int | None = None, log=None, figure: bool = True) -> dict:
    """Run the grid and fit it (module docstring); returns what calibration.json holds."""
    from .expand import expand
    from .run import run_ensemble

    t_obs, x_obs = read_observed(observed)
    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    sets = dict(sets or {})
    sets.setdefault("end_time_s", float(t_obs[-1]))
    base = str(Path(scenario).resolve()) if Path(scenario).is_file() else scenario
    path = out / "calibration.toml"
    write_text(path, ensemble_text(f"calibrate-{Path(scenario).stem}", base, axes, sets))
    plan = expand(path)
    rec = run_ensemble(plan, out, workers=workers, threads=threads, log=log)
    rows = []
    for m, r in zip(plan.members, rec["members"]):
        done = r["status"] in ("finished", "skipped")
        curve = member_curve(Path(r["folder"])) if done else (np.zeros(0), np.zeros(0))
        rows.append(dict(member=m.index, id=m.id, status=r["status"],
                         **{a.field: m.parameters[a.field] for a in axes},
                         misfit_m=misfit(*curve, t_obs, x_obs), curve=curve))
    fitted = [r for r in rows if math.isfinite(r["misfit_m"])]
    if not fitted:
        raise ScenarioError(f"calibrate: no member covers the observation (to "
                            f"{t_obs[-1]:g} s); see {out}/ensemble.json")
    best = min(fitted, key=lambda r: r["misfit_m"])
    head = ["member", "id", "status"] + [a.field for a in axes] + ["misfit_m"]
    write_table(out / "calibration.csv", head, [[r[k] for k in head] for r in rows])
    result = dict(scenario=scenario, observed=str(observed), members=len(rows),
                  fitted=len(fitted), misfit_m=best["misfit_m"], best_member=best["id"],
                  best={a.field: best[a.field] for a in axes},
                  grid_step={a.field: a.step for a in axes},
                  observed_span_m=float(x_obs.max() - x_obs.min()))
    write_text(out / "calibration.json", json.dumps(result, indent=2))
    if figure:
        _figure(out / "calibration.png", rows, best, axes, t_obs, x_obs)
    return result


def _figure(path, rows, best, axes, t_obs, x_obs) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 1 + len(axes), figsize=(5 * (1 + len(axes)), 4))
    ax = np.atleast_1d(ax)
    for r in rows:
        if len(r["curve"][0]):
            ax[0].plot(*r["curve"], color="C0" if r is best else "0.75",
                       lw=2 if r is best else 0.8, zorder=3 if r is best else 1)
    ax[0].plot(t_obs, x_obs, "ko", ms=4, label="observed")
    ax[0].plot([], [], color="C0", lw=2, label="best member")
    ax[0].set_xlabel("time (s)")
    ax[0].set_ylabel("propagation distance (m)")
    ax[0].legend()
    for a, axis in zip(ax[1:], axes):
        values = sorted({r[axis.field] for r in rows})
        least = [min((r["misfit_m"] for r in rows if r[axis.field] == v), default=np.nan)
                 for v in values]
        a.plot(values, least, "o-")
        a.axvline(best[axis.field], color="C3", ls=":")
        a.set_xlabel(axis.field)
        a.set_ylabel("smallest misfit (m RMS)")
    save_figure(fig, path)
    plt.close(fig)
