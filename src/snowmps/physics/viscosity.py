"""The viscous and gravity terms of the prediction step (Saito et al. 2012, Eqs. 10-11).

With a per-particle effective viscosity eta'_i (physics/rheology.py, Eq. 22) the viscous term
of Eq. 9 is discretised with the Laplacian of Eq. 5 and a pairwise viscosity,

    (1/rho) div(eta' grad u)_i ~= 2d / (lambda n0 rho) sum_j eta_ij (u_j - u_i) w(r_ij),

the usual MPS form for non-Newtonian flow (Shakibaeinia & Jin 2011). Between moving
particles eta_ij is a mean (``PAIR_MEANS``):

arithmetic (default)  (eta_i + eta_j) / 2: the value at the pair's midpoint when eta' varies
                      linearly, as tau0 = c + p tan(phi) does with depth. At a free surface the
                      particle's pressure is the Dirichlet p = 0 although the true pressure at
                      its centre is rho g l0/2; the arithmetic mean with the particle below
                      restores the yield stress at the interface between them, the harmonic
                      mean takes the smaller value and lets the top layer slide over the
                      layer below on a slope flatter than phi (docs/rheology.md).
harmonic              2 eta_i eta_j / (eta_i + eta_j): two layers in series, right for a sharp
                      jump of a material property.

Against a fixed particle (wall, erodible) eta_ij = eta_i, and the fixed particle's velocity,
normally 0, gives the no-slip condition. For constant eta this is Eq. 10 exactly.

Two schemes share the discretisation:

explicit   u* = u + dt (visc(u) + g): stable for dt <= D l0^2 / nu'_max (D ~ 0.1).
implicit   (I - dt visc) u* = u + dt g (backward Euler, viscosity lagged at u^m): a symmetric
           positive-definite system per velocity component, the same matrix for all of them,
           so a Bingham plug (eta' up to eta + m tau0) leaves the time step to the Courant
           condition. Solved by preconditioned CG.
"""

from __future__ import annotations

import numba as nb
import numpy as np
import scipy.sparse as sp

from ..operators import displacement, weight

VISCOUS_SCHEMES = ("auto", "explicit", "implicit")
PAIR_MEANS = ("arithmetic", "harmonic")


@nb.njit(inline="always")
def _pair_viscosity(eta, i, j, moving_j, harmonic):
    if not moving_j:
        return eta[i]
    s = eta[i] + eta[j]
    if not harmonic:
        return 0.5 * s
    if s <= 0.0:
        return 0.0
    return 2.0 * eta[i] * eta[j] / s


@nb.njit(parallel=True, cache=True)
def predict_velocity(position, velocity, indptr, indices, moving, eta, rho, gravity, dt,
                     re_lap, n0_lap, lam, dim, harmonic, period):
    """Explicit Eq. 10 with a per-particle viscosity eta (Pa s); returns u* (rows of fixed
    particles keep their velocity)."""
    n = position.shape[0]
    out = velocity.copy()
    coef = 2.0 * dim / (lam * n0_lap * rho)
    for i in nb.prange(n):
        if not moving[i]:
            continue
        lx = 0.0
        ly = 0.0
        lz = 0.0
        if eta[i] > 0.0:
            for k in range(indptr[i], indptr[i + 1]):
                j = indices[k]
                dx, dy, dz = displacement(position, i, j, period)
                r = np.sqrt(dx * dx + dy * dy + dz * dz)
                if r < re_lap:
                    f = weight(r, re_lap) * _pair_viscosity(eta, i, j, moving[j], harmonic)
                    lx += (velocity[j, 0] - velocity[i, 0]) * f
                    ly += (velocity[j, 1] - velocity[i, 1]) * f
                    lz += (velocity[j, 2] - velocity[i, 2]) * f
        out[i, 0] = velocity[i, 0] + (coef * lx + gravity[0]) * dt
        out[i, 1] = velocity[i, 1] + (coef * ly + gravity[1]) * dt
        out[i, 2] = velocity[i, 2] + (coef * lz + gravity[2]) * dt
    return out


