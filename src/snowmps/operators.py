"""MPS particle-interaction operators (Koshizuka & Oka 1996; Saito et al. 2012, Eqs. 3-7).

All kernels take arrays and plain numbers. ``rows`` selects the particles for which a value is
computed (others get 0); ``contributes`` selects the particles that count as neighbours j.
Positions are (N, 3); ``dim`` is the d of Eqs. 4-5 (2 or 3).

Periodic boundaries: every pair kernel takes ``period`` as its last argument, a float64 array
of shape (3,) with the box length per axis in metres (0.0 = that axis is not periodic), or an
empty array when no axis is (:func:`as_period`). Pair vectors r_j - r_i come from
:func:`displacement`, the minimum image per periodic axis. :func:`wrap_positions` maps
positions back into [lo, lo + L).

Particle volumes: the neighbour sums of Eqs. 4, 5 and 7 are sums over neighbour volumes of
l0^d each. A particle may carry another volume, ``omega_j = V_j / l0^d``, and every sum
weighs neighbour j by it: w_ij -> omega_j w_ij (the ``volume`` argument after ``period``;
an empty array means omega = 1 for all, :func:`as_volume`). The guards of a dense wall face
(Saito et al. 2012, Fig. 3; ``geometry.refine_wall_face``) have omega = 0: they count in no
sum.

One machine-code version per kernel: numba compiles a version for each combination of
argument types it is called with, and ``None`` and an omitted argument are types of their
own. So compiled kernels (``nb.njit``) have no default arguments (defaults had given
corrected_gradient 6 versions, 5 s each), and no kernel takes ``None``: an absent period,
volume or optional per-particle array is an empty array (:func:`as_period`,
:func:`as_volume`, :func:`absent`; tested with :func:`given`). Before, an optional array
passed as ``None`` in some runs and as an array in others gave the test suite 83 versions
of 51 kernels, about 250 s of its 650 s with an empty kernel cache. The test this adds is
one per pair, on the array's length, always answered the same way in a run; results are
bit-identical to the ``None`` versions (validation/house_hashes.py). An all-zero period
passed as (3,) would work too, but wraps each component through a branch: measured, the
pair stages were 6-20 % slower that way (docs/numerics.md). Callers pass every argument;
the Python wrappers (:func:`gradient`, :func:`gradient_from`, and those of the physics
modules) keep defaults and normalise ``None``.

Threads: a kernel loops (``prange``) over the indices of its ``rows``, not over all N
particles with a skip. prange splits its range statically into equal parts, and particles are
in cell order, so the snow (or the water column) sits in one part of the order: measured on
the 3D dam break at 100k particles, every moving particle fell in the first half and the
explicit viscous term ran on one of the two threads (55 ms on one thread and on two).
``numba.parallel_chunksize`` did not change that with the omp or workqueue layers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np


@nb.njit(inline="always")
def weight(r, re):
    """Eq. 3: w(r) = r_e / r - 1 for 0 < r <= r_e, else 0."""
    if r >= re or r <= 0.0:
        return 0.0
    return re / r - 1.0


@nb.njit(inline="always", cache=True)
def wrap(d, length):
    """Minimum image of one component d of a pair vector on an axis of period ``length``
    (``length`` 0.0 = not periodic: d unchanged)."""
    if length > 0.0:
        return d - length * np.floor(d / length + 0.5)
    return d


@nb.njit(inline="always", cache=True)
def displacement(position, i, j, period):
    """r_j - r_i as a tuple (dx, dy, dz), minimum image on every axis with period[k] > 0
    (``period`` a float64[3] array, or empty when no axis is periodic)."""
    dx = position[j, 0] - position[i, 0]
    dy = position[j, 1] - position[i, 1]
    dz = position[j, 2] - position[i, 2]
    if period.shape[0] == 0:
        return dx, dy, dz
    return wrap(dx, period[0]), wrap(dy, period[1]), wrap(dz, period[2])


@nb.njit(inline="always", cache=True)
def given(array):
    """Was the optional per-particle ``array`` passed (not :func:`absent`, i.e. not empty)?"""
    return array.shape[0] > 0


@nb.njit(inline="always", cache=True)
def share(volume, j):
    """omega_j: neighbour j's volume in units of l0^d (1 when ``volume`` is empty)."""
    if volume.shape[0] == 0:
        return 1.0
    return volume[j]


