"""Speed of whole MPS steps on the 3D dam break (walls included in the particle count).

Prints, per size: particle-steps per second over whole steps, seconds per stage per step,
pressure-solve iterations and tolerance, neighbour-list builds, preconditioner set-ups and the
peak resident memory of the process. Each size runs in its own process so that the peak memory
is its own. The run starts with the column released and measures steps after a warm-up
(numba compilation and the first steps of the collapse).

    python benchmarks/bench_dam_break.py                 # ~100k and ~400k particles
    python benchmarks/bench_dam_break.py --particles 100000 --steps 30 --solver jacobi-cg
    python benchmarks/bench_dam_break.py --particles 100000 --advance-to 0.05 --set skin=0.5

The fluid fraction of the tank grows with resolution (walls scale with l0^-2, the column with
l0^-3: 27 % of the particles at 100k, 41 % at 400k), so the cost per particle-step, walls
included, grows with size even where the cost per fluid particle-step does not; both are
printed. ``--scale span`` grows the problem the other way: l0 fixed (the one of the first
size in the closed tank) and the tank periodic across its width, without side walls
(``dam_break(periodic_span=True)``), made wider; the mix of fluid and wall particles is then
the same at every size, and the cost per particle-step measures the code's scaling alone:

    python benchmarks/bench_dam_break.py --scale span --steps 6 --warmup 3
"""

from __future__ import annotations

import argparse
import json
import resource
import subprocess
import sys
import time


def spacing_for(target: int, a: float = 0.2) -> float:
    from snowmps.cases.tanks import dam_break

    # particle count scales as l0^-3: one probe, then a correction
    sp = 0.01
    for _ in range(3):
        n = dam_break(dim=3, spacing=sp, a=a).state.size
        sp *= (n / target) ** (1 / 3)
    return sp


def span_for(target: int, spacing: float, a: float = 0.2) -> float:
    """Width (m) of the periodic-span tank with about ``target`` particles at ``spacing``: at a
    fixed l0 every particle kind is proportional to the width."""
    from snowmps.cases.tanks import dam_break

    per_width = dam_break(dim=3, spacing=spacing, a=a, periodic_span=True).state.size / a
    return max(round(target / per_width / spacing), 12) * spacing


