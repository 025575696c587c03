"""Walls as particle layers (Saito et al. 2012, Figs. 2-3; Koshizuka & Oka 1996).

Inner-wall particles carry pressure and are solved with the snow; dummy-wall particles behind
them only complete the number density. The no-slip condition mirrors the snow's velocity into
the wall particles by their depth below the wall face (physics/walls.py). Walls out of reach
of the snow are left out of the neighbour lists and of the pressure equation
(``Performance.active_walls_only``; docs/performance.md).
"""

from __future__ import annotations

import numba
import numpy as np

from ..geometry import refine_wall_face
from ..physics.forces import obstacle_forces
from ..physics.walls import wall_gap
from ..state import Kind
from .base import WallModel


class ParticleWalls(WallModel):
    name = "particles"

    def __init__(self, model):
        self.active_only = model.performance.active_walls_only
        self.amg = model.solvers.solver == "amg-cg"
        self._ppe_rows: np.ndarray | None = None  # see ppe_rows

    def list_rows(self, state):
        """Rows: every particle but the dummy walls (they are only ever neighbours). With
        ``active_walls_only`` only the particles within two list radii of the snow (moving or
        erodible) get rows: on a chute or a DEM the walls far from the snow are most of the
        particles."""
        rows = state.kind != Kind.DUMMY_WALL
        seed = None
        if self.active_only:
            seed = (state.kind == Kind.MOVING) | (state.kind == Kind.ERODIBLE)
        return rows, seed

    def pressure_carriers(self, state, neighbors):
        """The inner walls, or with ``active_walls_only`` those with snow in their list."""
        inner = state.kind == Kind.INNER_WALL
        if not self.active_only:
            return inner
        snow = (state.kind == Kind.MOVING) | (state.kind == Kind.ERODIBLE)
        return active_walls(inner, snow, neighbors.indptr, neighbors.indices)

    def ppe_rows(self, has_pressure, walls, neighbors, solver):
        """The PPE's rows: the pressure-carrying particles plus spare rows for the inner walls
        (``walls``) that may become active soon, kept while the AMG hierarchy is kept.

        With ``active_walls_only`` the set of active walls changes at almost every neighbour
        list build in a moving flow, and with it the matrix size, which forced a new AMG
        hierarchy each time (measured: 3D dam break at t = 0.05 s, 100k particles, 5 set-ups
        in 10 steps, 90 ms per step). The row set is therefore chosen when a hierarchy is
        built: the active walls plus the inner walls that have an active wall or a fluid
        particle in their list (one more list radius, about 3.4 l0, of margin). Walls in it
        that are not active get decoupled spare rows (physics/pressure.assemble_ppe), so the
        pressures are those of the plain system. It is chosen anew when the hierarchy is
        dropped (stale, reorder, erosion) or when an active wall falls outside it. Meanwhile
        amg-cg smooths with the current step's matrix once CG needs more iterations than after
        the build (``ThreadedVCycle.refresh_fine``). Measured at t = 0.05 s: 1 set-up instead
        of 5 in 10 steps, 15 CG iterations instead of 14, 263,008 instead of 229,890
        particle-steps/s.
        """
        if not (self.active_only and self.amg):
            return has_pressure  # (jacobi-cg keeps nothing; pyamg-cg cannot refresh its cycle)
        rows = self._ppe_rows
        if (rows is None or rows.shape != has_pressure.shape
                or not solver.has_preconditioner or (has_pressure & ~rows).any()):
            rows = has_pressure | active_walls(walls, has_pressure, neighbors.indptr,
                                               neighbors.indices)
            self._ppe_rows = rows
            solver.invalidate()  # a new row set: a new hierarchy
        return rows

    @classmethod
    def prepare_state(cls, state, model):
        """Fig. 3's wall layout (``wall_refinement = 2``): the walls' face layer completed to
        l0/2 along the wall by volume-less guards (geometry.refine_wall_face), once: a state
        restored from a checkpoint already carries them."""
        if model.walls.wall_refinement == 2 and state.volumes.shape[0] == 0:
            return refine_wall_face(state, model.spacing, model.dim, model.periodic_lo,
                                    model.periodic_length)
        return state

    def begin(self, ctx) -> None:
        """The moving particles' gap to the wall face, from their wall neighbours."""
        nb = ctx.nb
        ctx.gap = wall_gap(ctx.state.position, nb.indptr, nb.indices, ctx.moving,
                           ctx.state.wall_depth, ctx.period)

    def obstacle_forces(self, state, neighbors, model, period, n_obstacles):
        """physics/forces.py over the snow's pairs with the obstacles' particles."""
        m = model
        return obstacle_forces(state.position, state.pressure, state.kind == Kind.MOVING,
                               state.tag, neighbors.indptr, neighbors.indices, n_obstacles,
                               m.re_density, m.lattice_density.n0, m.dim, m.particle_volume,
                               period, state.volumes)


@numba.njit(parallel=True, cache=True)
def active_walls(inner, fluid, indptr, indices):
    """Inner-wall particles with a fluid (moving or erodible) particle in their neighbour list.

    The list reaches r_e,lap + skin, beyond the r_e of the pressure gradient, so a wall
    particle outside it influences no fluid particle in this step; leaving it out of the
    pressure equation is exact for the fluid up to its effect on the active walls' own
    Laplacian at the edge of the active zone. In a chute the walls outside the snow's reach are
    most of the particles (docs/performance.md)."""
    out = np.zeros(inner.shape[0], dtype=np.bool_)
    rows_on = np.flatnonzero(inner)  # balanced threads (see operators.py)
    for slot in numba.prange(rows_on.shape[0]):
        i = rows_on[slot]
        for k in range(indptr[i], indptr[i + 1]):
            if fluid[indices[k]]:
                out[i] = True
                break
    return out
