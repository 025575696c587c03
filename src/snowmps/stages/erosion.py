"""The erosion-deposition stage (Saito et al. 2012, Eq. 23; physics/erosion.py)."""

from __future__ import annotations

import numpy as np

from ..physics.erosion import apply_transitions, transitions
from ..state import Kind


def erode(ctx) -> None:
    """Moving <-> erodible transitions at the end of the step; a change of kinds changes the
    matrices' size, so the preconditioners are dropped."""
    ctx.deposited, ctx.eroded = erosion_deposition(ctx.state, ctx.model, ctx.nb, ctx.period)
    if ctx.deposited or ctx.eroded:
        ctx.work.invalidate_solvers()


def erosion_deposition(state, model, nb, period) -> tuple[int, int]:
    """Eq. 23 (physics/erosion.py); returns (deposited, eroded)."""
    e = model.erosion
    speed = np.linalg.norm(state.velocity, axis=1)
    state.mobilised |= (state.kind == Kind.MOVING) & (speed >= e.deposition_speed)
    g = model.gravity_vector
    down = g / max(float(np.linalg.norm(g)), 1e-300)
    reach = max(model.re_density, e.contact_distance * model.spacing)
    rho = model.material.density
    deposit, erode = transitions(state.position, state.velocity, state.kind, state.pressure,
                                 state.mobilised, *nb.within(reach), down, model.re_density,
                                 e.contact_distance * model.spacing,
                                 np.cos(np.radians(e.support_cone_deg)),
                                 model.rheology.adhesive_force, model.rheology.tan_phi,
                                 e.deposition_speed, e.erosion_speed,
                                 0.5 * rho * float(np.linalg.norm(g)) * model.spacing,
                                 period)
    apply_transitions(state, deposit, erode)
    return int(deposit.sum()), int(erode.sum())
