"""Run validations with changed model options, to judge a change of defaults before making it.

    python validation/with_options.py radius_laplacian=2.5 solver_rtol=1e-6 [--only NAME ...]

Each validation runs at its standard resolution with the options passed to its cases'
MPSModel, writes into validation/output/options/NAME/ and prints one JSON line (name, passed,
errors, seconds). Exits 1 if any fails.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from snowmps.validate import (bingham_poiseuille, coulomb_slope, dam_break, erosion_threshold,
                              hydrostatic, stopping)

JOBS = [("erosion-threshold", erosion_threshold, 2), ("stopping", stopping, 2),
        ("coulomb-slope", coulomb_slope, 2), ("bingham-poiseuille", bingham_poiseuille, 2),
        ("hydrostatic-2d", hydrostatic, 2), ("hydrostatic-3d", hydrostatic, 3),
        ("dam-break-2d", dam_break, 2), ("dam-break-3d", dam_break, 3)]


def _value(text: str):
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text


def parse_options(items) -> dict:
    """``["name=value", ...]`` as MPSModel keyword arguments (ints and floats converted)."""
    return {k: _value(v) for k, v in (item.split("=", 1) for item in items)}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("options", nargs="+", help="MPSModel field=value")
    ap.add_argument("--only", nargs="+", choices=[j[0] for j in JOBS])
    ap.add_argument("--out", type=Path, default=Path("validation/output/options"))
    args = ap.parse_args()
    opts = parse_options(args.options)
    failed = 0
    for name, module, dim in JOBS:
        if args.only and name not in args.only:
            continue
        t0 = time.perf_counter()
        res = module.run(dim, args.out / name, progress=False, **opts)
        failed += not res.passed
        print(json.dumps(dict(name=name, options=opts, passed=bool(res.passed),
                              errors=res.errors, seconds=round(time.perf_counter() - t0)),
                         default=float), flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
