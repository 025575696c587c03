"""Pressure Poisson equation (Saito et al. 2012, Eqs. 12-18) and the pressure-gradient correction.

Unknowns are the particles that carry pressure: moving, inner-wall and erodible particles; dummy
walls only complete the number density (Fig. 2). Free-surface particles are Dirichlet p = 0.
With the Laplacian of Eq. 5 the equation lap p_i = S_i becomes the symmetric positive
(semi-)definite system

    sum_j w_ij (p_i - p_j) + c p_i = -(lambda n0_lap / 2d) S_i,

where j runs over pressure-carrying neighbours within r_e,lap (Dirichlet neighbours only add to
the diagonal) and c >= 0 is the optional quasi-compressibility of Ikeda et al. (2001),
c = (lambda n0_lap / 2d) rho kappa / dt^2. A connected group of unknowns that touches no
Dirichlet particle (fluid sealed off by walls) would make the matrix singular: the particle of
lowest number density in such a group is made Dirichlet, which fixes the free constant of its
pressure.

With particle volumes omega (:mod:`snowmps.operators`) every w_ij becomes omega_j w_ij and
row i is multiplied by omega_i, so the matrix stays symmetric: omega_i omega_j w_ij off the
diagonal, and the right-hand side omega_i b_i. (The guards of the Fig. 3 wall face have
omega = 0 and carry no pressure: they are not rows and add nothing to any row.)

Source terms S (named plug-ins, see :data:`SOURCE_TERMS`):

``koshizuka-oka``
    Eq. 18 with a relaxation coefficient alpha (Koshizuka & Oka 1996):
    S_i = -alpha rho / dt^2 (n*_i - n0) / n0.
``tanaka-masunaga``
    Tanaka & Masunaga (2010, J. Comput. Phys. 229:4279), mixed source:
    S_i = rho / dt div(u*)_i - gamma rho / dt^2 (n*_i - n0) / n0; the divergence term removes the
    velocity divergence exactly as the projection requires, the small number-density term
    (gamma ~ 0.01) stops the density error from drifting. It suppresses most of the pressure
    oscillation of the original source.
"""

from __future__ import annotations

import numba as nb
import numpy as np
import scipy.sparse as sp

from ..operators import (absent, as_period, as_volume, close_pair, corrected_gradient,
                         displacement, divergence, gradient_from, share, weight)

SOURCE_TERMS = ("koshizuka-oka", "tanaka-masunaga")
# the relaxation coefficient of each source term, as measured (docs/numerics.md, step 5)
DEFAULT_RELAXATION = {"tanaka-masunaga": 0.01, "koshizuka-oka": 0.2}


def source_term(name: str, *, position, velocity, number_density, indptr, indices, rows,
                all_particles, rho, dt, n0, re, dim, relaxation, period=None,
                volume=None) -> np.ndarray:
    """Right-hand side S of lap p = S for the named source term (see module docstring).
    ``period``: periodic box lengths (m, 0 = open axis), see :mod:`snowmps.operators`."""
    density_error = (number_density - n0) / n0
    if name == "koshizuka-oka":
        s = -relaxation * rho / dt**2 * density_error
    elif name == "tanaka-masunaga":
        div = divergence(position, velocity, indptr, indices, rows, all_particles, re, n0, dim,
                         as_period(period), as_volume(volume))
        s = rho / dt * div - relaxation * rho / dt**2 * density_error
    else:
        raise ValueError(f"unknown pressure source term {name!r}; valid: {', '.join(SOURCE_TERMS)}")
    return np.where(rows, s, 0.0)


@nb.njit(cache=True)
def _compact_index(has_pressure):
    n = has_pressure.shape[0]
    index = np.full(n, -1, dtype=np.int64)
    k = 0
    for i in range(n):
        if has_pressure[i]:
            index[i] = k
            k += 1
    return index, k


