"""The two wall models side by side on the paper's chute: particle layers and surfaces.

    NUMBA_NUM_THREADS=2 python benchmarks/bench_walls.py                  # l0 = 2 cm
    NUMBA_NUM_THREADS=2 python benchmarks/bench_walls.py --spacing 0.01 --steps 10

`lab-slope-only` at ``--spacing`` is advanced untimed to ``--advance-to`` seconds (so that the
snow flows), then ``--steps`` whole steps are timed, once per wall model, each in its own
process (for its peak memory). Prints one JSON line per model: particles and snow particles,
particle-steps and snow-particle-steps per second, seconds per step and per stage, the time
step, neighbour-list builds and AMG set-ups (pressure and viscous) per step, the viscous
solve's iterations, peak memory. The cost per snow-particle-step is the figure to compare with
the cost per fluid-particle-step of the closed-tank dam break (benchmarks/bench_dam_break.py)
on the same machine (issue 21, item 4). Never assert timings; compare numbers from one run.
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time


def measure(walls: str, spacing: float, steps: int, advance_to: float) -> dict:
    import numpy as np
    from stepping import advance, next_dt

    from snowmps.scenario import load_scenario
    from snowmps.scenario.build import build_case
    from snowmps.state import Kind
    from snowmps.timestep import STAGES, Workspace, step

    sc = load_scenario("lab-slope-only")
    sc = sc.model_copy(update={"spacing_m": spacing,
                               "numerics": sc.numerics.model_copy(update={"walls": walls})})
    case = build_case(sc)
    m, s = case.model, case.state
    work = Workspace(m, case.walls)

    t = advance(s, m, work, advance_to)
    builds0, setups0 = work.builds, work.solver.setups
    vsetups0 = work.viscous_solver.setups
    totals = dict.fromkeys(STAGES, 0.0)
    elapsed, dts, viters = 0.0, [], []
    for _ in range(steps):
        dt = next_dt(s, m)
        t0 = time.perf_counter()
        info = step(s, m, work, dt)
        elapsed += time.perf_counter() - t0
        dts.append(dt)
        viters.append(info.viscous.iterations if info.viscous else 0)
        for key, v in info.seconds.items():
            totals[key] += v
    snow = int(((s.kind == Kind.MOVING) | (s.kind == Kind.ERODIBLE)).sum())
    return dict(walls=walls, spacing_m=spacing, particles=int(s.size), snow_particles=snow,
                counts=s.counts(), simulated_time_s=round(t, 4), steps=steps,
                seconds_per_step=elapsed / steps,
                particle_steps_per_second=s.size * steps / elapsed,
                snow_particle_steps_per_second=snow * steps / elapsed,
                stage_seconds_per_step={k: v / steps for k, v in totals.items()},
                mean_dt_s=float(np.mean(dts)),
                neighbor_builds_per_step=(work.builds - builds0) / steps,
                pressure_amg_setups_per_step=(work.solver.setups - setups0) / steps,
                viscous_amg_setups_per_step=(work.viscous_solver.setups - vsetups0) / steps,
                mean_viscous_iterations=float(np.mean(viters)),
                peak_rss_MiB=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spacing", type=float, default=0.02)
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--advance-to", type=float, default=0.3)
    ap.add_argument("--walls", choices=("particles", "surface"), help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.walls:  # one model, in this process
        print(json.dumps(measure(args.walls, args.spacing, args.steps, args.advance_to)))
        return 0
    rows = []
    for walls in ("particles", "surface"):
        out = subprocess.run([sys.executable, __file__, "--walls", walls, "--spacing",
                              str(args.spacing), "--steps", str(args.steps), "--advance-to",
                              str(args.advance_to)], capture_output=True, text=True, check=True)
        rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
        print(json.dumps(rows[-1]), flush=True)
    a, b = rows
    print(json.dumps({"surface_over_particles": {
        "seconds_per_step": b["seconds_per_step"] / a["seconds_per_step"],
        "snow_particle_steps_per_second": (b["snow_particle_steps_per_second"]
                                           / a["snow_particle_steps_per_second"]),
        "peak_rss_MiB": b["peak_rss_MiB"] / a["peak_rss_MiB"]}}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