def as_period(period) -> np.ndarray:
    """Python-side normalisation of a ``period`` argument: a contiguous float64[3] array, or
    an empty one for ``None`` or all zeros (nothing periodic)."""
    if period is None:
        return np.empty(0)
    out = np.ascontiguousarray(period, dtype=np.float64)
    if out.shape == (0,):
        return out
    if out.shape != (3,):
        raise ValueError(f"period must have 3 components (m per axis), got shape {out.shape}")
    if (out < 0.0).any():
        raise ValueError(f"periodic lengths must be >= 0 m, got {out.tolist()}")
    return out if (out > 0.0).any() else np.empty(0)


def is_periodic(period) -> bool:
    """Python side: does the normalised ``period`` make any axis periodic?"""
    return period.shape[0] > 0


def as_volume(volume) -> np.ndarray:
    """Python-side normalisation of a ``volume`` argument: a contiguous float64 array, empty
    for ``None`` (omega = 1 for every particle)."""
    return absent(volume)


def absent(array, width: int = 0, dtype=np.float64) -> np.ndarray:
    """An optional per-particle array for a kernel: the array itself (contiguous, of
    ``dtype``), or, for ``None``, an empty one of shape (0,) or (0, width) (see
    :func:`given`)."""
    if array is None:
        return np.empty((0, width) if width else 0, dtype=dtype)
    return np.ascontiguousarray(array, dtype=dtype)


@nb.njit(inline="always")
def close_pair(position, velocity, i, j, distance2, period):
    """For a pair closer than sqrt(distance2): (r, unit vector from i to j, separating speed
    (u_j - u_i).e, negative when approaching); r = 0 when the pair is not that close (or
    coincident). Shared by the collision and the dynamic-stabilisation kernels."""
    dx, dy, dz = displacement(position, i, j, period)
    r2 = dx * dx + dy * dy + dz * dz
    if r2 >= distance2 or r2 == 0.0:
        return 0.0, 0.0, 0.0, 0.0, 0.0
    r = np.sqrt(r2)
    ex = dx / r
    ey = dy / r
    ez = dz / r
    vsep = ((velocity[j, 0] - velocity[i, 0]) * ex + (velocity[j, 1] - velocity[i, 1]) * ey
            + (velocity[j, 2] - velocity[i, 2]) * ez)
    return r, ex, ey, ez, vsep


@nb.njit(parallel=True, cache=True)
def wrap_positions(position, lo, length, rows):
    """In place: on every axis with length[k] > 0, move the coordinate of each particle into
    [lo[k], lo[k] + length[k]). With ``rows`` (bool mask) only those particles are touched
    (the step passes the moving particles: walls are never moved)."""
    n = position.shape[0]
    for i in nb.prange(n):
        if given(rows) and not rows[i]:
            continue
        for k in range(3):
            if length[k] > 0.0:
                x = position[i, k] - length[k] * np.floor((position[i, k] - lo[k]) / length[k])
                # rounding can give exactly lo + L for x a hair below lo
                if x >= lo[k] + length[k]:
                    x -= length[k]
                position[i, k] = x


@dataclass(frozen=True)
class LatticeConstants:
    """n0 (Eq. 7), lambda (Eq. 6) and the neighbour count N0 of a perfect lattice."""

    n0: float
    lam: float
    count: int


def lattice_constants(spacing: float, radius: float, dim: int) -> LatticeConstants:
    """Evaluate Eqs. 6-7 around one particle of a square (2D) or cubic (3D) lattice.

    The effective radius is given in metres; the lattice has spacing l0.
    """
    if dim not in (2, 3):
        raise ValueError(f"dim must be 2 or 3, got {dim}")
    k = int(np.ceil(radius / spacing)) + 1
    axis = np.arange(-k, k + 1) * spacing
    grids = np.meshgrid(*([axis] * dim), indexing="ij")
    r = np.sqrt(sum(g**2 for g in grids)).ravel()
    r = r[(r > 0) & (r < radius)]
    w = radius / r - 1.0
    return LatticeConstants(n0=float(w.sum()), lam=float((w * r**2).sum() / w.sum()),
                            count=int(r.size))


@nb.njit(parallel=True, cache=True)
def number_density(position, indptr, indices, rows, contributes, re, period, volume):
    """Eq. 7: n_i = sum_j omega_j w(|r_j - r_i|); also returns the neighbour count within r_e
    (each neighbour counted by its volume omega_j: a count in lattice particles)."""
    n = position.shape[0]
    nd = np.zeros(n)
    count = np.zeros(n)
    rows_on = np.flatnonzero(rows)  # balanced threads (see operators.py)
    for slot in nb.prange(rows_on.shape[0]):
        i = rows_on[slot]
        s = 0.0
        c = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            if not contributes[j]:
                continue
            dx, dy, dz = displacement(position, i, j, period)
            r = np.sqrt(dx * dx + dy * dy + dz * dz)
            if r < re:
                v = share(volume, j)
                s += weight(r, re) * v
                c += v
        nd[i] = s
        count[i] = c
    return nd, count


