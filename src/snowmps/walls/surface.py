"""Walls as surfaces: the particle state holds only the snow, and the walls' part of every MPS
sum comes from the distance to the wall surface (walls/stamps.py; walls/geometry.py for the
bodies). Selected with ``[numerics] walls = "surface"`` (``WallSettings.wall_model``).

What the walls do in a step (docs/walls.md):

* Eq. 7 and Eq. 19: the wall adds its share to n* and to the neighbour count, so a particle at
  rest on the bed has the number density of the interior and is not taken for free surface;
* the pressure equation: no wall unknowns; the wall's pressure is the particle's own
  continued hydrostatically into the wall (walls/stamps.py), which puts the wall's part of
  Eq. 5 on the right-hand side; the wall at rest enters the divergence of u* with the flow's
  own velocity u* - g dt (gravity's part is in the hydrostatic wall pressure), so snow
  driven into a wall builds the pressure that stops it;
* Eq. 4: the wall's part of grad p is that same continuation (and, with the corrected
  gradient, the wall's share of the moment matrix);
* viscosity and shear rate: the mirrored no-slip velocity (physics/walls.py), the wall's part
  of the Laplacian on the diagonal;
* close to the wall: the dynamic stabilisation's wall analogue pushes a particle closer than
  ``STABILISATION_GAP`` l0 away, and no particle may end closer than ``MIN_GAP`` l0 to a
  surface or cross one (a swept test along each position update, so thin plates hold too);
  its velocity into the wall is then reflected with the restitution;
* erosion: a moving particle rests on the bed when a surface lies below it within the
  contact distance; the bed's direction includes the wall's;
* forces on obstacles: the pairwise pressure form of physics/forces.py between the snow and
  the virtual points of the obstacle's bodies.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..state import Kind
from .base import WallModel
from .geometry import body_distance
from .stamps import COLUMNS, stamp_offsets, wall_sums

MIN_GAP = 0.25  # l0: no particle centre comes closer to a wall surface
STABILISATION_GAP = 0.4  # l0: closer than this, the wall's dynamic stabilisation acts


class SurfaceWalls(WallModel):
    name = "surface"

    def __init__(self, model, geometry):
        if geometry is None:
            raise ValueError("the surface wall model needs the case's wall geometry "
                             "(Case.walls); this case has none")
        self.model = model
        self.geometry = geometry
        self.arrays = geometry.arrays()
        m = model
        self.reach = m.re_laplacian
        self.offsets = stamp_offsets(self.reach, m.spacing, m.dim)
        self._last = None  # (position, rows, sums) of the last call (sums)

    # -- the WallModel contract
    def list_rows(self, state):
        return np.ones(state.size, dtype=np.bool_), None

    def pressure_carriers(self, state, neighbors):
        return np.zeros(state.size, dtype=np.bool_)

    def ppe_rows(self, has_pressure, walls, neighbors, solver):
        return has_pressure

    @classmethod
    def prepare_state(cls, state, model):
        fixed = (state.kind == Kind.INNER_WALL) | (state.kind == Kind.DUMMY_WALL)
        if fixed.any():
            state.permute(~fixed)
        return state

    # -- the sums
    def sums(self, position, rows, tag: int = -2) -> np.ndarray:
        """(n, WIDTH) wall sums at ``position`` for ``rows`` (walls/stamps.py); their pressure
        columns hold the wall's pressure less the particle's own.

        A particle's row depends on its own position alone, so the last call's sums serve
        again when the positions are the same and ``rows`` are among its rows (the erosion
        stage's sums at the end of a step are the next step's at r^m unless the particles
        were reordered or snow was eroded): one of the three passes of a step saved, the
        same bits."""
        last = self._last
        if (tag == -2 and last is not None and position.shape == last[0].shape
                and not (rows & ~last[1]).any() and np.array_equal(position, last[0])):
            out = last[2].copy()
            out[~rows] = 0.0
            return out
        m = self.model
        out = wall_sums(position, rows, *self.arrays, self.offsets, m.spacing, m.dim,
                        m.re_density, m.re_laplacian, m.re_shear_rate, self.reach,
                        m.material.density, m.gravity_vector,
                        m.viscous.wall_mirror_beta_max, tag)
        if tag == -2:
            self._last = (position.copy(), rows.copy(), out.copy())
        return out

    def begin(self, ctx) -> None:
        """At r^m: the no-slip terms of the moving particles (gap, beta-weighted sums)."""
        ctx.wall_now = self.sums(ctx.state.position, ctx.moving)
        ctx.gap = np.ascontiguousarray(ctx.wall_now[:, COLUMNS["gap"]])

    def at_star(self, ctx) -> None:
        """At r*: the pressure terms of the pressure-carrying particles."""
        ctx.wall_star = self.sums(ctx.r_star, ctx.has_pressure)

    def keep_out(self, ctx, before, after, velocity) -> None:
        """In place: moving particles that came closer than MIN_GAP l0 to a surface (or
        crossed one) between ``before`` and ``after`` are put back MIN_GAP l0 in front of it,
        their velocity into it reflected with the restitution."""
        m = self.model
        keep_out(before, after, velocity, ctx.moving, *self.arrays[:7], MIN_GAP * m.spacing,
                 m.pressure.restitution, 0.5 * min(self.geometry.thinnest, m.spacing))

    def stabilise(self, ctx, velocity) -> np.ndarray:
        """The wall's share of the dynamic stabilisation (physics/pressure.py, on when it is):
        a particle closer to a surface than ``STABILISATION_GAP`` l0 has its velocity towards
        the wall changed so that it separates at relaxation * (gap0 - gap) / dt; the wall
        takes none of it. (The particle layers' analogue would act below l0/2, where a
        particle comes within l0 of the nearest wall particle; at l0/2 it acted on the resting
        bottom layer of a still tank, whose gap is a little under l0/2, and made the floor
        pressure swing by 7 % against 0.2 % at 0.4 l0.)"""
        p, l0 = self.model.pressure, self.model.spacing
        target = STABILISATION_GAP * l0
        s = ctx.wall_star
        gap = s[:, COLUMNS["gap"]]
        n = s[:, COLUMNS["normal"]]
        close = ctx.moving & (gap < target)
        dv = np.zeros_like(velocity)
        if close.any():
            un = np.einsum("ij,ij->i", velocity[close], n[close])
            need = p.ds_relaxation * (target - gap[close]) / ctx.dt - un
            need = np.maximum(need, 0.0)
            dv[close] = need[:, None] * n[close]
        return dv

    def obstacle_forces(self, state, neighbors, model, period, n_obstacles):
        """(n_obstacles, 3) force (N) of the snow's pressure on each obstacle and its peak
        pressure (Pa): the pairwise form V d/n0 sum (p_i + p_k) r w / r^2 over the snow and
        the virtual points of the obstacle's bodies (p_k the hydrostatic continuation)."""
        m = self.model
        c = m.particle_volume * m.dim / m.lattice_density.n0
        moving, pressure = state.kind == Kind.MOVING, state.pressure
        force = np.zeros((n_obstacles, 3))
        peak = np.zeros(n_obstacles)
        for t in range(n_obstacles):
            s = self.sums(state.position, moving, tag=t)
            g, hg = s[:, COLUMNS["g"]], s[:, COLUMNS["hg"]]
            force[t] = c * (2.0 * pressure[:, None] * g + hg).sum(axis=0)
            touching = np.abs(g).sum(axis=1) > 0
            peak[t] = float(pressure[touching].max(initial=0.0))
        return force, peak

    def bed(self, position, moving, contact, down, cos_cone):
        """(supported, bed direction) of the moving particles for Eq. 23: a surface within
        ``contact`` below the particle (its nearest virtual point, l0/2 under the surface,
        within the support cone around ``down``), and the wall's part of the bed direction
        sum w r / r^2."""
        s = self.sums(position, moving)
        gap = s[:, COLUMNS["gap"]]
        n = s[:, COLUMNS["normal"]]
        supported = (gap + 0.5 * self.model.spacing < contact) & (-(n @ down) > cos_cone)
        return supported & moving, np.ascontiguousarray(s[:, COLUMNS["g"]])

    def domain(self):
        return self.geometry.domain

    def obstacle_extents(self, n_obstacles, direction):
        return [self.geometry.extent(k, direction) for k in range(n_obstacles)]