@nb.njit(parallel=True, cache=True)
def _row_counts(position, indptr, indices, rows, has_pressure, dirichlet, index, re, period):
    n = position.shape[0]
    counts = np.zeros(n, dtype=np.int64)
    rows_on = np.flatnonzero(rows)  # balanced threads (see operators.py)
    for slot in nb.prange(rows_on.shape[0]):
        i = rows_on[slot]
        c = 1
        if has_pressure[i] and not dirichlet[i]:
            for k in range(indptr[i], indptr[i + 1]):
                j = indices[k]
                if not has_pressure[j] or dirichlet[j]:
                    continue
                dx, dy, dz = displacement(position, i, j, period)
                # the same test as _fill_rows: r2 < re^2 and sqrt(r2) < re differ by an ulp
                if np.sqrt(dx * dx + dy * dy + dz * dz) < re:
                    c += 1
        counts[index[i]] = c
    return counts


@nb.njit(parallel=True, cache=True)
def _fill_rows(position, indptr, indices, rows, has_pressure, dirichlet, index, re, diag_extra,
               dirichlet_diag, a_ptr, a_idx, a_val, period, volume):
    rows_on = np.flatnonzero(rows)  # balanced threads (see operators.py)
    for slot in nb.prange(rows_on.shape[0]):
        i = rows_on[slot]
        row = index[i]
        p = a_ptr[row]
        if dirichlet[i] or not has_pressure[i]:  # p = 0, or a spare row (assemble_ppe)
            a_idx[p] = row
            a_val[p] = dirichlet_diag
            continue
        own = share(volume, i)  # row i scaled by omega_i: symmetric
        diag = diag_extra * own
        q = p + 1
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            if not has_pressure[j]:
                continue
            dx, dy, dz = displacement(position, i, j, period)
            r = np.sqrt(dx * dx + dy * dy + dz * dz)
            if r >= re:
                continue
            w = weight(r, re) * share(volume, j) * own
            diag += w
            if not dirichlet[j]:
                a_idx[q] = index[j]
                a_val[q] = -w
                q += 1
        a_idx[p] = row
        a_val[p] = diag


@nb.njit(cache=True)
def _ungrounded(a_ptr, a_idx, a_val):
    """Rows in connected groups that no Dirichlet condition reaches (singular blocks).

    A row is grounded if it is strictly diagonally dominant (a Dirichlet neighbour, a
    Dirichlet row itself, or compressibility); grounding spreads along matrix edges.
    """
    m = a_ptr.shape[0] - 1
    reached = np.zeros(m, dtype=np.bool_)
    queue = np.empty(m, dtype=np.int64)
    tail = 0
    for r in range(m):
        diag = 0.0
        off = 0.0
        for k in range(a_ptr[r], a_ptr[r + 1]):
            if a_idx[k] == r:
                diag += a_val[k]
            else:
                off += abs(a_val[k])
        if diag > off * (1.0 + 1e-12):
            reached[r] = True
            queue[tail] = r
            tail += 1
    head = 0
    while head < tail:
        r = queue[head]
        head += 1
        for k in range(a_ptr[r], a_ptr[r + 1]):
            c = a_idx[k]
            if not reached[c]:
                reached[c] = True
                queue[tail] = c
                tail += 1
    return ~reached


@nb.njit(cache=True)
def _pin_groups(a_ptr, a_idx, ungrounded, number_density_rows):
    """One row per ungrounded connected group: the one of lowest number density."""
    m = ungrounded.shape[0]
    seen = np.zeros(m, dtype=np.bool_)
    queue = np.empty(m, dtype=np.int64)
    pins = []
    for start in range(m):
        if not ungrounded[start] or seen[start]:
            continue
        seen[start] = True
        queue[0] = start
        head = 0
        tail = 1
        best = start
        while head < tail:
            r = queue[head]
            head += 1
            if number_density_rows[r] < number_density_rows[best]:
                best = r
            for k in range(a_ptr[r], a_ptr[r + 1]):
                c = a_idx[k]
                if not seen[c]:
                    seen[c] = True
                    queue[tail] = c
                    tail += 1
        pins.append(best)
    return np.array(pins, dtype=np.int64)


