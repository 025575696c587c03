"""The 2D dam break's front error against the particle spacing and the Courant number, with
the cost of each run (issue 23 item 6; docs/validation.md, "Accuracy at the defaults").

    NUMBA_NUM_THREADS=2 python validation/dam_break_accuracy.py [--out DIR]
        [--spacings 0.01 0.00667 0.005] [--courants 0.2 0.1 0.05 0.025]

Each run is `snowmps validate dam-break-2d` at that l0 (a = 0.2 m: a/20, a/30, a/40) and
Courant number; the table (DIR/dam_break_accuracy.csv, printed too) gives the largest front
error against Martin & Moyce, whether it is within the validated 10 %, the steps and the
wall-clock seconds.
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

from snowmps.validate import dam_break


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("validation/output/dam-break-accuracy"))
    ap.add_argument("--spacings", type=float, nargs="+", default=[0.01, 0.2 / 30, 0.005])
    ap.add_argument("--courants", type=float, nargs="+", default=[0.2, 0.1, 0.05, 0.025])
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for spacing in args.spacings:
        for courant in args.courants:
            t0 = time.perf_counter()
            r = dam_break.run(2, args.out / f"l0-{spacing:.4g}-c-{courant:g}", spacing=spacing,
                              progress=False, courant=courant)
            wall = time.perf_counter() - t0
            err = r.errors["max_front_rel_error"]
            rows.append(dict(a_over_l0=round(0.2 / spacing), spacing_m=f"{spacing:.5g}",
                             courant=courant, max_front_error=f"{err:.4f}",
                             leading_particle_max_error=(
                                 f"{r.errors['leading_particle_max_rel_error']:.4f}"),
                             within_10_percent=err <= 0.10, steps=r.extra.get("steps"),
                             wall_seconds=f"{wall:.1f}"))
            print(rows[-1], flush=True)
    with open(args.out / "dam_break_accuracy.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


if __name__ == "__main__":
    main()
