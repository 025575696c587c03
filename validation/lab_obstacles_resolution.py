"""Resolution study of `snowmps validate lab-obstacles` (issue 23, item 1): the held and
retained fractions, runouts, forces and the paper's three statements at several l0.

    NUMBA_NUM_THREADS=2 python validation/lab_obstacles_resolution.py [--spacings 0.04 0.03 0.02]
        [--run] [--walls surface] [--out validation/output/lab-obstacles]

Each l0's runs live in OUT/l0-<l0>/<scenario>/ (those `snowmps validate lab-obstacles
--spacing L0 --out OUT` makes or reuses; ``--run`` makes the missing ones, else they are left
out). Writes OUT/resolution.csv (one row per scenario, obstacle and l0), OUT/statements.csv
(each statement's number and outcome per l0, and whether it converges) and
OUT/resolution.png.

A statement *converges* here when its outcome (holds or not) is the same at the two finest
l0 and its number changes less between the two finest than between the two coarsest
(differences shrinking with l0); with fewer than three l0 it is not judged.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from snowmps.output.figures import plt as pyplot, save_figure, write_table
from snowmps.validate import lab_obstacles as lab

STATEMENTS = (("stakes_held_ratio_2s", "stakes_ratio_holds"),
              ("stakes_0_04_held_fraction_5s", "stakes_0_04_few_holds"),
              ("board_held_5s_over_peak", "board_drains_holds"))


def outcomes_at(out: Path, l0: float, run: bool, walls: str | None) -> dict:
    if run:
        lab.run(3, out, spacing=l0, progress=False, wall_model=walls)
    return lab.outcomes_of(out, l0, lab.STANDARD["end_time"], walls)


def converges(values, outcomes) -> str:
    """'yes' / 'no' / 'not judged' (module docstring); values and outcomes coarse to fine."""
    v = np.asarray(values, float)
    if len(v) < 3 or not np.isfinite(v[-3:]).all():
        return "not judged"
    same = outcomes[-1] == outcomes[-2]
    shrinking = abs(v[-1] - v[-2]) < abs(v[-2] - v[-3])
    return "yes" if same and shrinking else "no"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--spacings", type=float, nargs="+", default=[0.04, 0.03, 0.02])
    p.add_argument("--out", type=Path, default=Path("validation/output/lab-obstacles"))
    p.add_argument("--run", action="store_true", help="make the missing runs")
    p.add_argument("--walls", choices=["particles", "surface"],
                   help="the wall model (default: the scenarios'); keep each in its own --out")
    args = p.parse_args(argv)
    spacings = sorted(args.spacings, reverse=True)  # coarse to fine
    by_l0 = {l0: outcomes_at(args.out, l0, args.run, args.walls) for l0 in spacings}

    rows = []
    for l0, outcomes in by_l0.items():
        for name, o in outcomes.items():
            for obstacle in o["obstacle_names"] or [None]:
                b = o["obstacles"].get(obstacle) if obstacle else None
                rows.append([name, obstacle or "none", f"{l0:g}", o["snow_particles"],
                             o["steps"], f"{o['wall_seconds']:.0f}", f"{o['runout_m']:.4g}",
                             lab._g(o["rest_time_s"]),
                             lab._g(b["peak_force_N"]) if b else "",
                             *[lab._g(b["at"][t]["held_fraction"]) if b else ""
                               for t in lab.TIMES],
                             *[lab._g(b["at"][t]["retained_fraction"]) if b else ""
                               for t in lab.TIMES],
                             *[lab._g(o["on_slope_fraction"][t]) for t in lab.TIMES]])
    write_table(args.out / "resolution.csv",
                ["scenario", "obstacle", "l0_m", "snow_particles", "steps", "wall_s",
                 "runout_m", "rest_time_s", "peak_force_N",
                 *[f"held_fraction_{t:g}s" for t in lab.TIMES],
                 *[f"retained_fraction_{t:g}s" for t in lab.TIMES],
                 *[f"on_slope_fraction_{t:g}s" for t in lab.TIMES]], rows)

    judged = {l0: lab.statements(outcomes)[0] for l0, outcomes in by_l0.items()}
    statement_rows = []
    for number, holds in STATEMENTS:
        values = [judged[l0].get(number, np.nan) for l0 in spacings]
        outcomes = [judged[l0].get(holds, False) for l0 in spacings]
        statement_rows.append([number, *[lab._g(v) for v in values],
                               *["holds" if h else "fails" for h in outcomes],
                               converges(values, outcomes)])
    write_table(args.out / "statements.csv",
                ["statement", *[f"value_l0_{l0:g}" for l0 in spacings],
                 *[f"outcome_l0_{l0:g}" for l0 in spacings], "converges"], statement_rows)
    for row in statement_rows:
        print(", ".join(str(c) for c in row))
    _figure(args.out / "resolution.png", by_l0)
    print(f"wrote {args.out / 'resolution.csv'}, statements.csv, resolution.png")
    return 0


def _figure(path: Path, by_l0: dict) -> None:
    plt = pyplot()
    names = [n for n in lab.SCENARIOS if n != "lab-slope-only"]
    fig, axes = plt.subplots(1, len(names) + 1, figsize=(4.2 * (len(names) + 1), 3.6),
                             layout="constrained")
    for ax, name in zip(axes, names):
        for l0, outcomes in by_l0.items():
            o = outcomes.get(name)
            if o and o["obstacle_names"]:
                times = o["retention"][0]
                held = o["obstacles"][o["obstacle_names"][0]]["held"]
                ax.plot(times, held / o["release_kg"], label=f"l0 = {l0:g} m")
        ax.set_title(f"{name}: held upstream")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("held / release")
        ax.set_ylim(0, 1)
        ax.legend(fontsize=8)
    ax = axes[-1]
    for name in lab.SCENARIOS:
        l0s = [l0 for l0, outcomes in by_l0.items() if name in outcomes]
        ax.plot(l0s, [by_l0[l0][name]["runout_m"] for l0 in l0s], "o-", label=name)
    ax.set_xlabel("l0 (m)")
    ax.set_ylabel("runout (m)")
    ax.set_title("runout against l0")
    ax.legend(fontsize=8)
    save_figure(fig, path)
    plt.close(fig)


if __name__ == "__main__":
    raise SystemExit(main())
