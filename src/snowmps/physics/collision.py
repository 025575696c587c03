"""Collision of particles closer than a fraction of l0 (Koshizuka & Oka 1996; Lee et al. 2011).

Two particles closer than ``distance`` that approach each other exchange normal momentum with
restitution coefficient e: a moving pair (equal masses) each loses (1 + e)/2 of the relative
normal velocity; against a fixed particle (wall, erodible) the moving particle loses (1 + e) of
it (infinite mass). Velocity changes are computed from the pre-collision velocities of all
pairs at once (Jacobi style), so the result does not depend on the particle order; positions
are moved by the velocity change times dt, as in the original scheme.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..operators import close_pair


@nb.njit(parallel=True, cache=True)
def collide(position, velocity, indptr, indices, moving, distance, restitution, dt,
            period):
    """Collisions of moving particles (module docstring); returns (position, velocity, hits).
    ``period``: periodic box lengths (m, 0 = open axis), see :mod:`snowmps.operators`; the
    moved positions are not wrapped (the step does that)."""
    n = position.shape[0]
    new_velocity = velocity.copy()
    new_position = position.copy()
    hits = np.zeros(n, dtype=np.int32)
    d2 = distance * distance
    rows_on = np.flatnonzero(moving)  # balanced threads (see operators.py)
    for slot in nb.prange(rows_on.shape[0]):
        i = rows_on[slot]
        ux = 0.0
        uy = 0.0
        uz = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            r, ex, ey, ez, vsep = close_pair(position, velocity, i, j, d2, period)
            vn = -vsep  # closing speed along the line of centres (positive when approaching)
            if r == 0.0 or vn <= 0.0:
                continue
            share = 0.5 if moving[j] else 1.0
            f = (1.0 + restitution) * share * vn
            ux -= f * ex
            uy -= f * ey
            uz -= f * ez
            hits[i] += 1
        new_velocity[i, 0] += ux
        new_velocity[i, 1] += uy
        new_velocity[i, 2] += uz
        new_position[i, 0] += ux * dt
        new_position[i, 1] += uy * dt
        new_position[i, 2] += uz * dt
    return new_position, new_velocity, int(hits.sum())
