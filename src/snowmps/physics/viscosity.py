"""Explicit viscous and gravity terms of the prediction step (Saito et al. 2012, Eq. 10).

u* = u^m + (nu lap u^m + g) dt, with the Laplacian of Eq. 5 over all non-moving neighbours too:
wall particles carry u = 0, which gives a no-slip wall.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..operators import displacement, weight


@nb.njit(parallel=True, cache=True)
def predict_velocity(position, velocity, indptr, indices, moving, nu, gravity, dt,
                     re_lap, n0_lap, lam, dim, period=None):
    """Eq. 10 for moving particles; returns u* (other rows keep their velocity).
    ``period``: periodic box lengths (m, 0 = open axis), see :mod:`snowmps.operators`."""
    n = position.shape[0]
    out = velocity.copy()
    coef = nu * 2.0 * dim / (lam * n0_lap)
    for i in nb.prange(n):
        if not moving[i]:
            continue
        lx = 0.0
        ly = 0.0
        lz = 0.0
        if nu > 0.0:
            for k in range(indptr[i], indptr[i + 1]):
                j = indices[k]
                dx, dy, dz = displacement(position, i, j, period)
                r = np.sqrt(dx * dx + dy * dy + dz * dz)
                if r < re_lap:
                    w = weight(r, re_lap)
                    lx += (velocity[j, 0] - velocity[i, 0]) * w
                    ly += (velocity[j, 1] - velocity[i, 1]) * w
                    lz += (velocity[j, 2] - velocity[i, 2]) * w
        out[i, 0] = velocity[i, 0] + (coef * lx + gravity[0]) * dt
        out[i, 1] = velocity[i, 1] + (coef * ly + gravity[1]) * dt
        out[i, 2] = velocity[i, 2] + (coef * lz + gravity[2]) * dt
    return out


@nb.njit(parallel=True, cache=True)
def advance_positions(position, velocity, moving, dt):
    """Eq. 11 (and Eq. 14 with the correction velocity): r += u dt for moving particles."""
    out = position.copy()
    for i in nb.prange(position.shape[0]):
        if moving[i]:
            out[i, 0] += velocity[i, 0] * dt
            out[i, 1] += velocity[i, 1] * dt
            out[i, 2] += velocity[i, 2] * dt
    return out
