"""The erosion-deposition stage (Saito et al. 2012, Eq. 23; physics/erosion.py)."""

from __future__ import annotations

import numpy as np

from ..operators import absent
from ..physics.erosion import apply_transitions, transitions
from ..state import Kind


def erode(ctx) -> None:
    """Moving <-> erodible transitions at the end of the step; a change of kinds changes the
    matrices' size, so the preconditioners are dropped."""
    ctx.deposited, ctx.eroded = erosion_deposition(ctx.state, ctx.model, ctx.nb, ctx.period,
                                                   ctx.work.walls)
    if ctx.deposited or ctx.eroded:
        ctx.work.invalidate_solvers()


def erosion_deposition(state, model, nb, period, walls=None) -> tuple[int, int]:
    """Eq. 23 (physics/erosion.py); returns (deposited, eroded). ``walls``: the wall model,
    whose surfaces support the snow and tilt the bed (None or particle walls: nothing)."""
    e = model.erosion
    speed = np.linalg.norm(state.velocity, axis=1)
    state.mobilised |= (state.kind == Kind.MOVING) & (speed >= e.deposition_speed)
    g = model.gravity_vector
    down = g / max(float(np.linalg.norm(g)), 1e-300)
    reach = max(model.re_density, e.contact_distance * model.spacing)
    rho = model.material.density
    cos_cone = np.cos(np.radians(e.support_cone_deg))
    support = bed = None
    surface = walls.bed(state.position, state.kind == Kind.MOVING,
                        e.contact_distance * model.spacing, down, cos_cone) if walls else None
    if surface is not None:
        support, bed = surface
    deposit, erode = transitions(state.position, state.velocity, state.kind, state.pressure,
                                 state.mobilised, *nb.within(reach), down, model.re_density,
                                 e.contact_distance * model.spacing,
                                 cos_cone,
                                 model.rheology.adhesive_force, model.rheology.tan_phi,
                                 e.deposition_speed, e.erosion_speed,
                                 0.5 * rho * float(np.linalg.norm(g)) * model.spacing,
                                 period, absent(support, dtype=np.bool_), absent(bed, 3),
                                 e.rule == "paper")
    apply_transitions(state, deposit, erode)
    return int(deposit.sum()), int(erode.sum())