def measure(target: int, steps: int, warmup: int, options: dict, advance_to: float = 0.0,
            span_spacing: float | None = None) -> dict:
    """Time whole steps of the 3D dam break with about ``target`` particles: the closed tank
    refined to reach it, or with ``span_spacing`` (m) the periodic-span tank at that l0,
    widened to reach it."""
    import numpy as np

    from snowmps.cases.tanks import dam_break
    from snowmps.diagnostics import max_speed
    from snowmps.timestep import STAGES, Workspace, step

    # the engine's Courant 0.2, as in every figure of docs/performance.md (the case's own
    # default became 0.025 on 2026-12-22: its validated step)
    options = {"courant": 0.2, **options}
    if span_spacing is None:
        sp = spacing_for(target)
        case = dam_break(dim=3, spacing=sp, **options)
    else:
        sp = span_spacing
        case = dam_break(dim=3, spacing=sp, width=span_for(target, sp), periodic_span=True,
                         **options)
    m, s = case.model, case.state
    work = Workspace(m)
    t_sim = 0.0
    while t_sim < advance_to:  # untimed: reach a developed flow first
        dt = m.stable_dt(max_speed(s))
        step(s, m, work, dt)
        t_sim += dt
    totals = {k: 0.0 for k in STAGES}
    iters = []
    t_all = 0.0
    for k in range(warmup + steps):
        if k == warmup:  # list builds and AMG set-ups inside the measured window only
            builds0, setups0 = work.builds, work.solver.setups
        dt = m.stable_dt(max_speed(s))
        t0 = time.perf_counter()
        info = step(s, m, work, dt)
        el = time.perf_counter() - t0
        if k >= warmup:
            t_all += el
            iters.append(info.solve.iterations)
            for key, v in info.seconds.items():
                totals[key] += v
    import tempfile
    from pathlib import Path

    from snowmps.output.vtu import write_vtu

    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        write_vtu(Path(tmp) / "snapshot.vtu", s)
        output_seconds = time.perf_counter() - t0
    n = s.size
    return dict(output_seconds_per_snapshot=output_seconds, particles=n, counts=s.counts(),
                spacing_m=sp, width_m=float(case.parameters["width"]),
                periodic_span=span_spacing is not None, steps=steps,
                particle_steps_per_second=n * steps / t_all, seconds_per_step=t_all / steps,
                fluid_particle_steps_per_second=s.counts()["moving"] * steps / t_all,
                stage_seconds_per_step={k: v / steps for k, v in totals.items()},
                solver=m.solvers.solver, rtol=m.solvers.solver_rtol,
                mean_iterations=float(np.mean(iters)),
                neighbor_builds=work.builds - builds0,
                preconditioner_setups=work.solver.setups - setups0,
                peak_rss_MiB=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--particles", type=int, nargs="+", default=[100_000, 400_000])
    p.add_argument("--steps", type=int, default=20)
    p.add_argument("--warmup", type=int, default=10)
    p.add_argument("--solver", default=None)
    p.add_argument("--rtol", type=float, default=None)
    p.add_argument("--radius-laplacian", type=float, default=None)
    p.add_argument("--preconditioner-radius", type=float, default=None,
                   help="r_e (l0) of the matrix the AMG hierarchy is built on (default 2.1)")
    p.add_argument("--viscous-scheme", default=None, choices=("auto", "explicit", "implicit"),
                   help="force the viscous scheme (default auto: explicit for water)")
    p.add_argument("--advance-to", type=float, default=0.0,
                   help="simulated time (s) to run untimed before measuring (default 0: the "
                        "first steps after release)")
    p.add_argument("--set", action="append", default=[], metavar="OPTION=VALUE",
                   help="any other MPSModel option, e.g. --set skin=0.5 (repeatable)")
    p.add_argument("--scale", choices=("spacing", "span"), default="spacing",
                   help="how the sizes are reached: 'spacing' refines the closed tank (default), "
                        "'span' widens a tank periodic across its width at the l0 of the first "
                        "size (the same particle mix at every size)")
    p.add_argument("--one", action="store_true", help=argparse.SUPPRESS)
    p.add_argument("--span-spacing", type=float, default=None, help=argparse.SUPPRESS)
    args = p.parse_args()
    options = {}
    for item in args.set:
        key, _, text = item.partition("=")
        try:
            options[key] = int(text) if text.isdigit() else float(text)
        except ValueError:
            options[key] = text
    if args.solver:
        options["solver"] = args.solver
    if args.rtol:
        options["solver_rtol"] = args.rtol
    if args.radius_laplacian:
        options["radius_laplacian"] = args.radius_laplacian
    if args.preconditioner_radius:
        options["preconditioner_radius"] = args.preconditioner_radius
    if args.viscous_scheme:
        options["viscous_scheme"] = args.viscous_scheme
    if args.one:
        print(json.dumps(measure(args.particles[0], args.steps, args.warmup, options,
                                 args.advance_to, args.span_spacing)))
        return
    results = []
    span_spacing = spacing_for(args.particles[0]) if args.scale == "span" else None
    for target in args.particles:
        cmd = [sys.executable, __file__, "--one", "--particles", str(target),
               "--steps", str(args.steps), "--warmup", str(args.warmup),
               "--advance-to", str(args.advance_to)]
        if span_spacing is not None:
            cmd += ["--span-spacing", repr(span_spacing)]
        for flag, val in (("--solver", args.solver), ("--rtol", args.rtol),
                          ("--radius-laplacian", args.radius_laplacian),
                          ("--preconditioner-radius", args.preconditioner_radius),
                          ("--viscous-scheme", args.viscous_scheme)):
            if val:
                cmd += [flag, str(val)]
        for item in args.set:
            cmd += ["--set", item]
        out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
        results.append(json.loads(out.strip().splitlines()[-1]))
    for r in results:
        stages = ", ".join(f"{k} {v * 1e3:.0f}" for k, v in r["stage_seconds_per_step"].items())
        tank = (f"periodic span {r['width_m']:.3f} m, " if r["periodic_span"] else "")
        print(f"{r['particles']:>8d} particles ({tank}l0 = {r['spacing_m'] * 1e3:.2f} mm, "
              f"{r['counts']['moving']} fluid): {r['particle_steps_per_second']:,.0f} "
              f"particle-steps/s ({r['fluid_particle_steps_per_second']:,.0f} fluid), "
              f"{r['seconds_per_step']:.3f} s/step; ms/step: {stages}; "
              f"{r['solver']} rtol {r['rtol']:g}, {r['mean_iterations']:.1f} iterations, "
              f"{r['neighbor_builds']} list builds, {r['preconditioner_setups']} AMG set-ups; "
              f"VTU snapshot {r['output_seconds_per_snapshot'] * 1e3:.0f} ms; "
              f"peak RSS {r['peak_rss_MiB']:.0f} MiB")
    if len(results) >= 2:
        c0 = 1 / results[0]["particle_steps_per_second"]
        c1 = 1 / results[-1]["particle_steps_per_second"]
        f0 = 1 / results[0]["fluid_particle_steps_per_second"]
        f1 = 1 / results[-1]["fluid_particle_steps_per_second"]
        print(f"cost per particle-step grows {100 * (c1 / c0 - 1):+.0f} % from "
              f"{results[0]['particles']} to {results[-1]['particles']} particles "
              f"(per fluid particle-step {100 * (f1 / f0 - 1):+.0f} %)")
    print(json.dumps(results))


if __name__ == "__main__":
    main()
