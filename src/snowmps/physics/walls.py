"""No-slip wall particles for the viscous term: the mirrored wall velocity.

A wall particle j at depth d_j below the wall face, seen from a fluid particle i at distance
d_i above it, carries the mirrored velocity u_j = -(d_j / d_i) u_i, so that the velocity is
zero on the face itself; the pair's velocity difference is beta u_i with
beta = min(beta_max, 1 + d_j / d_i) (Morris, Fox & Zhu 1997). beta_max = 1 gives the plain
zero-velocity wall particles of Koshizuka & Oka (1996), whose flattened velocity extension
drags too little: measured on Newtonian plane Poiseuille flow at H = 10 l0 the L2 error of the
profile is 20 % with plain walls, 7.8 % with Morris's beta_max = 1.5, 2.7 % with 3 and 1.7 %
with no cap; the default 6 covers the lattice geometry at r_e,lap = 3.1 l0 (1 + 2.5/0.5).
Wall depths come from the geometry (``ParticleState.wall_depth``); particles without one keep
their own velocity (normally 0).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..operators import displacement


@nb.njit(inline="always")
def wall_factor(gap_i, depth_j, beta_max):
    """beta of the mirrored no-slip condition for fluid i at ``gap_i`` above the wall face and
    wall particle j at ``depth_j`` below it (1: plain zero velocity). ``gap_i = -inf`` marks a
    free-slip row (the Coulomb bed, physics/bed.py): 0 for a wall particle, which, at rest,
    then adds nothing (an erodible particle, without a depth, keeps its no-slip 1)."""
    if gap_i == -np.inf:
        return 0.0 if depth_j > 0.0 else 1.0
    if depth_j <= 0.0 or beta_max <= 1.0:
        return 1.0
    return min(beta_max, 1.0 + depth_j / max(gap_i, 1e-12))


@nb.njit(parallel=True, cache=True)
def wall_gap(position, indptr, indices, rows, wall_depth, period):
    """Distance d_i (m) of each particle in ``rows`` to the nearest wall face, estimated from
    its wall neighbours as min_j (|r_ij| - d_j); inf without wall neighbours."""
    n = position.shape[0]
    out = np.full(n, np.inf)
    rows_on = np.flatnonzero(rows)  # balanced threads (see operators.py)
    for slot in nb.prange(rows_on.shape[0]):
        i = rows_on[slot]
        best = np.inf
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            if wall_depth[j] <= 0.0:
                continue
            dx, dy, dz = displacement(position, i, j, period)
            d = np.sqrt(dx * dx + dy * dy + dz * dz) - wall_depth[j]
            if d < best:
                best = d
        out[i] = best
    return out

