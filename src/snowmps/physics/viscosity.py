"""The viscous and gravity terms of the prediction step (Saito et al. 2012, Eqs. 10-11).

With a per-particle effective viscosity eta'_i (physics/rheology.py, Eq. 22) the viscous term
of Eq. 9 is discretised with the Laplacian of Eq. 5 and a pairwise viscosity,

    (1/rho) div(eta' grad u)_i ~= 2d / (lambda n0 rho) sum_j eta_ij (u_j - u_i) w(r_ij),

the usual MPS form for non-Newtonian flow (Shakibaeinia & Jin 2011). Between moving
particles eta_ij is (``PAIR_MEANS``, docs/rheology.md):

midpoint (default)  eta'(gdot_ij, p_ij), the law (Eq. 22) at the pair's mean shear rate and
                    pressure: the material between the two particles. At a free surface,
                    where the Dirichlet p = 0 understates the top particles' pressure, the
                    mean pressure restores the yield stress of the interface below them; at
                    a plug's edge the mean shear rate keeps the plug's near-rigid viscosity
                    (eta + m tau0) from reaching into the sheared layer.
harmonic            2 eta_i eta_j / (eta_i + eta_j) of the particles' own eta' (layers in
                    series).

The arithmetic mean of the particles' eta' is not offered: measured on Bingham Poiseuille flow
at H = 10 l0 it lets the plug's viscosity clamp the sheared layers within r_e,lap, and the
whole channel moves as a plug (L2 error 92 %).

Against a fixed particle (wall, erodible) eta_ij = eta_i, and no-slip walls carry the
mirrored velocity of physics/walls.py. For constant eta and plain walls this is Eq. 10.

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

from ..operators import as_period, as_volume, displacement, share, weight
from .rheology import law_viscosity
from .walls import wall_factor

VISCOUS_SCHEMES = ("auto", "explicit", "implicit")
PAIR_MEANS = ("midpoint", "harmonic")
VISCOUS_FORMS = ("pairwise", "stress")  # physics/stress.py


@nb.njit(inline="always")
def _pair_viscosity(eta, i, j, moving_j, midpoint, gdot, pressure, law):
    if not moving_j:
        return eta[i]
    if midpoint:
        return law_viscosity(0.5 * (gdot[i] + gdot[j]), 0.5 * (pressure[i] + pressure[j]), law)
    s = eta[i] + eta[j]
    if s <= 0.0:
        return 0.0
    return 2.0 * eta[i] * eta[j] / s


@nb.njit(parallel=True, cache=True)
def predict_velocity(position, velocity, indptr, indices, moving, eta, rho, gravity, dt,
                     re_lap, n0_lap, lam, dim, midpoint, gdot, pressure, law, wall_depth, gap,
                     beta_max, period, volume):
    """Explicit Eq. 10 with a per-particle viscosity eta (Pa s) and the pair viscosity of
    ``midpoint`` (else harmonic; gdot, pressure, law as in physics/rheology.py); returns u*
    (rows of fixed particles keep their velocity)."""
    out = velocity.copy()
    coef = 2.0 * dim / (lam * n0_lap * rho)
    rows_on = np.flatnonzero(moving)  # balanced threads (see operators.py)
    for slot in nb.prange(rows_on.shape[0]):
        i = rows_on[slot]
        lx = 0.0
        ly = 0.0
        lz = 0.0
        if eta[i] > 0.0:
            for k in range(indptr[i], indptr[i + 1]):
                j = indices[k]
                dx, dy, dz = displacement(position, i, j, period)
                r = np.sqrt(dx * dx + dy * dy + dz * dz)
                if r < re_lap:
                    f = (weight(r, re_lap) * share(volume, j)
                         * _pair_viscosity(eta, i, j, moving[j], midpoint, gdot, pressure, law))
                    b = 1.0 if moving[j] else wall_factor(gap[i], wall_depth[j], beta_max)
                    lx += (velocity[j, 0] - b * velocity[i, 0]) * f
                    ly += (velocity[j, 1] - b * velocity[i, 1]) * f
                    lz += (velocity[j, 2] - b * velocity[i, 2]) * f
        out[i, 0] = velocity[i, 0] + (coef * lx + gravity[0]) * dt
        out[i, 1] = velocity[i, 1] + (coef * ly + gravity[1]) * dt
        out[i, 2] = velocity[i, 2] + (coef * lz + gravity[2]) * dt
    return out


@nb.njit(parallel=True, cache=True)
def moving_row_counts(position, indptr, indices, moving, index, re, period):
    """Entries per row of a matrix over the moving particles that couples each to its moving
    neighbours closer than ``re`` (plus the diagonal), at ``index[i]``: the viscous system
    here and the gradient matrices of physics/stress.py. The distance test is the fills'."""
    n = position.shape[0]
    counts = np.zeros(n, dtype=np.int64)
    rows_on = np.flatnonzero(moving)  # balanced threads (see operators.py)
    for slot in nb.prange(rows_on.shape[0]):
        i = rows_on[slot]
        c = 1
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            if not moving[j]:
                continue
            dx, dy, dz = displacement(position, i, j, period)
            if np.sqrt(dx * dx + dy * dy + dz * dz) < re:
                c += 1
        counts[index[i]] = c
    return counts


