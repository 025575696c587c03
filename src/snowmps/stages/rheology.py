"""The rheology stage: shear rate (Eq. 4 on u) and effective viscosity eta' (Eq. 22) at u^m,
with tau0 from the pressure of the previous step."""

from __future__ import annotations

import numpy as np

from ..operators import absent, as_period, as_volume
from ..physics.bed import bed_load, bed_rows, slip_gap
from ..physics.overburden import coulomb_normal_stress, overburden
from ..physics.rheology import shear_rate
from ..walls.stamps import COLUMNS, wall_part


def rheology(ctx) -> None:
    """gdot and eta' per particle; the wall model gives the moving particles' wall gaps for the
    mirrored no-slip condition (and, with surface walls, the walls' part of grad u)."""
    s = ctx.state
    ctx.work.walls.begin(ctx)
    rh = ctx.model.rheology
    weight = None
    if rh.bed_friction == "coulomb" or (rh.normal_stress == "overburden"
                                        and not rh.is_newtonian):
        weight = snow_overburden(ctx)
    if rh.bed_friction == "coulomb":
        coulomb_bed(ctx, *weight)
    ctx.work.strength = coulomb_strength(ctx, None if weight is None else weight[0])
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
                      state.wall_depth, gap, model.viscous.wall_mirror_beta_max, as_period(period),
                      as_volume(volume), absent(wall_s, 3))
    eta = model.rheology.viscosity(gdot, coulomb_normal_stress(strength, state.pressure), eta0)
    eta[~moving] = 0.0
    return gdot, eta


def snow_overburden(ctx):
    """(p_ob, (g . -n)_+, bed normal n) of the moving particles (physics/overburden.py)."""
    model, s = ctx.model, ctx.state
    snow = ctx.moving | ctx.erodible
    reach = max(model.re_density, 1.8 * model.spacing)
    return overburden(s.position, *ctx.nb.within(reach), ctx.moving, snow, model.spacing,
                      model.re_density, ctx.period, model.gravity_vector,
                      model.material.density, wall_part(ctx.wall_now, "g"))


def coulomb_bed(ctx, p_ob, normal_gravity, normal) -> None:
    """The Coulomb bed (physics/bed.py): the bed rows, their load sigma_b, and free-slip walls
    (the moving particles' gaps marked -inf; the surface walls' no-slip and gradient parts
    zeroed)."""
    model, s = ctx.model, ctx.state
    bed = bed_rows(ctx.moving, ctx.gap, model.spacing)
    ctx.bed = bed
    ctx.bed_normal = normal
    load = bed_load(s.pressure, p_ob, normal_gravity, model.material.density, model.spacing)
    ctx.bed_load = np.where(bed, load, 0.0)
    # the particle stress's stencil is cut by these free-slip walls: traction-free there (all
    # rows within r_e,shear: with the first layer only, blocks on 34 deg slid 12-14 % slow)
    ctx.slip_cut = ctx.moving & (ctx.gap < model.re_shear_rate)
    ctx.wall_reach = ctx.moving & (ctx.gap < model.re_density)  # wall particles in Eq. 4
    # free slip wherever the walls reach into the viscous term, not only in the first layer:
    # the second and third layers' pairs with the wall would hold a plug back by viscosity
    ctx.gap = slip_gap(ctx.gap, ctx.moving)
    if ctx.wall_now is not None:
        ctx.wall_now[:, COLUMNS["b"]] = 0.0
        ctx.wall_now[:, COLUMNS["s"]] = 0.0


def coulomb_strength(ctx, floor=None):
    """What tau0 takes besides the pressure (physics/overburden.py), for this step: the
    overburden floor p_ob with ``normal_stress = "overburden"`` and the factor
    tan(delta)/tan(phi) at the snow within l0 of a wall with a bed friction angle; None when
    neither applies (Newtonian, or the paper's tau0 = c + p tan(phi))."""
    model = ctx.model
    rh = model.rheology
    if rh.is_newtonian:
        return None
    factor = None
    if rh.normal_stress != "overburden":
        floor = None
    if rh.bed_ratio != 1.0 and rh.bed_friction != "coulomb":
        factor = np.where(ctx.moving & (ctx.gap < model.spacing), rh.bed_ratio, 1.0)
    if floor is None and factor is None:
        return None
    return floor, factor