@nb.njit(parallel=True, cache=True)
def _dirichlet_rhs(position, indptr, indices, rows, value, re, period, volume):
    """sum over the neighbours j with a known pressure value[j] != 0 of w_ij value_j, for
    each row of ``rows``: the columns of known pressures moved to the right-hand side (the
    matrix stays symmetric)."""
    n = position.shape[0]
    out = np.zeros(n)
    rows_on = np.flatnonzero(rows)
    for slot in nb.prange(rows_on.shape[0]):
        i = rows_on[slot]
        own = share(volume, i)
        acc = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            if value[j] == 0.0:
                continue
            dx, dy, dz = displacement(position, i, j, period)
            r = np.sqrt(dx * dx + dy * dy + dz * dz)
            if r < re:
                acc += weight(r, re) * share(volume, j) * own * value[j]
        out[i] = acc
    return out


def assemble_ppe(position, indptr, indices, has_pressure, dirichlet, number_density, source,
                 *, re_lap, n0_lap, lam, dim, compressibility_diag=0.0, period=None,
                 volume=None, rows_mask=None, dirichlet_value=None):
    """Assemble the PPE as CSR over the pressure-carrying particles.

    Returns (A, b, rows, dirichlet) where ``rows`` are the particle indices of the matrix rows
    (in particle order) and ``dirichlet`` is the final Dirichlet mask (free surface plus one
    pin per otherwise singular group). Dirichlet rows are ``n0_lap * p_i = 0``.
    ``rows_mask`` (a superset of ``has_pressure``; None = ``has_pressure``) adds spare rows:
    particles outside ``has_pressure`` get the decoupled row ``n0_lap * p_i = 0`` and are seen
    by no other row, so the system for the pressure-carrying particles is unchanged. The step
    uses them to keep the matrix's size (and its AMG hierarchy) while walls become active.
    ``period``: periodic box lengths (m, 0 = open axis), see :mod:`snowmps.operators`;
    ``volume``: the particles' omega (module docstring), None or empty = 1.
    """
    period = as_period(period)
    volume = as_volume(volume)
    dirichlet = dirichlet & has_pressure
    rows_mask = has_pressure if rows_mask is None else rows_mask | has_pressure
    index, m = _compact_index(rows_mask)
    rows = np.flatnonzero(rows_mask)
    for _attempt in range(2):
        counts = _row_counts(position, indptr, indices, rows_mask, has_pressure, dirichlet,
                             index, re_lap, period)
        a_ptr = np.zeros(m + 1, dtype=np.int64)
        np.cumsum(counts[:m], out=a_ptr[1:])
        a_idx = np.empty(a_ptr[-1], dtype=np.int32)
        a_val = np.empty(a_ptr[-1])
        _fill_rows(position, indptr, indices, rows_mask, has_pressure, dirichlet, index, re_lap,
                   compressibility_diag, n0_lap, a_ptr, a_idx, a_val, period, volume)
        ungrounded = _ungrounded(a_ptr, a_idx, a_val)
        if not ungrounded.any():
            break
        pins = _pin_groups(a_ptr, a_idx, ungrounded, number_density[rows])
        dirichlet = dirichlet.copy()
        dirichlet[rows[pins]] = True
    b = -(lam * n0_lap / (2.0 * dim)) * source[rows]
    if volume.shape[0] > 0:
        b *= volume[rows]
    b[dirichlet[rows] | ~has_pressure[rows]] = 0.0
    if dirichlet_value is not None:  # known p at the Dirichlet particles (0 elsewhere)
        value = np.where(dirichlet & has_pressure, dirichlet_value, 0.0)
        unknown = rows_mask & has_pressure & ~dirichlet
        b += _dirichlet_rhs(position, indptr, indices, unknown, value, re_lap, period,
                            volume)[rows]
        b += n0_lap * value[rows]
    a = sp.csr_matrix((a_val, a_idx, a_ptr), shape=(m, m))
    a.has_sorted_indices = False
    return a, b, rows, dirichlet


