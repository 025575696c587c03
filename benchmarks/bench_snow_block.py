"""Speed of the snow rheology: a Bingham-dilatant snow block sliding down a 3D chute.

Prints particle-steps per second over whole steps (walls included), seconds per stage per
step (``viscous_solve`` is the implicit viscous solve, ``rheology`` the shear rate and eta'),
the time step achieved against the largest one an explicit viscous term would allow
(D l0^2 rho / eta'_max, D = 0.1), viscous-solve iterations and peak memory. The block is
released and first advanced untimed to ``--advance-to`` seconds so that it flows.

    python benchmarks/bench_snow_block.py                      # ~100k particles
    python benchmarks/bench_snow_block.py --particles 30000 --steps 10 --advance-to 0.05
"""

from __future__ import annotations

import argparse
import json
import resource
import time


def spacing_for(target: int) -> float:
    from snowmps.cases.slope import snow_block

    sp = 0.01
    for _ in range(3):
        sp *= (snow_block(spacing=sp).state.size / target) ** (1 / 3)
    return sp


def measure(target, steps, warmup, advance_to, scheme, viscous_solver="amg-cg",
            viscous_form="stress"):
    import numpy as np
    from stepping import advance, next_dt

    from snowmps.cases.slope import snow_block
    from snowmps.diagnostics import max_speed
    from snowmps.physics.viscosity import explicit_limit
    from snowmps.timestep import STAGES, Workspace, step

    sp = spacing_for(target)
    case = snow_block(spacing=sp, viscous_scheme=scheme, viscous_solver=viscous_solver,
                      viscous_form=viscous_form)
    m, s = case.model, case.state
    work = Workspace(m)

    t = advance(s, m, work, advance_to)
    totals = {k: 0.0 for k in STAGES}
    t_all, dts, limits, viters, implicit = 0.0, [], [], [], 0
    for k in range(warmup + steps):
        dt = next_dt(s, m)
        t0 = time.perf_counter()
        info = step(s, m, work, dt)
        el = time.perf_counter() - t0
        if k >= warmup:
            t_all += el
            dts.append(dt)
            limits.append(explicit_limit(float(s.viscosity.max()), m.material.density,
                                         m.spacing, m.time.diffusion_number))
            viters.append(info.viscous.iterations if info.viscous else 0)
            implicit += info.viscous is not None
            for key, v in info.seconds.items():
                totals[key] += v
    n = s.size
    return dict(particles=n, counts=s.counts(), spacing_m=sp, steps=steps, scheme=scheme,
                viscous_solver=viscous_solver, viscous_form=viscous_form, viscous_setups=work.viscous_solver.setups,
                implicit_steps=implicit, particle_steps_per_second=n * steps / t_all,
                seconds_per_step=t_all / steps,
                stage_seconds_per_step={k: v / steps for k, v in totals.items()},
                mean_dt_s=float(np.mean(dts)), explicit_viscous_dt_limit_s=float(np.min(limits)),
                max_viscosity_Pa_s=float(s.viscosity.max()),
                mean_viscous_iterations=float(np.mean(viters)),
                max_speed_m_s=max_speed(s), simulated_time_s=t,
                peak_rss_MiB=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--particles", type=int, default=100_000)
    p.add_argument("--steps", type=int, default=20)
    p.add_argument("--warmup", type=int, default=5)
    p.add_argument("--advance-to", type=float, default=0.1,
                   help="simulated time (s) run untimed before measuring (default 0.1)")
    p.add_argument("--scheme", default="auto", choices=("auto", "implicit", "explicit"),
                   help="viscous scheme (explicit is limited by the viscous time step)")
    p.add_argument("--viscous-solver", default="jacobi-cg", choices=("amg-cg", "pyamg-cg", "jacobi-cg"))
    p.add_argument("--viscous-form", default="stress", choices=("pairwise", "stress"),
                   help="discretisation of the viscous term (physics/stress.py)")
    args = p.parse_args()
    r = measure(args.particles, args.steps, args.warmup, args.advance_to, args.scheme,
                args.viscous_solver, args.viscous_form)
    stages = ", ".join(f"{k} {v * 1e3:.0f}" for k, v in r["stage_seconds_per_step"].items())
    print(f"{r['particles']} particles (l0 = {r['spacing_m'] * 1e3:.2f} mm, "
          f"{r['counts']['moving']} snow), scheme {r['scheme']}, {r['viscous_form']} form, "
          f"{r['viscous_solver']} "
          f"({r['implicit_steps']}/{r['steps']} steps implicit): "
          f"{r['particle_steps_per_second']:,.0f} particle-steps/s, "
          f"{r['seconds_per_step'] * 1e3:.0f} ms/step")
    print(f"  stages (ms/step): {stages}")
    print(f"  dt achieved {r['mean_dt_s']:.3g} s; an explicit viscous term would allow "
          f"{r['explicit_viscous_dt_limit_s']:.3g} s (eta'_max {r['max_viscosity_Pa_s']:.3g} "
          f"Pa s): {r['mean_dt_s'] / r['explicit_viscous_dt_limit_s']:,.0f} x larger")
    print(f"  viscous-solve iterations (all components) {r['mean_viscous_iterations']:.1f}, "
          f"viscous preconditioner set-ups {r['viscous_setups']}, "
          f"max speed {r['max_speed_m_s']:.2f} m/s at t = {r['simulated_time_s']:.3f} s, "
          f"peak memory {r['peak_rss_MiB']:.0f} MiB")
    print(json.dumps(r))


if __name__ == "__main__":
    main()