@nb.njit(parallel=True, cache=True)
def _viscous_row_counts(position, indptr, indices, moving, index, re_lap, period):
    n = position.shape[0]
    counts = np.zeros(n, dtype=np.int64)
    for i in nb.prange(n):
        if not moving[i]:
            continue
        c = 1
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            if not moving[j]:
                continue
            dx, dy, dz = displacement(position, i, j, period)
            if dx * dx + dy * dy + dz * dz < re_lap * re_lap:
                c += 1
        counts[index[i]] = c
    return counts


@nb.njit(parallel=True, cache=True)
def _viscous_fill(position, velocity, indptr, indices, moving, index, eta, scale, gravity, dt,
                  re_lap, harmonic, period, a_ptr, a_idx, a_val, rhs):
    n = position.shape[0]
    for i in nb.prange(n):
        if not moving[i]:
            continue
        row = index[i]
        p = a_ptr[row]
        q = p + 1
        diag = 1.0
        bx = velocity[i, 0] + dt * gravity[0]
        by = velocity[i, 1] + dt * gravity[1]
        bz = velocity[i, 2] + dt * gravity[2]
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            dx, dy, dz = displacement(position, i, j, period)
            r = np.sqrt(dx * dx + dy * dy + dz * dz)
            if r >= re_lap:
                continue
            c = scale * weight(r, re_lap) * _pair_viscosity(eta, i, j, moving[j], harmonic)
            diag += c
            if moving[j]:
                a_idx[q] = index[j]
                a_val[q] = -c
                q += 1
            else:  # fixed particle: known velocity on the right-hand side
                bx += c * velocity[j, 0]
                by += c * velocity[j, 1]
                bz += c * velocity[j, 2]
        a_idx[p] = row
        a_val[p] = diag
        rhs[row, 0] = bx
        rhs[row, 1] = by
        rhs[row, 2] = bz


def assemble_viscous(position, velocity, indptr, indices, moving, eta, *, rho, gravity, dt,
                     re_lap, n0_lap, lam, dim, harmonic=False, period=None):
    """Backward-Euler viscous system over the moving particles.

    Row i: u*_i + dt/rho * 2d/(lambda n0) sum_j eta_ij w_ij (u*_i - u*_j) = u_i + dt g, with
    fixed neighbours' velocities moved to the right-hand side. Returns (A, rhs, rows): A is
    CSR (symmetric, strictly diagonally dominant, so SPD), rhs is (m, 3), rows the particle
    indices of the matrix rows.
    """
    period = np.zeros(3) if period is None else np.asarray(period, float)
    rows = np.flatnonzero(moving)
    index = np.full(len(moving), -1, dtype=np.int64)
    index[rows] = np.arange(len(rows))
    m = len(rows)
    counts = _viscous_row_counts(position, indptr, indices, moving, index, re_lap, period)
    a_ptr = np.zeros(m + 1, dtype=np.int64)
    np.cumsum(counts[:m], out=a_ptr[1:])
    a_idx = np.empty(a_ptr[-1], dtype=np.int32)
    a_val = np.empty(a_ptr[-1])
    rhs = np.empty((m, 3))
    scale = dt * 2.0 * dim / (lam * n0_lap * rho)
    _viscous_fill(position, velocity, indptr, indices, moving, index, eta, scale,
                  np.asarray(gravity, float), dt, re_lap, bool(harmonic), period, a_ptr, a_idx, a_val, rhs)
    a = sp.csr_matrix((a_val, a_idx, a_ptr), shape=(m, m))
    a.has_sorted_indices = False
    return a, rhs, rows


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


def explicit_limit(eta_max: float, rho: float, spacing: float, diffusion_number: float) -> float:
    """Largest stable dt of the explicit viscous term, D l0^2 / nu'_max (inf without
    viscosity)."""
    nu = eta_max / rho
    return np.inf if nu <= 0.0 else diffusion_number * spacing**2 / nu
