"""The force of still water on a dam, with both wall models: a check of a wall obstacle's
force (integrated wall pressure) against the hydrostatic thrust rho g H^2 W / 2.

    NUMBA_NUM_THREADS=2 python validation/dam_force.py [--spacing 0.02] [--end-time 1]

A 3D tank 0.3 x 0.3 m, water 0.2 m deep, and across it a vertical dam (a `type = "wall"`
obstacle's shape, scenario/wall.py: crest 0.04 m, 0.3 m high, its ends in the side walls) at
x = 0.24 m; the water fills the tank up to the dam's face at x = 0.22 m. Surface walls: the
dam is its polytopes (WallShape.bodies); particle walls: its wall particles
(WallShape.particles, over the tank floor's own layers). The force on the dam (the wall
model's obstacle_forces, the same as a run's obstacle_forces.csv) is averaged over the second
half of the run. Criterion: within 5 % of rho g H^2 W / 2 with both models (issue 21: the
tank-wall force within 5 %). Prints one JSON line per wall model.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time

import numpy as np

from snowmps.cases.tanks import hydrostatic
from snowmps.geometry import wall_layout
from snowmps.scenario.ground import ChuteGround
from snowmps.scenario.wall import Line, WallShape
from snowmps.simulation import Simulation
from snowmps.state import Kind, ParticleState
from snowmps.walls import prepare_state

H, W, X_DAM, CREST = 0.2, 0.3, 0.24, 0.04
RHO, G = 1000.0, 9.81


def dam_case(walls: str, l0: float, end_time: float):
    case = hydrostatic(dim=3, spacing=l0, height=H, width=W, end_time=end_time,
                       wall_model=walls)
    ground = ChuteGround(W, 0.0, W, l0)
    dam = WallShape(Line(np.array([[X_DAM, -0.1], [X_DAM, W + 0.1]]), None, None), 0.3, CREST,
                    90.0, 90.0, ground, "dam")
    s = case.state
    keep = ~((s.kind == Kind.MOVING) & (s.position[:, 0] > X_DAM - 0.5 * CREST - 0.5 * l0
                                         + 1e-9))
    pos, kind, depth = s.position[keep], s.kind[keep], s.wall_depth[keep]
    tag = np.full(len(pos), -1, np.int16)
    if walls == "surface":
        case.walls.bodies += dam.bodies(0, "dam", -1.0)
    else:
        inner, layers = wall_layout(case.model.discretisation)
        p, k, d = dam.particles(l0, inner, layers)
        pos, kind, depth = np.vstack([pos, p]), np.concatenate([kind, k]), np.concatenate(
            [depth, d])
        tag = np.concatenate([tag, np.zeros(len(p), np.int16)])
    state = ParticleState.from_positions(pos, kind, depth)
    state.tag = tag
    return dataclasses.replace(case, state=prepare_state(state, case.model),
                               obstacles=("dam",))


def measure(walls: str, l0: float, end_time: float) -> dict:
    case = dam_case(walls, l0, end_time)
    samples = []

    def record(sim, info):
        if sim.time > 0.5 * end_time:
            f, _ = sim.work.walls.obstacle_forces(sim.state, sim.work.neighbors, sim.model,
                                                  sim.work.period, 1)
            samples.append(f[0].copy())

    t = time.perf_counter()
    out = Simulation(case, None, progress=False, callbacks=[record]).run()
    f = np.mean(samples, axis=0)
    exact = 0.5 * RHO * G * H ** 2 * W
    return dict(walls=walls, spacing_m=l0, particles=int(case.state.size), steps=out["steps"],
                wall_s=round(time.perf_counter() - t, 1), force_N=[round(float(v), 3) for v in f],
                hydrostatic_N=round(exact, 3), ratio=round(float(f[0] / exact), 4),
                passed=bool(abs(f[0] / exact - 1) <= 0.05))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spacing", type=float, default=0.02)
    ap.add_argument("--end-time", type=float, default=1.0)
    args = ap.parse_args()
    rows = [measure(w, args.spacing, args.end_time) for w in ("surface", "particles")]
    for r in rows:
        print(json.dumps(r), flush=True)
    return 0 if all(r["passed"] for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