@nb.njit(inline="always")
def smallest_eigenvalue_sym3(m00, m01, m02, m11, m12, m22):
    """Smallest eigenvalue of a symmetric 3x3 matrix, in closed form (the trigonometric
    solution of the characteristic cubic; Smith 1961, Commun. ACM 4:168)."""
    q = (m00 + m11 + m22) / 3.0
    off = m01 * m01 + m02 * m02 + m12 * m12
    p2 = (m00 - q) ** 2 + (m11 - q) ** 2 + (m22 - q) ** 2 + 2.0 * off
    if p2 <= 0.0:
        return q
    p = np.sqrt(p2 / 6.0)
    b00, b11, b22 = (m00 - q) / p, (m11 - q) / p, (m22 - q) / p
    b01, b02, b12 = m01 / p, m02 / p, m12 / p
    r = 0.5 * (b00 * (b11 * b22 - b12 * b12) - b01 * (b01 * b22 - b12 * b02)
               + b02 * (b01 * b12 - b11 * b02))
    r = min(1.0, max(-1.0, r))
    return q + 2.0 * p * np.cos(np.arccos(r) / 3.0 + 2.0 * np.pi / 3.0)


@nb.njit(parallel=True, cache=True)
def corrected_gradient(position, phi, indptr, indices, rows, corrected, contributes, re, n0,
                       dim, period, volume, phi_ref, min_condition, extra_sum, extra_moment):
    """Eq. 4, made exact for linear fields at the particles flagged ``corrected``.

    There the sum of Eq. 4 is multiplied by the inverse of the particle's own moment matrix,
    grad phi_i = M_i^-1 sum_j (phi_j - phi_i) r_ij/|r_ij|^2 w_ij with
    M_i = sum_j r_ij r_ij^T/|r_ij|^2 w_ij (the gradient correction of Randles & Libersky 1996,
    in MPS Khayyer & Gotoh 2011). On a full lattice M_i = (n0/d) I, so the correction is Eq. 4
    itself; in a truncated neighbourhood (a free surface) Eq. 4 is not even consistent: at the
    top row of a still square lattice it gives half of rho g. Where M_i is close to singular
    (a particle with neighbours on a line: the ratio of its smallest to its mean eigenvalue
    below ``min_condition``), and at particles not flagged, Eq. 4 is used unchanged. In 2D
    (the x-z plane) the y axis is left out of M_i.

    The sum takes a reference value per particle, d/n0 sum_j (phi_j - ref_i) r_ij/|r_ij|^2
    w_ij with ref = ``phi_ref`` (``phi`` itself for Eq. 4 as printed; the pressure gradient of
    Koshizuka & Oka 1996 passes the neighbourhood minimum of p). This is the one Eq. 4 kernel:
    :func:`gradient_from` and :func:`gradient` call it with no particle flagged.

    ``extra_sum`` (n, 3) and ``extra_moment`` (n, 6: xx, xy, xz, yy, yz, zz) are neighbours
    that are not particles, added to the sum and to M_i before the inversion: the surface
    walls' virtual points (walls/stamps.py); empty (:func:`absent`): none.
    """
    n = position.shape[0]
    out = np.zeros((n, 3))
    rows_on = np.flatnonzero(rows)  # balanced threads (see operators.py)
    for slot in nb.prange(rows_on.shape[0]):
        i = rows_on[slot]
        gx = 0.0
        gy = 0.0
        gz = 0.0
        m00 = m01 = m02 = m11 = m12 = m22 = 0.0
        flagged = corrected[i]
        ref = phi_ref[i]
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            if not contributes[j]:
                continue
            dx, dy, dz = displacement(position, i, j, period)
            r2 = dx * dx + dy * dy + dz * dz
            r = np.sqrt(r2)
            if r < re:
                f = (phi[j] - ref) * weight(r, re) * share(volume, j) / r2
                gx += f * dx
                gy += f * dy
                gz += f * dz
                if flagged:
                    w = weight(r, re) * share(volume, j) / r2
                    m00 += w * dx * dx
                    m01 += w * dx * dy
                    m02 += w * dx * dz
                    m11 += w * dy * dy
                    m12 += w * dy * dz
                    m22 += w * dz * dz
        if given(extra_sum):
            gx += extra_sum[i, 0]
            gy += extra_sum[i, 1]
            gz += extra_sum[i, 2]
        if given(extra_moment) and flagged:
            m00 += extra_moment[i, 0]
            m01 += extra_moment[i, 1]
            m02 += extra_moment[i, 2]
            m11 += extra_moment[i, 3]
            m12 += extra_moment[i, 4]
            m22 += extra_moment[i, 5]
        use = False
        if flagged:
            if dim == 2:  # the x-z plane: y out of M
                m01 = 0.0
                m12 = 0.0
                m11 = 0.5 * (m00 + m22)
            mean = (m00 + m11 + m22) / 3.0
            if mean > 0.0:
                use = smallest_eigenvalue_sym3(m00, m01, m02, m11, m12, m22) > min_condition * mean
        if use:  # M^-1 g by the adjugate
            c00 = m11 * m22 - m12 * m12
            c01 = m02 * m12 - m01 * m22
            c02 = m01 * m12 - m02 * m11
            c11 = m00 * m22 - m02 * m02
            c12 = m01 * m02 - m00 * m12
            c22 = m00 * m11 - m01 * m01
            det = m00 * c00 + m01 * c01 + m02 * c02
            out[i, 0] = (c00 * gx + c01 * gy + c02 * gz) / det
            out[i, 1] = 0.0 if dim == 2 else (c01 * gx + c11 * gy + c12 * gz) / det
            out[i, 2] = (c02 * gx + c12 * gy + c22 * gz) / det
        else:
            out[i, 0] = gx * dim / n0
            out[i, 1] = gy * dim / n0
            out[i, 2] = gz * dim / n0
    return out


