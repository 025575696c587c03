"""What the benchmarks share: the time step a run would take and an untimed advance."""

from __future__ import annotations


def next_dt(state, model) -> float:
    """The step of Simulation's rule: the model's stable dt at the snow's speed and its
    largest viscosity."""
    from snowmps.diagnostics import max_speed

    eta = max(float(state.viscosity.max(initial=0.0)), model.dynamic_viscosity)
    return model.stable_dt(max_speed(state), eta)


def advance(state, model, work, until: float) -> float:
    """Whole steps, untimed, until the simulated time reaches ``until``; returns it."""
    from snowmps.timestep import step

    t = 0.0
    while t < until:
        dt = next_dt(state, model)
        step(state, model, work, dt)
        t += dt
    return t
