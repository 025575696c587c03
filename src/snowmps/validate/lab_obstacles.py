"""Validation: the paper's four chute experiments with their obstacles, as measured outcomes
(Saito et al. 2012, section 4 "artificial slope", Figs. 12-17).

Each of the shipped scenarios ``lab-slope-only``, ``lab-stakes-0.02``, ``lab-stakes-0.04``
and ``lab-notched-board`` is run in 3D as the scenario defines it (its snow, its numerics, its
walls; only l0, the end time and, for comparisons, the wall model can be changed here), for
5 s or until the snow has been at rest for the scenario's ``stop_at_rest_s``. Each run is an
ordinary run folder (``snowmps run`` writes the same), and every outcome is read back from
its files, so that a run made elsewhere, or one of the long runs made one at a time
(``--only``), is analysed the same way:

- the propagation curve (``timeseries.csv``: the 99th percentile of the snow's x) and the
  runout (its largest value);
- the deposit map (the snow of the last snapshot, in plan);
- per obstacle, the snow *retained* upstream of it (between the foot of the slope and the
  obstacle's upstream face) and the snow that *passed* it, at 1, 2, 3, 4 and 5 s, as mass
  and as a fraction of the release's mass (``diagnostics.retention_masses``, the count the
  run itself makes for summary.json, here on each snapshot); and the snow it *holds*
  (:func:`add_held`): all the snow upstream of its face less the same count in the run
  without obstacles at the same time, which takes in the snow that the obstacle's deposit
  holds back up the slope (at l0 = 4 cm a third of the release and more) and leaves out
  the snow that has not arrived yet;
- the peak pressure force on the obstacle (``obstacle_forces.csv``);
- the time at which the snow comes to rest: from when its kinetic energy stays below the
  scenario's ``rest_fraction`` (0.1 %) of its peak to the end of the run.

The paper's statements, as numbers (issue 23; docs/validation.md, "The lab obstacles"):

1. with 0.02 m stakes snow first deposits above them; with 0.04 m stakes almost none stays:
   at 2 s the 0.02 m stakes hold at least ``SEVERAL`` (3) times the mass the 0.04 m stakes
   hold, and a nonzero mass;
2. at 5 s the 0.04 m stakes hold less than 10 % of the release, the snow having reached
   them (its runout beyond their face) and come down: in the run without obstacles at most
   10 % of the release is still on the slope at 5 s (else a slow avalanche would pass it
   by holding nothing);
3. on the notched board the deposit drains from its edges: the mass it holds at 5 s (or at
   rest) is at most 90 % of its peak.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..diagnostics import retention_masses
from ..output.timeseries import read_timeseries
from .common import ValidationResult, save_figure, write_result, write_table

SCENARIOS = ("lab-slope-only", "lab-stakes-0.02", "lab-stakes-0.04", "lab-notched-board")
STANDARD = dict(spacing=0.01, end_time=5.0)  # the paper's l0 (Table 2) and its 5 s
TIMES = (1.0, 2.0, 3.0, 4.0, 5.0)
SEVERAL = 3.0  # "several times": at least three
FEW = 0.10  # the 0.04 m stakes at 5 s: "almost no snow remains"
DRAINED = 0.90  # the board at the end: at most this fraction of its peak
ARRIVED = 0.10  # statement 2 is judged once, without obstacles, at most this is on the slope


def run_folder(out_dir: Path, spacing: float, scenario: str) -> Path:
    """Where the run of ``scenario`` at l0 = ``spacing`` lives: out_dir/l0-<spacing>/<name>."""
    return Path(out_dir) / f"l0-{spacing:g}" / scenario


def run(dim: int, out_dir: Path, spacing: float | None = None, end_time: float | None = None,
        progress: bool = True, only=None, wall_model: str | None = None) -> ValidationResult:
    """Run (or reuse) the scenarios at l0 = ``spacing`` and check the paper's statements.

    ``only``: run just these scenarios, then analyse every finished run of the four there is.
    A run folder whose summary.json says it finished at this l0, end time and wall model is
    reused, not run again."""
    if dim != 3:
        raise ValueError("lab-obstacles is a 3D validation (dim = 3): obstacles need a width")
    l0 = STANDARD["spacing"] if spacing is None else spacing
    t_end = STANDARD["end_time"] if end_time is None else end_time
    unknown = sorted(set(only or ()) - set(SCENARIOS))
    if unknown:
        raise ValueError(f"--only: unknown scenario {unknown[0]!r}; valid: {', '.join(SCENARIOS)}")
    for name in only or SCENARIOS:
        folder = run_folder(out_dir, l0, name)
        if not finished(folder, l0, t_end, wall_model):
            _run_scenario(name, folder, l0, t_end, wall_model, progress)
    outcomes = outcomes_of(out_dir, l0, t_end, wall_model)
    errors, criteria, passed = statements(outcomes)
    out = Path(out_dir) / f"l0-{l0:g}"
    write_table(out / "lab_obstacles.csv", TABLE_HEADER, table_rows(outcomes))
    _figure(out / "lab_obstacles.png", outcomes)
    extra = dict(spacing=l0, end_time=t_end, wall_model=wall_model or "scenario's",
                 scenarios={name: _brief(o) for name, o in outcomes.items()},
                 missing=[name for name in SCENARIOS if name not in outcomes])
    result = ValidationResult("lab-obstacles", passed, errors, criteria,
                              figure=str(out / "lab_obstacles.png"),
                              table=str(out / "lab_obstacles.csv"), extra=extra)
    write_result(out, result)
    return result


def _scenario(name: str, spacing: float, end_time: float, wall_model: str | None):
    from ..scenario import load_scenario
    from ..scenario.load import parse_scenario

    data = load_scenario(name).model_dump(mode="json", exclude_none=True)
    data.update(spacing_m=spacing, end_time_s=end_time)
    if wall_model is not None:
        data.setdefault("numerics", {})["walls"] = wall_model
    return parse_scenario(data, name)


def _run_scenario(name, folder, spacing, end_time, wall_model, progress) -> None:
    from ..scenario import scenario_path
    from ..scenario.build import build_case
    from ..simulation import Simulation

    case = build_case(_scenario(name, spacing, end_time, wall_model),
                      scenario_path(name).parent)
    Simulation(case, folder, progress=progress).run()


def finished(folder: Path, spacing: float, end_time: float, wall_model: str | None) -> bool:
    """Whether ``folder`` holds a finished run of its scenario exactly as this validation runs
    it: the shipped scenario at this l0 and end time (and wall model, where one is asked for),
    every other setting as shipped; a run with a changed setting is not taken for it."""
    path = Path(folder) / "summary.json"
    if not path.is_file():
        return False
    s = json.loads(path.read_text())
    ran = s["parameters"]["scenario"]
    if s.get("status") != "finished" or ran.get("name") not in SCENARIOS:
        return False
    return ran == _scenario(ran["name"], spacing, end_time, wall_model).model_dump(mode="json")


def analyse(folder: Path) -> dict:
    """The outcomes of one finished run folder (module docstring)."""
    from ..plots.common import read_frame, snapshot_index

    folder = Path(folder)
    summary = json.loads((folder / "summary.json").read_text())
    params = summary["parameters"]
    sc = params["scenario"]
    mb = summary["mass_balance"]
    mass = mb["particle_mass_kg"]
    release = mb["initial_moving"] * mass
    names = list(summary.get("obstacles") or {})
    toe = params.get("runout_start_x_m", -np.inf)
    index = snapshot_index(folder)
    times = np.array([t for t, _ in index])
    first = read_frame(index[0][1])
    extents = _extents(folder, sc["numerics"]["walls"], first, len(names))
    # the snapshots one at a time (at 1 cm a particle-wall snapshot is 188,000 points): of
    # each only the snow's coordinates are kept, whole only those drawn (1-4 s, the last)
    drawn = {t: int(np.argmin(np.abs(times - t))) for t in TIMES[:4] if t <= times[-1] + 1e-6}
    retained = np.zeros((len(times), len(names)))
    passed = np.zeros_like(retained)
    on_slope = np.zeros(len(times))  # upstream of the toe: not arrived, or held up the slope
    snow_x, bodies = [], dict.fromkeys(TIMES[:4])
    for i, (_, path) in enumerate(index):
        f = read_frame(path)
        snow = f["points"][f["snow"] & _avalanche(f)]
        s_snow = snow[:, 0]
        snow_x.append(s_snow)
        bodies.update({t: snow[:, [0, 2]] for t, k in drawn.items() if k == i})
        on_slope[i] = (s_snow < toe).sum() * mass
        for k, (face, back) in enumerate(extents):
            m = retention_masses(s_snow, face, back, toe, mass)
            retained[i, k], passed[i, k] = m["retained_mass_kg"], m["passed_mass_kg"]

    ts = read_timeseries(folder / "timeseries.csv")
    t_ts, ke = ts["time_s"], ts["kinetic_energy_J"]
    fraction = sc["output"].get("rest_fraction", 1e-3)
    rest_time = at_rest_from(t_ts, ke, fraction)
    t_last = float(t_ts[-1])
    at_rest_end = summary.get("stopped") == "at rest"

    def at(t):  # snapshot index at time t; the last one if the run ended at rest before t
        if t > times[-1] + 1e-6:
            return len(times) - 1 if at_rest_end else None
        return int(np.argmin(np.abs(times - t)))

    obstacles = {}
    forces = _peak_forces(folder / "obstacle_forces.csv", names)
    for k, name in enumerate(names):
        by_time = {}
        for t in TIMES:
            i = at(t)
            by_time[t] = (dict(retained_kg=np.nan, retained_fraction=np.nan, passed_kg=np.nan)
                          if i is None else
                          dict(retained_kg=retained[i, k], retained_fraction=retained[i, k]
                               / release, passed_kg=passed[i, k]))
        peak = int(np.argmax(retained[:, k]))
        defined = sc["obstacles"][k]
        width = sc["terrain"]["width_m"]
        opening = dict(open_fraction_defined=open_fraction_defined(defined, width),
                       open_fraction_model=(open_fraction_defined(defined, width)
                                            if sc["numerics"]["walls"] == "surface" else
                                            open_fraction_of_particles(
                                                first, k, sc["spacing_m"], width,
                                                defined["height_m"])))
        obstacles[name] = dict(face_m=extents[k][0], back_m=extents[k][1], at=by_time,
                               **opening,
                               retained_peak_kg=retained[peak, k],
                               retained_peak_time_s=times[peak],
                               **forces[name])
    slope_by_time = {t: (np.nan if at(t) is None else on_slope[at(t)] / release) for t in TIMES}
    return dict(folder=str(folder), scenario=sc["name"], spacing=sc["spacing_m"],
                walls=sc["numerics"]["walls"], snow_particles=mb["initial_moving"],
                steps=summary["steps"], wall_seconds=summary["wall_seconds"],
                release_kg=release, end_s=t_last, stopped=summary.get("stopped"),
                rest_time_s=rest_time, runout_m=summary["results"]["runout_m"],
                toe_m=toe, propagation=(t_ts, ts["front_m"]), retention=(times, retained),
                on_slope_fraction=slope_by_time, snow_x=snow_x, at_rest_end=at_rest_end,
                particle_mass=mass, obstacle_names=names, obstacles=obstacles,
                deposit=snow, bodies=bodies)


def outcomes_of(out_dir: Path, spacing: float, end_time: float, wall_model: str | None) -> dict:
    """The outcomes of every finished run at this l0 (:func:`analyse`), with the snow each
    obstacle holds against the run without obstacles (:func:`add_held`)."""
    folder = lambda name: run_folder(out_dir, spacing, name)  # noqa: E731
    outcomes = {name: analyse(folder(name)) for name in SCENARIOS
                if finished(folder(name), spacing, end_time, wall_model)}
    add_held(outcomes)
    return outcomes


def _snow_x_at(o: dict, t: float):
    """The avalanche snow's x in the snapshot of ``o`` at time t (within half an output
    interval), its last one if the run had ended at rest before t; None otherwise."""
    times = o["retention"][0]
    if t > times[-1] + 1e-6:
        return o["snow_x"][-1] if o["at_rest_end"] else None
    i = int(np.argmin(np.abs(times - t)))
    return o["snow_x"][i] if abs(times[i] - t) < 0.051 else None


def add_held(outcomes: dict) -> None:
    """Per obstacle, the snow it *holds*: the avalanche snow upstream of its face, anywhere up
    the slope, less the snow upstream of the same x at the same time in ``lab-slope-only``
    (the same release without obstacles). Snow that has not yet arrived is in both and
    cancels; snow that an obstacle's deposit holds back on the slope, which *retained* (from
    the foot of the slope only) leaves out, counts. These are the statements' numbers; NaN
    without the obstacle-free run."""
    base = outcomes.get("lab-slope-only")

    def held_kg(o, x, t, face):  # x: o's snow at time t, or None
        ref = _snow_x_at(base, t) if base else None
        if x is None or ref is None:
            return np.nan
        return ((x < face).sum() - (ref < face).sum()) * o["particle_mass"]

    for o in outcomes.values():
        times = o["retention"][0]
        for b in o["obstacles"].values():
            held = np.array([held_kg(o, x, t, b["face_m"]) for x, t in zip(o["snow_x"], times)])
            b["held"] = held
            for t in TIMES:
                kg = held_kg(o, _snow_x_at(o, t), t, b["face_m"])
                b["at"][t].update(held_kg=kg, held_fraction=kg / o["release_kg"])
            finite = np.isfinite(held)
            peak = int(np.nanargmax(held)) if finite.any() else None
            b["held_peak_kg"] = held[peak] if peak is not None else np.nan
            b["held_peak_time_s"] = times[peak] if peak is not None else np.nan


def _avalanche(frame) -> np.ndarray:
    """The avalanche's snow of a snapshot: moving particles and deposits, not the untouched
    cover (diagnostics.avalanche_snow)."""
    from ..state import Kind

    return (frame["kind"] == Kind.MOVING) | frame["deposit"]


def _extents(folder: Path, walls: str, frame: dict, n: int) -> list[tuple[float, float]]:
    """(face, back) along x of each obstacle: the extent of its tagged wall particles (particle
    walls, as the run counts it) or of its tagged triangles in walls.vtp (surfaces)."""
    if walls == "surface":
        from ..output.vtu import read_surface

        triangles, tags = read_surface(folder / "walls.vtp")
        xs = [triangles[tags == k][..., 0] for k in range(n)]
    else:
        xs = [frame["points"][frame["tag"] == k, 0] for k in range(n)]
    return [(float(x.min()), float(x.max())) if x.size else (np.nan, np.nan) for x in xs]


def open_fraction_defined(obstacle: dict, width: float) -> float:
    """The open part of an obstacle's cross-section across the chute (y-z, up to its height)
    as the scenario defines it: between the stakes, or the notches of a board."""
    if obstacle["type"] == "stakes":
        d = obstacle["diameter_m"]
        n = int(np.floor((width - d) / (d + obstacle["gap_m"]))) + 1  # scenario/obstacles.py
        return 1.0 - n * d / width
    if obstacle["type"] == "board":
        n = int(np.floor(width / obstacle["notch_spacing_m"]))
        return n * obstacle["notch_width_m"] * obstacle["notch_depth_m"] / (
            width * obstacle["height_m"])
    return float("nan")


def open_fraction_of_particles(frame: dict, tag: int, l0: float, width: float,
                               height: float) -> float:
    """The same for an obstacle of wall particles: the lattice's (y, z) cells of the
    cross-section (centres at (i + 1/2) l0, scenario/obstacles.py) that none of its particles
    fills. The stake row of 0.02 m gaps is a solid wall at l0 = 0.04 m (0 open)."""
    p = frame["points"][frame["tag"] == tag]
    cells = {(int(np.floor(y / l0)), int(np.floor(z / l0))) for y, z in p[:, 1:]
             if z < height + 0.5 * l0}
    total = int(np.ceil(width / l0 - 1e-9)) * int(np.ceil(height / l0 - 1e-9))
    return 1.0 - len(cells) / total


def _peak_forces(path: Path, names) -> dict:
    """Per obstacle: its peak pressure force (N), the time of the peak and the peak pressure."""
    out = {name: dict(peak_force_N=0.0, peak_force_time_s=np.nan, peak_pressure_Pa=0.0)
           for name in names}
    if not names or not path.is_file():
        return out
    import csv

    with open(path, newline="") as f:
        for row in csv.DictReader(f):
            o = out.get(row["obstacle"])
            if o is None:
                continue
            force, pressure = float(row["F_N"]), float(row["peak_pressure_Pa"])
            if force > o["peak_force_N"]:
                o["peak_force_N"], o["peak_force_time_s"] = force, float(row["time_s"])
            o["peak_pressure_Pa"] = max(o["peak_pressure_Pa"], pressure)
    return out


def at_rest_from(t: np.ndarray, kinetic_energy: np.ndarray, fraction: float) -> float | None:
    """The time from which the kinetic energy stays below ``fraction`` of its peak to the end
    of the series; None if it is above at the end (not at rest)."""
    if len(t) == 0:
        return None
    above = np.flatnonzero(kinetic_energy > fraction * kinetic_energy.max())
    if len(above) == 0:
        return float(t[0])
    k = above[-1] + 1
    return float(t[k]) if k < len(t) else None


def _held(outcomes, scenario, t):
    o = outcomes.get(scenario)
    if o is None or not o["obstacle_names"]:
        return np.nan
    return o["obstacles"][o["obstacle_names"][0]]["at"][t]["held_kg"]


def statements(outcomes: dict) -> tuple[dict, dict, bool]:
    """The paper's three statements (module docstring) as numbers, their criteria, and whether
    all hold; a statement whose runs are missing is NaN and does not hold."""
    r02, r04 = _held(outcomes, "lab-stakes-0.02", 2.0), _held(outcomes, "lab-stakes-0.04", 2.0)
    ratio = r02 / r04 if r04 > 0 else (np.inf if r02 > 0 else np.nan)
    errors = dict(stakes_0_02_held_2s_kg=r02, stakes_0_04_held_2s_kg=r04,
                  stakes_held_ratio_2s=ratio)
    s04 = outcomes.get("lab-stakes-0.04")
    f04 = (s04["obstacles"]["stakes"]["at"][5.0]["held_fraction"] if s04 else np.nan)
    base = outcomes.get("lab-slope-only")
    still_up = base["on_slope_fraction"][5.0] if base else np.nan
    reached = bool(s04 and s04["runout_m"] >= s04["obstacles"]["stakes"]["face_m"]
                   and still_up <= ARRIVED)
    errors.update(stakes_0_04_held_fraction_5s=f04, stakes_0_04_reached=reached,
                  slope_only_on_slope_fraction_5s=still_up)
    board = outcomes.get("lab-notched-board")
    if board:
        b = board["obstacles"]["board"]
        end = b["at"][5.0]["held_kg"]
        drop = end / b["held_peak_kg"] if b["held_peak_kg"] > 0 else np.nan
        errors.update(board_held_peak_kg=b["held_peak_kg"],
                      board_held_peak_time_s=b["held_peak_time_s"],
                      board_held_5s_kg=end, board_held_5s_over_peak=drop)
    else:
        drop = np.nan
        errors.update(board_held_5s_over_peak=np.nan)
    for name, o in outcomes.items():
        errors[f"{name}_runout_m"] = o["runout_m"]
        errors[f"{name}_rest_time_s"] = o["rest_time_s"]
    criteria = dict(
        stakes_held_ratio_2s=f">= {SEVERAL:g}, with the 0.02 m stakes holding snow",
        stakes_0_04_held_fraction_5s=f"< {FEW:g} of the release, the snow having reached "
                                     f"the stakes and (without obstacles) at most "
                                     f"{ARRIVED:g} of it still on the slope at 5 s",
        board_held_5s_over_peak=f"<= {DRAINED:g} (drains from its peak)")
    holds = dict(stakes_ratio_holds=bool(r02 > 0 and ratio >= SEVERAL),
                 stakes_0_04_few_holds=bool(reached and f04 < FEW),
                 board_drains_holds=bool(drop <= DRAINED))
    errors.update(holds)
    return errors, criteria, all(holds.values())


TABLE_HEADER = ["scenario", "l0_m", "walls", "snow_particles", "steps", "wall_s", "end_s",
                "stopped", "rest_time_s", "runout_m", "release_kg", "obstacle",
                "open_fraction_defined", "open_fraction_model", "peak_force_N", "peak_force_time_s", "peak_pressure_Pa",
                *[f"retained_{t:g}s_kg" for t in TIMES],
                *[f"retained_{t:g}s_fraction" for t in TIMES], "retained_peak_kg",
                "retained_peak_time_s", *[f"held_{t:g}s_fraction" for t in TIMES],
                "held_peak_kg", "held_peak_time_s",
                *[f"on_slope_{t:g}s_fraction" for t in TIMES]]


def table_rows(outcomes: dict) -> list[list]:
    rows = []
    for name, o in outcomes.items():
        head = [name, f"{o['spacing']:g}", o["walls"], o["snow_particles"], o["steps"],
                f"{o['wall_seconds']:.0f}", f"{o['end_s']:.4g}", o["stopped"] or "end time",
                _g(o["rest_time_s"]), f"{o['runout_m']:.4g}", f"{o['release_kg']:.4g}"]
        slope = [_g(o["on_slope_fraction"][t]) for t in TIMES]
        if not o["obstacle_names"]:
            rows.append(head + ["none"] + [""] * (len(TABLE_HEADER) - len(head) - 1
                                                  - len(slope)) + slope)
        for obstacle in o["obstacle_names"]:
            b = o["obstacles"][obstacle]
            rows.append(head + [obstacle, _g(b["open_fraction_defined"]),
                                _g(b["open_fraction_model"]), f"{b['peak_force_N']:.4g}",
                                _g(b["peak_force_time_s"]), f"{b['peak_pressure_Pa']:.4g}",
                                *[_g(b["at"][t]["retained_kg"]) for t in TIMES],
                                *[_g(b["at"][t]["retained_fraction"]) for t in TIMES],
                                f"{b['retained_peak_kg']:.4g}",
                                f"{b['retained_peak_time_s']:.4g}",
                                *[_g(b["at"][t]["held_fraction"]) for t in TIMES],
                                _g(b["held_peak_kg"]), _g(b["held_peak_time_s"]), *slope])
    return rows


def _g(value) -> str:
    return "" if value is None or not np.isfinite(value) else f"{value:.4g}"


def _brief(o: dict) -> dict:
    """The numbers of one scenario for result.json."""
    return dict(runout_m=o["runout_m"], rest_time_s=o["rest_time_s"], end_s=o["end_s"],
                stopped=o["stopped"], release_kg=o["release_kg"],
                on_slope_fraction={f"{t:g}": v for t, v in o["on_slope_fraction"].items()},
                obstacles={n: {"peak_force_N": b["peak_force_N"],
                               "open_fraction_defined": b["open_fraction_defined"],
                               "open_fraction_model": b["open_fraction_model"],
                               "retained_fraction": {f"{t:g}": b["at"][t]["retained_fraction"]
                                                     for t in TIMES},
                               "held_fraction": {f"{t:g}": b["at"][t]["held_fraction"]
                                                 for t in TIMES}}
                           for n, b in o["obstacles"].items()})


def _figure(path: Path, outcomes: dict) -> None:
    """Per scenario (rows, like the paper's Figs. 14-17): the body at 1-4 s in side view,
    the deposit in plan near the obstacle, the propagation curve and the retained fraction."""
    from ..output.figures import plt as pyplot

    plt = pyplot()
    n = max(len(outcomes), 1)
    fig, axes = plt.subplots(n, 3, figsize=(17, 3.0 * n), squeeze=False,
                             gridspec_kw=dict(width_ratios=[2.2, 1.4, 1.0]),
                             layout="constrained")
    colours = dict(zip(TIMES, ("C0", "C1", "C2", "C3")))
    for (name, o), (side, plan, curve) in zip(outcomes.items(), axes):
        size = 0.5 * (o["spacing"] / 0.01) ** 2  # marker area with the particles' cross-section
        for t, xz in o["bodies"].items():
            if xz is not None and len(xz):
                side.scatter(xz[:, 0], xz[:, 1], s=size, lw=0, color=colours[t],
                             label=f"{t:g} s")
        for b in o["obstacles"].values():
            for ax in (side, plan):
                ax.axvspan(b["face_m"], b["back_m"] + 1e-3, color="k", alpha=0.4)
        side.set_title(f"{name}: the snow at 1-4 s (side view)")
        side.set_xlabel("x (m)")
        side.set_ylabel("z (m)")
        side.legend(loc="upper right", markerscale=3.0 / np.sqrt(size), fontsize=8)
        d = o["deposit"]
        if len(d):
            sc = plan.scatter(d[:, 0], d[:, 1], s=4 * size, lw=0, c=d[:, 2], cmap="viridis")
            fig.colorbar(sc, ax=plan, label="z (m)", shrink=0.8)
        plan.set_xlim(o["toe_m"] - 0.6, o["toe_m"] + 1.05)
        plan.axvline(o["toe_m"], color="0.5", ls=":", lw=1)  # the foot of the slope
        plan.set_title(f"deposit at {o['end_s']:.2f} s (plan)")
        plan.set_xlabel("x (m)")
        plan.set_ylabel("y (m)")
        t, front = o["propagation"]
        curve.plot(t, front, color="k", label="front (99th pct of x)")
        curve.set_xlabel("time (s)")
        curve.set_ylabel("front x (m)")
        if o["obstacle_names"]:
            twin = curve.twinx()
            times, retained = o["retention"]
            b = o["obstacles"][o["obstacle_names"][0]]
            twin.plot(times, b["held"] / o["release_kg"], color="C3", label="held")
            twin.plot(times, retained[:, 0] / o["release_kg"], color="C3", ls="--",
                      label="retained (from the foot)")
            twin.set_ylabel("held, retained / release", color="C3")
            twin.legend(loc="center right", fontsize=8)
            twin.set_ylim(0, 1)
        rest = "not at rest" if o["rest_time_s"] is None else f"at rest {o['rest_time_s']:.2f} s"
        curve.set_title(f"runout {o['runout_m']:.2f} m, {rest}")
    save_figure(fig, path)
    plt.close(fig)
