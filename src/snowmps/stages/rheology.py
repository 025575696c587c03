"""The rheology stage: shear rate (Eq. 4 on u) and effective viscosity eta' (Eq. 22) at u^m,
with tau0 from the pressure of the previous step."""

from __future__ import annotations

import numpy as np

from ..physics.rheology import shear_rate
from ..walls.stamps import wall_part


def rheology(ctx) -> None:
    """gdot and eta' per particle; the wall model gives the moving particles' wall gaps for the
    mirrored no-slip condition (and, with surface walls, the walls' part of grad u)."""
    s = ctx.state
    ctx.work.walls.begin(ctx)
    ctx.shear_rate, ctx.viscosity = effective_viscosity(s, ctx.model, ctx.nb, ctx.moving,
                                                        ctx.gap, ctx.period, ctx.volume,
                                                        wall_part(ctx.wall_now, "s"))
    s.shear_rate, s.viscosity = ctx.shear_rate, ctx.viscosity


def effective_viscosity(state, model, nb, moving: np.ndarray, gap: np.ndarray, period,
                        volume: np.ndarray | None = None,
                        wall_s: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Shear rate (1/s) and eta' (Pa s) per particle at the start of the step (Eq. 22 with the
    pressure of the previous step in tau0). Fixed particles get eta' = 0 (unused)."""
    eta0 = model.dynamic_viscosity
    if model.rheology.is_newtonian:
        return np.zeros(state.size), np.where(moving, eta0, 0.0)
    gdot = shear_rate(state.position, state.velocity, *nb.within(model.re_shear_rate), moving,
                      model.re_shear_rate, model.lattice_shear_rate.n0, model.dim,
                      state.wall_depth, gap, model.viscous.wall_mirror_beta_max, period, volume,
                      wall_s)
    eta = model.rheology.viscosity(gdot, state.pressure, eta0)
    eta[~moving] = 0.0
    return gdot, eta
