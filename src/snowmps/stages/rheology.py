"""The rheology stage: shear rate (Eq. 4 on u) and effective viscosity eta' (Eq. 22) at u^m,
with tau0 from the pressure of the previous step."""

from __future__ import annotations

import numpy as np

from ..physics.overburden import coulomb_normal_stress, overburden_pressure
from ..physics.rheology import shear_rate
from ..state import Kind
from ..walls.stamps import wall_part


def rheology(ctx) -> None:
    """gdot and eta' per particle; the wall model gives the moving particles' wall gaps for the
    mirrored no-slip condition (and, with surface walls, the walls' part of grad u)."""
    s = ctx.state
    ctx.work.walls.begin(ctx)
    ctx.work.strength = coulomb_strength(ctx)
    ctx.shear_rate, ctx.viscosity = effective_viscosity(s, ctx.model, ctx.nb, ctx.moving,
                                                        ctx.gap, ctx.period, ctx.volume,
                                                        wall_part(ctx.wall_now, "s"),
                                                        ctx.work.strength)
    s.shear_rate, s.viscosity = ctx.shear_rate, ctx.viscosity


def effective_viscosity(state, model, nb, moving: np.ndarray, gap: np.ndarray, period,
                        volume: np.ndarray | None = None,
                        wall_s: np.ndarray | None = None,
                        strength=None) -> tuple[np.ndarray, np.ndarray]:
    """Shear rate (1/s) and eta' (Pa s) per particle at the start of the step (Eq. 22 with the
    pressure of the previous step in tau0). Fixed particles get eta' = 0 (unused).
    ``strength``: :func:`coulomb_strength` (None: tau0 from the pressure itself)."""
    eta0 = model.dynamic_viscosity
    if model.rheology.is_newtonian:
        return np.zeros(state.size), np.where(moving, eta0, 0.0)
    gdot = shear_rate(state.position, state.velocity, *nb.within(model.re_shear_rate), moving,
                      model.re_shear_rate, model.lattice_shear_rate.n0, model.dim,
                      state.wall_depth, gap, model.viscous.wall_mirror_beta_max, period, volume,
                      wall_s)
    eta = model.rheology.viscosity(gdot, coulomb_normal_stress(strength, state.pressure), eta0)
    eta[~moving] = 0.0
    return gdot, eta


def coulomb_strength(ctx):
    """What tau0 takes besides the pressure (physics/overburden.py), for this step: the
    overburden floor p_ob with ``normal_stress = "overburden"`` and the factor
    tan(delta)/tan(phi) at the snow within l0 of a wall with a bed friction angle; None when
    neither applies (Newtonian, or the paper's tau0 = c + p tan(phi))."""
    model, s = ctx.model, ctx.state
    rh = model.rheology
    if rh.is_newtonian:
        return None
    floor = factor = None
    if rh.normal_stress == "overburden":
        snow = (s.kind == Kind.MOVING) | (s.kind == Kind.ERODIBLE)
        reach = max(model.re_density, 1.8 * model.spacing)
        floor = overburden_pressure(s.position, *ctx.nb.within(reach), ctx.moving, snow,
                                    model.spacing, model.re_density, ctx.period,
                                    model.gravity_vector, model.material.density,
                                    wall_part(ctx.wall_now, "g"))
    if rh.bed_ratio != 1.0:
        factor = np.where(ctx.moving & (ctx.gap < model.spacing), rh.bed_ratio, 1.0)
    if floor is None and factor is None:
        return None
    return floor, factor