GRADIENTS = ("koshizuka-oka", "plain", "corrected")
# p at the free-surface particles: Eq. 18's 0, or :func:`half_layer_pressure`
SURFACE_PRESSURES = ("zero", "half-layer")


@nb.njit(parallel=True, cache=True)
def local_minimum_pressure(position, pressure, indptr, indices, has_pressure, re, period):
    """p^_i = min(p_i, min_j p_j) over pressure-carrying neighbours within r_e."""
    out = pressure.copy()
    rows_on = np.flatnonzero(has_pressure)  # balanced threads (see operators.py)
    for slot in nb.prange(rows_on.shape[0]):
        i = rows_on[slot]
        pmin = pressure[i]
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            if not has_pressure[j] or pressure[j] >= pmin:
                continue
            dx, dy, dz = displacement(position, i, j, period)
            if dx * dx + dy * dy + dz * dz < re * re:
                pmin = pressure[j]
        out[i] = pmin
    return out


def pressure_gradient(name, position, pressure, indptr, indices, moving, has_pressure, re, n0,
                      dim, period=None, volume=None, wall_g=None, wall_hg=None, wall_m=None):
    """Eq. 4 applied to p for moving particles.

    ``koshizuka-oka``: p_i in Eq. 4 is replaced by the local minimum p^_i (Koshizuka & Oka
    1996), so every pair term is repulsive:  d/n0 sum_j (p_j - p^_i) r_ij/|r_ij|^2 w_ij.
    The offset p_i - p^_i ~ 2 rho g l0 acts as a background pressure that is not pairwise
    antisymmetric; on a square lattice it makes a still tank slide row against row (measured:
    0.4 m/s after 1 s in a 0.5 m tank at l0 = 0.02 m).
    ``plain``: Eq. 4 itself, d/n0 sum_j (p_j - p_i) r_ij/|r_ij|^2 w_ij. Alone it clumps
    (tensile instability: a still tank blows up within 0.2 s); use it with
    :func:`dynamic_stabilisation` (model option ``dynamic_stabilisation``).
    ``corrected``: Eq. 4 with the gradient correction of
    :func:`snowmps.operators.corrected_gradient` at every moving particle, exact for a linear
    pressure in any neighbourhood (not momentum-conserving). Plain Eq. 4 holds a
    free-surface particle of a still square lattice by half of rho g (the row below is
    compressed until its pressure makes up the rest) and pushes one shifted sideways off the
    particle below it further away (tests/test_operators.py); in the 2D still tank the
    motion starts in the top rows. With the correction the 2D still tank stays still (rise
    0.04 l0 in 3 s against 0.75 l0), but with p = 0 at the surface particles' centres, half
    a layer below the surface, every pressure is lower by about rho g l0/2
    (hydrostatic-3d floor -3.2 %, coulomb-slope +24 %). The water cases pair it with the
    surface pressure of the half layer above the surface particles (model option
    ``surface_pressure``, :func:`half_layer_pressure`), which removes that offset;
    docs/validation.md, "Gradient correction".
    ``period``: periodic box lengths (m, 0 = open axis), see :mod:`snowmps.operators`.

    Surface walls (walls/stamps.py) add their virtual points: ``wall_hg`` is their
    sum (p_k - p_i) r w / r^2 with the wall's hydrostatically continued pressure, ``wall_g``
    their sum r w / r^2 (for the offset p_i - p^_i of ``koshizuka-oka``), ``wall_m`` their
    moments (for ``corrected``); None: particle walls, already among the neighbours.
    """
    period, volume = as_period(period), as_volume(volume)
    if name not in GRADIENTS:
        raise ValueError(f"unknown pressure gradient {name!r}; valid: {', '.join(GRADIENTS)}")
    if name == "corrected":
        return corrected_gradient(position, pressure, indptr, indices, moving, moving,
                                  has_pressure, re, n0, dim, period, volume, pressure, 0.05,
                                  absent(wall_hg, 3), absent(wall_m, 6))
    if name == "plain":
        reference = pressure
    else:
        reference = local_minimum_pressure(position, pressure, indptr, indices, has_pressure, re,
                                           period)
    grad = gradient_from(position, pressure, reference, indptr, indices, moving, has_pressure,
                         re, n0, dim, period, volume)
    if wall_hg is not None:
        extra = wall_hg + (pressure - reference)[:, None] * wall_g
        grad += np.where(moving[:, None], (dim / n0) * extra, 0.0)
    return grad


