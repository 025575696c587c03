"""The lab chute's front and bulk against time with the yield bed (the default) and the
Coulomb bed (issue 22, item 3; docs/rheology.md, "The Coulomb bed").

    NUMBA_NUM_THREADS=2 python validation/lab_chute_bed.py [--out DIR] [--spacing 0.02]
        [--end-time 2]

Runs `lab-slope-only` (the README's quick start at its settings by default) twice through
the command line, once as shipped (`[snow] bed_friction = "yield"`, `normal_stress =
"pressure"`) and once with `bed_friction = "coulomb"`, `normal_stress = "overburden"`
(everything else as shipped: particle walls, erosion on), and reads their snapshots
(every 0.1 s): per snapshot the median, the 90th and 99th percentiles and the maximum of
the snow's x, and the share of the snow more than 0.5 m ahead of the median (the spray).
A run folder that already holds a finished run is read, not run again.

The reference is the Coulomb block of the issue: a body whose centre of mass accelerates at
g (sin(theta) - cos(theta) tan(delta)) = 2.05 m/s^2 on the 35 deg chute with delta = phi
= 24 deg (4.1 m/s and 4.1 m at 2 s). It is drawn, not a pass criterion: the block is 5
layers thick at l0 = 0.02 m, thinner than the validations resolve, and it leaves the chute's
slope for the runout at x = 5.4 m.

Writes DIR/lab_chute_bed.csv and DIR/lab_chute_bed.png.
"""

from __future__ import annotations

import argparse
import csv
import json
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import tomli_w

from snowmps.plots.common import read_frame, snapshot_index
from snowmps.scenario import scenario_path

VARIANTS = {"yield": {}, "coulomb": {"bed_friction": "coulomb", "normal_stress": "overburden"}}
SPRAY_AHEAD_M = 0.5


def _scenario(variant: str, out: Path) -> Path:
    data = tomllib.loads(scenario_path("lab-slope-only").read_text())
    data["name"] = f"lab-slope-only-{variant}"
    data["snow"].update(VARIANTS[variant])
    data.get("output", {}).pop("stop_at_rest_s", None)  # both run to the same end
    path = out / f"lab-slope-only-{variant}.toml"
    path.write_text(tomli_w.dumps(data))
    return path


def _run(variant: str, out: Path, spacing: float, end_time: float) -> Path:
    run = out / variant
    summary = run / "summary.json"
    if summary.is_file() and json.loads(summary.read_text()).get("status") == "finished":
        return run
    cmd = [sys.executable, "-m", "snowmps.cli", "run", str(_scenario(variant, out)), "--spacing",
           str(spacing), "--end-time", str(end_time), "--out", str(run), "--quiet",
           "--no-figures"]
    subprocess.run(cmd, check=True)
    return run


def positions(run: Path) -> list[dict]:
    """Per snapshot: time, the snow's x percentiles and maximum, the spray share."""
    rows = []
    for t, path in snapshot_index(run):
        f = read_frame(path)
        x = f["points"][f["snow"], 0]
        median = float(np.median(x))
        rows.append(dict(time_s=t, median_x_m=median, p90_x_m=float(np.percentile(x, 90)),
                         p99_x_m=float(np.percentile(x, 99)), max_x_m=float(x.max()),
                         spray_share=float(np.mean(x > median + SPRAY_AHEAD_M))))
    return rows


def coulomb_block(t, x0: float, slope_deg: float = 35.0, delta_deg: float = 24.0):
    th, d = np.radians(slope_deg), np.radians(delta_deg)
    return x0 + 0.5 * 9.81 * (np.sin(th) - np.cos(th) * np.tan(d)) * np.asarray(t) ** 2


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("validation/output/lab-chute-bed"))
    ap.add_argument("--spacing", type=float, default=0.02)
    ap.add_argument("--end-time", type=float, default=2.0)
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    table = []
    for variant in VARIANTS:
        for row in positions(_run(variant, args.out, args.spacing, args.end_time)):
            table.append(dict(bed=variant, **{k: round(v, 4) for k, v in row.items()}))
    with open(args.out / "lab_chute_bed.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(table[0]))
        w.writeheader()
        w.writerows(table)

    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4.5), layout="constrained")
    for variant, colour in zip(VARIANTS, ("C0", "C3")):
        rows = [r for r in table if r["bed"] == variant]
        t = np.array([r["time_s"] for r in rows])
        for key, style, label in (("median_x_m", "-", "median"), ("p99_x_m", "--", "99 %"),
                                  ("max_x_m", ":", "maximum")):
            ax.plot(t, [r[key] for r in rows], style, color=colour,
                    label=f"{variant} bed: {label}")
    first = [r for r in table if r["bed"] == "yield"][0]
    t = np.linspace(0.0, args.end_time, 50)
    ax.plot(t, coulomb_block(t, first["median_x_m"]), color="k", lw=0.8,
            label="Coulomb block from the median, g(sin - cos tan 24 deg)")
    ax.set(xlabel="t (s)", ylabel="x along the chute (m)",
           title=f"lab-slope-only, l0 = {args.spacing} m: the snow's x")
    ax.legend(fontsize=7)
    fig.savefig(args.out / "lab_chute_bed.png", dpi=130)
    for variant in VARIANTS:
        last = [r for r in table if r["bed"] == variant][-1]
        print(json.dumps(last))


if __name__ == "__main__":
    main()
