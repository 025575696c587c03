"""Bit-identical behaviour across a refactor: hashes of positions and pressures after 30-60 steps.

Runs a set of small cases (2D and 3D dam break, the hydrostatic tank, the snow block, the lab
chute, a DEM case, a periodic Coulomb layer and an erodible cover) for a fixed simulated time
and hashes the particles' positions and pressures (sorted by particle id) at the end, with the
step count. ``--write`` stores the hashes in ``house_hashes.json`` beside this script; without
it the script compares with the stored ones and exits 1 on any difference.

The hashes depend on the machine's floating point; since 2026-12-24 (the viscous CG's dot
products in fixed chunks, solvers/linear._dot) not on the numba thread count, which is still
recorded in the file (measured: the eight cases bit-identical on one thread and on two).

    NUMBA_NUM_THREADS=2 python validation/house_hashes.py            # compare
    NUMBA_NUM_THREADS=2 python validation/house_hashes.py --write    # record anew
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
from pathlib import Path

import numpy as np

EXPECTED = Path(__file__).with_name("house_hashes.json")


def _cases():
    """name -> (builder of the case, simulated time in s)."""
    from snowmps.cases import build
    from snowmps.cases.periodic import covered_slope, slope_layer
    from snowmps.scenario import load_scenario, scenario_path
    from snowmps.scenario.build import build_case
    from snowmps.scenario.load import parse_scenario

    def scenario(name, **changes):
        def make():
            sc = load_scenario(name)
            if changes:
                sc = parse_scenario({**sc.model_dump(mode="json", exclude_none=True),
                                     **changes}, name)
            return build_case(sc, scenario_path(name).parent)
        return make

    return {
        "dam-break-2d": (lambda: build("dam-break", dim=2, spacing=0.01, courant=0.2), 0.05),
        "dam-break-3d": (lambda: build("dam-break", dim=3, spacing=0.04, courant=0.2), 0.1),
        "hydrostatic-2d": (lambda: build("hydrostatic", dim=2, spacing=0.02), 0.075),
        "snow-block-3d": (lambda: build("snow-block", dim=3, spacing=0.02), 0.075),
        "lab-chute-3d": (scenario("lab-slope-only", spacing_m=0.04), 0.1),
        # l0 = 3 m lays the 1.5 m release as one layer (1.99 x its mass), as it did when the
        # hashes were taken; below_one_layer says so now that a thin release is refused
        "dem-field-parabola": (scenario("field-parabola", spacing_m=3.0, release=[dict(
            type="polygon", path="terrain/avaframe-testCom1DFA/REL/relParabola.shp",
            below_one_layer="one-layer")]), 0.3),
        "periodic-coulomb-layer": (lambda: slope_layer(dim=2, spacing=0.01, slope_deg=35.0),
                                   0.05),
        "erodible-cover": (lambda: covered_slope(dim=2, spacing=0.01, slope_deg=35.0,
                                                 viscosity=0.012), 0.05),
    }


def fingerprint(make, end_time: float) -> dict:
    from snowmps.simulation import Simulation

    case = make()
    summary = Simulation(case, None, end_time=end_time, progress=False).run()
    s = case.state
    order = np.argsort(s.particle_id, kind="stable")

    def digest(a):
        return hashlib.sha256(np.ascontiguousarray(a[order]).tobytes()).hexdigest()[:16]

    return {"steps": int(summary["steps"]), "particles": int(s.size),
            "position": digest(s.position), "pressure": digest(s.pressure)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--write", action="store_true", help="store the hashes as the expected ones")
    p.add_argument("cases", nargs="*", help="some of the cases (default: all)")
    args = p.parse_args(argv)
    threads = os.environ.get("NUMBA_NUM_THREADS", "default")
    cases = _cases()
    names = args.cases or list(cases)
    found = {}
    for name in names:
        found[name] = fingerprint(*cases[name])
        print(f"{name:24s} {json.dumps(found[name])}", flush=True)
    if args.write:
        EXPECTED.write_text(json.dumps({"numba_threads": threads, "hashes": found},
                                       indent=1) + "\n")
        print(f"wrote {EXPECTED}")
        return 0
    expected = json.loads(EXPECTED.read_text())
    if expected["numba_threads"] != threads:
        print(f"note: the hashes were written with NUMBA_NUM_THREADS={expected['numba_threads']},"
              f" this run has {threads}")
    bad = [n for n in names if expected["hashes"].get(n) != found[n]]
    for n in bad:
        print(f"DIFFERS: {n}: expected {expected['hashes'].get(n)}, got {found[n]}")
    print("bit-identical" if not bad else f"{len(bad)} of {len(names)} cases differ")
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
