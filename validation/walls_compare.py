"""The engine's validations with both wall models side by side: particle layers and surfaces.

    NUMBA_NUM_THREADS=2 python validation/walls_compare.py [NAME ...] [--out DIR]

Runs each named validation (default: all but dam-break-3d, which takes about an hour with
particle walls) at its standard resolution once with ``walls = "particles"`` and once with
``walls = "surface"``, and writes ``walls_compare.csv`` (one row per validation and wall
model: passed, the validation's headline errors, particles, wall time) and prints one JSON
line per run. The numbers go into docs/walls.md.
"""

from __future__ import annotations

import argparse
import csv
import json
import tempfile
import time
from pathlib import Path

from snowmps.validate import (bingham_poiseuille, coulomb_slope, dam_break, erosion_threshold,
                              hydrostatic, stopping)

# name -> (module, dim, the errors to tabulate)
VALIDATIONS = {
    "hydrostatic-2d": (hydrostatic, 2, ["floor_pressure_rel_error", "profile_rms_rel_error",
                                        "floor_pressure_oscillation_rel_amplitude",
                                        "max_rise_l0", "leaked_particles"]),
    "hydrostatic-3d": (hydrostatic, 3, ["floor_pressure_rel_error", "profile_rms_rel_error",
                                        "floor_pressure_oscillation_rel_amplitude",
                                        "max_rise_l0", "leaked_particles"]),
    "dam-break-2d": (dam_break, 2, ["max_front_rel_error", "mean_front_rel_error"]),
    "dam-break-3d": (dam_break, 3, ["max_front_rel_error", "leading_particle_max_rel_error"]),
    "bingham-poiseuille": (bingham_poiseuille, 2, ["velocity_l2_rel_error",
                                                   "plug_half_width_error_l0"]),
    "coulomb-slope": (coulomb_slope, 2, ["c0_below_phi_max_layer_speed_over_reference",
                                         "c0_above_phi_surface_velocity_rel_error",
                                         "c_thinner_than_hc_max_layer_speed_over_reference",
                                         "c_thicker_than_hc_surface_velocity_rel_error"]),
    "stopping": (stopping, 2, ["bingham_only_front_final_m", "improved_front_final_m",
                               "improved_kinetic_energy_ratio"]),
    "erosion-threshold": (erosion_threshold, 2, ["static_eroded", "avalanche_eroded"]),
}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("names", nargs="*", help="validations (default: all but dam-break-3d)")
    p.add_argument("--out", type=Path, default=Path("validation/output/walls-compare"))
    args = p.parse_args(argv)
    names = args.names or [n for n in VALIDATIONS if n != "dam-break-3d"]
    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for name in names:
        module, dim, keys = VALIDATIONS[name]
        for walls in ("particles", "surface"):
            t0 = time.perf_counter()
            r = module.run(dim, Path(tempfile.mkdtemp()), progress=False, wall_model=walls)
            wall = time.perf_counter() - t0
            row = dict(validation=name, walls=walls, passed=bool(r.passed),
                       wall_seconds=round(wall, 1),
                       particles=r.extra.get("particles") if isinstance(
                           r.extra.get("particles"), int) else None,
                       **{k: r.errors.get(k) for k in keys})
            rows.append(row)
            print(json.dumps(row, default=float), flush=True)
    keys = sorted({k for r in rows for k in r}, key=lambda k: (k not in ("validation", "walls",
                                                                         "passed"), k))
    with open(args.out / "walls_compare.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=keys)
        w.writeheader()
        w.writerows(rows)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