def half_layer_pressure(position, pressure, indptr, indices, surface, has_pressure, re, n0,
                        dim, spacing, period=None, volume=None, wall_hg=None, wall_m=None):
    """Dirichlet values for the free-surface particles (model option ``surface_pressure =
    "half-layer"``): the pressure at their centres, half a layer below the surface of the
    particle volumes, p_s = (l0/2) |grad p| (0 elsewhere). The step passes the snow's
    surface particles, moving and erodible alike (a particle that deposits keeps its
    pressure, and so its load in the erosion condition, Eq. 23), not the walls.

    A surface particle stands for the volume l0^d around it, so the free surface p = 0 lies
    about l0/2 outside its centre, and at the surface grad p is normal to it; grad p is the
    corrected gradient (:func:`snowmps.operators.corrected_gradient`) of the last step's
    pressure at the current positions (lagged one step; p_s = 0 in the first step). In a
    still tank it converges to rho g l0/2 (with the rows below held, the update is
    p_s' = (p_below - p_s)/2, a contraction by half per step) and the layers carry
    rho g (k + 1/2) l0, the hydrostatic pressure from the surface of the volumes (measured:
    tests/test_validation_fast.py). With p = 0 at the centres (Eq. 18's surface condition, ``"zero"``) and a
    consistent gradient, every pressure is rho g l0/2 lower (docs/validation.md).
    """
    grad = corrected_gradient(position, pressure, indptr, indices, surface, surface,
                              has_pressure, re, n0, dim, as_period(period), as_volume(volume),
                              pressure, 0.05, absent(wall_hg, 3), absent(wall_m, 6))
    return 0.5 * spacing * np.sqrt((grad ** 2).sum(axis=1))


@nb.njit(parallel=True, cache=True)
def dynamic_stabilisation(position, velocity, indptr, indices, moving, distance, relaxation, dt,
                          period):
    """Velocity correction after the Dynamic Stabilisation (DS) idea of Tsuruta, Khayyer &
    Gotoh (2013, Comput. Fluids 82:158): a momentum-conserving pair correction that acts only
    on pairs closer than a reference distance. The formula below is this project's, written
    from that idea; it has not been checked line by line against the paper's equations.

    Every pair closer than ``distance`` (d_ij, here a fraction of l0) receives an equal and
    opposite change of its normal relative velocity, so that it separates at
    relaxation * (d_ij - r_ij) / dt: the closing speed is removed and the pair is pushed back
    towards d_ij (all of it in one step for relaxation = 1, the original DS). Between moving
    particles the change is split in halves (equal masses), so momentum is conserved; a fixed
    partner (wall, erodible) takes none of it. Pairs are evaluated from the same input
    velocities (Jacobi style), independent of the particle order. Returns the velocity change.
    ``period``: periodic box lengths (m, 0 = open axis), see :mod:`snowmps.operators`.
    """
    n = position.shape[0]
    dv = np.zeros((n, 3))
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
            if r == 0.0:
                continue
            need = relaxation * (distance - r) / dt - vsep
            if need <= 0.0:
                continue
            share = 0.5 if moving[j] else 1.0
            ux -= share * need * ex
            uy -= share * need * ey
            uz -= share * need * ez
        dv[i, 0] = ux
        dv[i, 1] = uy
        dv[i, 2] = uz
    return dv
