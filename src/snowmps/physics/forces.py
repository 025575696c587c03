"""Forces of the snow on named obstacles, from the pressure between particle pairs.

The pressure force on a moving particle i from a neighbour j is taken in the pairwise
symmetric form F_ij = -V d/n0 (p_i + p_j) (r_j - r_i) / |r_j - r_i|^2 w(r_ij) (V = l0^d, the
particle volume; the sum over a full neighbourhood of the (p_i + p_j) form is the Eq. 4
gradient plus the pressure times a term that vanishes on a lattice). Summed over the pairs
between moving snow and an obstacle's particles it is the momentum the snow gives the obstacle
through pressure: the force on the obstacle is the negative of the force on the snow. Viscous
(shear) forces on the obstacle are not included. Checked against the hydrostatic force on a
tank wall, rho g H^2 / 2 (tests/test_forces.py).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..operators import displacement, share, weight


@nb.njit(cache=True)
def obstacle_forces(position, pressure, moving, tag, indptr, indices, n_tags, re, n0, dim,
                    volume, period, relative_volume):
    """(n_tags, 3) forces (N; N per metre of width in 2D) on the tagged obstacles, and the
    largest pressure (Pa) on each obstacle's particles in contact with snow. ``volume`` is
    l0^d; ``relative_volume`` the particles' omega (operators module), None = 1."""
    force = np.zeros((n_tags, 3))
    peak = np.zeros(n_tags)
    c = volume * dim / n0
    for i in range(position.shape[0]):
        if not moving[i]:
            continue
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            t = tag[j]
            if t < 0:
                continue
            dx, dy, dz = displacement(position, i, j, period)
            r2 = dx * dx + dy * dy + dz * dz
            r = np.sqrt(r2)
            if r >= re:
                continue
            f = c * (pressure[i] + pressure[j]) * weight(r, re) * share(relative_volume, j) / r2
            # force on i is -f r_ij; on the obstacle +f r_ij
            force[t, 0] += f * dx
            force[t, 1] += f * dy
            force[t, 2] += f * dz
            if pressure[j] > peak[t]:
                peak[t] = pressure[j]
    return force, peak