@nb.njit(parallel=True, cache=True)
def keep_out(before, after, velocity, moving, kinds, params, plane_ptr, planes, grid_ptr,
             grid_shape, grid_data, min_gap, restitution, step):
    n_bodies = kinds.shape[0]
    for i in nb.prange(after.shape[0]):
        if not moving[i]:
            continue
        dx = after[i, 0] - before[i, 0]
        dy = after[i, 1] - before[i, 1]
        dz = after[i, 2] - before[i, 2]
        length = np.sqrt(dx * dx + dy * dy + dz * dz)
        samples = max(1, int(np.ceil(length / step)))
        for s in range(1, samples + 1):  # the first sample along the path too close to a wall
            t = s / samples
            x = before[i, 0] + t * dx
            y = before[i, 1] + t * dy
            z = before[i, 2] + t * dz
            worst = np.inf
            nx = ny = 0.0
            nz = 1.0
            for b in range(n_bodies):
                phi, ax, ay, az = body_distance(b, x, y, z, kinds, params, plane_ptr, planes,
                                                grid_ptr, grid_shape, grid_data)
                if phi < worst:
                    worst, nx, ny, nz = phi, ax, ay, az
            if worst < min_gap:
                push = min_gap - worst
                after[i, 0] = x + push * nx
                after[i, 1] = y + push * ny
                after[i, 2] = z + push * nz
                un = velocity[i, 0] * nx + velocity[i, 1] * ny + velocity[i, 2] * nz
                if un < 0.0:
                    k = (1.0 + restitution) * un
                    velocity[i, 0] -= k * nx
                    velocity[i, 1] -= k * ny
                    velocity[i, 2] -= k * nz
                break