def gradient_from(position, phi, phi_ref, indptr, indices, rows, contributes, re, n0, dim,
                  period=None, volume=None):
    """Eq. 4 with a reference value per particle (no correction):
    d/n0 sum_j (phi_j - ref_i) (r_j - r_i) / |r_j - r_i|^2 w_ij."""
    unflagged = np.zeros(position.shape[0], dtype=np.bool_)
    return corrected_gradient(position, phi, indptr, indices, rows, unflagged, contributes, re,
                              n0, dim, as_period(period), as_volume(volume), phi_ref, 0.05,
                              absent(None, 3), absent(None, 6))


def gradient(position, phi, indptr, indices, rows, contributes, re, n0, dim, period=None,
             volume=None):
    """Eq. 4: grad phi_i = d/n0 sum_j (phi_j - phi_i) (r_j - r_i) / |r_j - r_i|^2 w_ij."""
    return gradient_from(position, phi, phi, indptr, indices, rows, contributes, re, n0, dim,
                         period, volume)


@nb.njit(parallel=True, cache=True)
def laplacian(position, phi, indptr, indices, rows, contributes, re, n0, lam, dim, period,
              volume):
    """Eq. 5: lap phi_i = 2d/(lambda n0) sum_j (phi_j - phi_i) w_ij, for scalar or (N, m) phi."""
    n = position.shape[0]
    m = phi.shape[1]
    out = np.zeros((n, m))
    coef = 2.0 * dim / (lam * n0)
    rows_on = np.flatnonzero(rows)  # balanced threads (see operators.py)
    for slot in nb.prange(rows_on.shape[0]):
        i = rows_on[slot]
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            if not contributes[j]:
                continue
            dx, dy, dz = displacement(position, i, j, period)
            r = np.sqrt(dx * dx + dy * dy + dz * dz)
            if r < re:
                w = weight(r, re) * share(volume, j)
                for c in range(m):
                    out[i, c] += (phi[j, c] - phi[i, c]) * w
        for c in range(m):
            out[i, c] *= coef
    return out


@nb.njit(parallel=True, cache=True)
def divergence(position, vec, indptr, indices, rows, contributes, re, n0, dim, period,
               volume):
    """MPS divergence (the operator of Eq. 4 contracted with r_ij):
    div u_i = d/n0 sum_j (u_j - u_i) . (r_j - r_i) / |r_j - r_i|^2 w_ij."""
    n = position.shape[0]
    out = np.zeros(n)
    rows_on = np.flatnonzero(rows)  # balanced threads (see operators.py)
    for slot in nb.prange(rows_on.shape[0]):
        i = rows_on[slot]
        s = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            if not contributes[j]:
                continue
            dx, dy, dz = displacement(position, i, j, period)
            r2 = dx * dx + dy * dy + dz * dz
            r = np.sqrt(r2)
            if r < re:
                du = ((vec[j, 0] - vec[i, 0]) * dx + (vec[j, 1] - vec[i, 1]) * dy
                      + (vec[j, 2] - vec[i, 2]) * dz)
                s += du * weight(r, re) * share(volume, j) / r2
        out[i] = s * dim / n0
    return out