@nb.njit(parallel=True, cache=True)
def _viscous_fill(position, velocity, indptr, indices, moving, index, eta, scale, gravity, dt,
                  re_lap, midpoint, gdot, pressure, law, wall_depth, gap, beta_max, period,
                  a_ptr, a_idx, a_val, rhs, volume):
    rows_on = np.flatnonzero(moving)  # balanced threads (see operators.py)
    for slot in nb.prange(rows_on.shape[0]):
        i = rows_on[slot]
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
            # omega_j < 1 only for fixed (wall) particles, so moving pairs stay symmetric
            c = (scale * weight(r, re_lap) * share(volume, j)
                 * _pair_viscosity(eta, i, j, moving[j], midpoint, gdot, pressure, law))
            if moving[j]:
                diag += c
                a_idx[q] = index[j]
                a_val[q] = -c
                q += 1
            else:  # fixed particle: known velocity on the right-hand side
                diag += c * wall_factor(gap[i], wall_depth[j], beta_max)
                bx += c * velocity[j, 0]
                by += c * velocity[j, 1]
                bz += c * velocity[j, 2]
        a_idx[p] = row
        a_val[p] = diag
        rhs[row, 0] = bx
        rhs[row, 1] = by
        rhs[row, 2] = bz


def assemble_viscous(position, velocity, indptr, indices, moving, eta, *, rho, gravity, dt,
                     re_lap, n0_lap, lam, dim, pair_mean="harmonic", shear_rate=None,
                     pressure=None, law=None, wall_depth=None, gap=None, beta_max=1.0,
                     period=None, volume=None):
    """Backward-Euler viscous system over the moving particles (``pair_mean`` "midpoint"
    needs the particles' shear rate and pressure and the law's parameters).

    Row i: u*_i + dt/rho * 2d/(lambda n0) sum_j eta_ij w_ij (u*_i - u*_j) = u_i + dt g, with
    fixed neighbours' velocities moved to the right-hand side. Returns (A, rhs, rows): A is
    CSR (symmetric, strictly diagonally dominant, so SPD), rhs is (m, 3), rows the particle
    indices of the matrix rows.
    """
    period, volume = as_period(period), as_volume(volume)
    n = len(moving)
    wall_depth = np.zeros(n) if wall_depth is None else wall_depth
    gap = np.full(n, np.inf) if gap is None else gap
    if pair_mean not in PAIR_MEANS:
        raise ValueError(f"pair_mean must be one of {PAIR_MEANS}, got {pair_mean!r}")
    midpoint = pair_mean == "midpoint"
    if midpoint and (shear_rate is None or pressure is None or law is None):
        raise ValueError("the midpoint pair viscosity needs shear_rate, pressure and law")
    gdot = np.zeros(n) if shear_rate is None else shear_rate
    pressure = np.zeros(n) if pressure is None else pressure
    law = np.array([0.0, 0.0, 0.0, 1.0, np.inf, -1.0]) if law is None else law
    rows = np.flatnonzero(moving)
    index = np.full(len(moving), -1, dtype=np.int64)
    index[rows] = np.arange(len(rows))
    m = len(rows)
    counts = moving_row_counts(position, indptr, indices, moving, index, re_lap, period)
    a_ptr = np.zeros(m + 1, dtype=np.int64)
    np.cumsum(counts[:m], out=a_ptr[1:])
    a_idx = np.empty(a_ptr[-1], dtype=np.int32)
    a_val = np.empty(a_ptr[-1])
    rhs = np.empty((m, 3))
    scale = dt * 2.0 * dim / (lam * n0_lap * rho)
    _viscous_fill(position, velocity, indptr, indices, moving, index, eta, scale,
                  np.asarray(gravity, float), dt, re_lap, midpoint, gdot, pressure, law,
                  wall_depth, gap, float(beta_max), period, a_ptr, a_idx, a_val, rhs, volume)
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
