"""Leakage through a wall: water slabs thrown at a tank floor, plain walls (Fig. 2) against the
dense wall face of Fig. 3 (``wall_refinement = 2``, docs/numerics.md) and walls as surfaces
(``walls = "surface"``, docs/walls.md).

    python validation/wall_leak.py [--dim 3] [--speeds 20 50 100] [--out validation/output/wall-leak]

For each speed and impact angle (normal and 45 deg) and each layout it records the lowest
height above the floor's face (in l0) any water particle reaches and the particles that end
beyond a wall or were removed. Pass criterion: no particle leaks in the dense layout nor with
surface walls, and the dense face keeps the water at least as far from the face as the plain
one (lowest height not lower). Writes ``wall-leak.csv`` and ``wall-leak.png``; prints one JSON line; exits 1 on a
failure.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from ..cases.tanks import hydrostatic
from ..simulation import Simulation
from ..state import Kind
from .common import save_figure, write_table


LAYOUTS = {1: dict(wall_refinement=1), 2: dict(wall_refinement=2),
           "surface": dict(wall_model="surface")}
NAMES = {1: "plain", 2: "dense", "surface": "surface"}


def impact(dim: int, layout, speed: float, angle_deg: float) -> dict:
    """A water slab (5 l0 thick, 3 l0 above the floor) thrown at the floor of a tank at
    ``speed`` m/s, ``angle_deg`` from the vertical, with the walls of ``layout`` (1 or 2: the
    particle walls' refinement; "surface"): the lowest height above the floor's face any
    particle reaches (in l0), the particles that end beyond a wall, and those removed."""
    l0 = 0.01 if dim == 2 else 0.02
    width = (30 if dim == 2 else 12) * l0
    case = hydrostatic(dim=dim, spacing=l0, height=5 * l0, width=width,
                       end_time=6 * l0 / speed + 0.004, freeboard=30, **LAYOUTS[layout])
    st = case.state
    fluid = st.kind == Kind.MOVING
    st.position[fluid, 2] += 3 * l0
    a = np.radians(angle_deg)
    st.velocity[fluid, 0] = speed * np.sin(a)
    st.velocity[fluid, 2] = -speed * np.cos(a)
    lowest = [np.inf]

    def record(sim, info):
        lowest[0] = min(lowest[0], sim.state.position[sim.state.kind == Kind.MOVING, 2].min())

    sim = Simulation(case, None, progress=False, callbacks=[record])
    sim.run()
    p = sim.state.position[sim.state.kind == Kind.MOVING]
    hi = np.array([width, width if dim == 3 else np.inf, np.inf])
    beyond = int(((p < [0.0, 0.0 if dim == 3 else -np.inf, 0.0]) | (p > hi)).any(axis=1).sum())
    return dict(lowest_l0=lowest[0] / l0, beyond=beyond,
                removed=int(sim.removed_total["moving"]))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--dim", type=int, default=3, choices=(2, 3))
    ap.add_argument("--speeds", type=float, nargs="+", default=[20.0, 50.0, 100.0])
    ap.add_argument("--out", type=Path, default=Path("validation/output/wall-leak"))
    args = ap.parse_args()
    rows, results = [], {}
    for speed in args.speeds:
        for angle in (0.0, 45.0):
            for ref in LAYOUTS:
                r = impact(args.dim, ref, speed, angle)
                results[(speed, angle, ref)] = r
                rows.append([args.dim, speed, angle, NAMES[ref], f"{r['lowest_l0']:.3f}",
                             r["beyond"], r["removed"]])
    dense_leaks = sum(r["beyond"] + r["removed"] for (s, a, ref), r in results.items() if ref == 2)
    surface_leaks = sum(r["beyond"] + r["removed"] for (s, a, ref), r in results.items()
                        if ref == "surface")
    closer = [k for k in results if k[2] == 2
              and results[k]["lowest_l0"] < results[(k[0], k[1], 1)]["lowest_l0"] - 1e-9]
    passed = dense_leaks == 0 and surface_leaks == 0 and not closer
    args.out.mkdir(parents=True, exist_ok=True)
    write_table(args.out / "wall-leak.csv", ["dim", "speed_m_s", "angle_deg", "layout",
                                             "lowest_height_l0", "beyond_wall", "removed"], rows)
    _figure(args.out / "wall-leak.png", results, args.speeds, args.dim)
    print(json.dumps(dict(name="wall-leak", passed=passed, dense_leaked=dense_leaks,
                          surface_leaked=surface_leaks, dense_closer_cases=len(closer),
                          lowest_l0={f"{NAMES[r]}-{s:g}m/s-{a:g}deg": round(v["lowest_l0"], 3)
                                     for (s, a, r), v in results.items()},
                          criterion="dense and surface: no leak; dense never closer to the "
                                    "face than plain",
                          table=str(args.out / "wall-leak.csv"))))
    return 0 if passed else 1


def _figure(path, results, speeds, dim):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4))
    for (angle, ls) in ((0.0, "-"), (45.0, "--")):
        for ref, c in ((1, "C0"), (2, "C3"), ("surface", "C2")):
            label = {1: "plain (Fig. 2)", 2: "dense (Fig. 3)", "surface": "surface"}[ref]
            ax.plot(speeds, [results[(s, angle, ref)]["lowest_l0"] for s in speeds], ls,
                    color=c, marker="o", label=f"{label}, {angle:g} deg")
    ax.axhline(0.0, color="k", lw=0.8)
    ax.set_xlabel("impact speed (m/s)")
    ax.set_ylabel("lowest height above the wall face (l0)")
    ax.set_title(f"Water slab thrown at a tank floor ({dim}D)")
    ax.set_ylim(bottom=0.0)
    ax.legend()
    save_figure(fig, path)
    plt.close(fig)


