"""The normal stress of the Coulomb strength where the solved pressure is cut by the free
surface (``[snow] normal_stress = "overburden"``; docs/rheology.md, "Thin snow").

The critical stress of the paper is tau0 = c + p tan(phi) with p the MPS pressure (Eq. 18),
and every free-surface particle has p = 0 (Eq. 19, Dirichlet). In a layer a few particles
thick nearly every particle is on the surface, so the Coulomb strength vanishes where an
avalanche is thin (its front, edges and tail) and thin snow slides below its friction angle.

This module gives each moving particle the weight of the snow above it as a floor for that
normal stress: sigma_i = max(p_i, p_ob,i) with

    p_ob,i = rho (g . -n_i)_+ h_i ,

the lithostatic normal stress of a layer at depth h_i below its surface along the bed normal
n_i (the stress of an infinite layer on a slope, rho g cos(theta) h; Savage & Hutter 1989 take
the same overburden for the basal Coulomb friction of their depth-averaged model). Deep in a
layer the solved pressure is about this value and wins; near the surface, where the pressure
equation's Dirichlet condition takes it to 0 a particle too early, the floor does. The
pressure equation and the motion are untouched: only the strength (Eq. 22's tau0) uses sigma.

* **The bed normal** n_i points away from the bed: at particles with walls or erodible snow in
  reach it is the direction of sum_j (r_i - r_j) w_ij / r_ij^2 over those neighbours (and
  minus the surface walls' sum ``g``), elsewhere the mean of the neighbours' normals, spread
  up through the snow in :data:`SWEEPS` passes; where none reaches, -g/|g|.
* **The depth** h_i along n_i: l0/2 for a particle with no snow above it (the half layer of
  its own volume), else the weighted mean of h_j + s_ij over the snow particles j of the
  next layer up (s_ij = (r_j - r_i).n_i between 0.5 l0 and 1.8 l0, lateral offset below
  1.2 l0, weight 1 - lateral/1.2 l0), iterated layer by layer: on a lattice h is
  (k + 1/2) l0 in the k-th layer from the top. Snow separated from the particle by more
  than 1.8 l0 (spray above it) does not count.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..operators import absent, as_period, displacement, given, weight

SWEEPS = 8  # layers whose depth is followed (deeper, the solved pressure is lithostatic)
ABOVE_MIN, ABOVE_MAX, LATERAL = 0.5, 1.8, 1.2  # the next layer up, in l0


@nb.njit(parallel=True, cache=True)
def _bed_sums(position, indptr, indices, moving, re, period, wall_g):
    """sum over non-moving neighbours (walls, erodible snow) of (r_i - r_j) w / r^2, minus the
    surface walls' sum ``g`` (points into the walls), per moving particle."""
    n = position.shape[0]
    out = np.zeros((n, 3))
    rows_on = np.flatnonzero(moving)
    for slot in nb.prange(rows_on.shape[0]):
        i = rows_on[slot]
        sx = sy = sz = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            if moving[j]:
                continue
            dx, dy, dz = displacement(position, i, j, period)
            r2 = dx * dx + dy * dy + dz * dz
            w = weight(np.sqrt(r2), re)
            if w > 0.0:
                sx -= w * dx / r2
                sy -= w * dy / r2
                sz -= w * dz / r2
        if given(wall_g):
            sx -= wall_g[i, 0]
            sy -= wall_g[i, 1]
            sz -= wall_g[i, 2]
        out[i, 0] = sx
        out[i, 1] = sy
        out[i, 2] = sz
    return out


@nb.njit(parallel=True, cache=True)
def _spread_normals(position, indptr, indices, moving, re, period, normal, known):
    """One pass: a moving particle without a normal takes the weighted mean of its moving
    neighbours' normals (Jacobi: from the input arrays)."""
    out = normal.copy()
    now = known.copy()
    rows_on = np.flatnonzero(moving)
    for slot in nb.prange(rows_on.shape[0]):
        i = rows_on[slot]
        if known[i]:
            continue
        sx = sy = sz = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            if not (moving[j] and known[j]):
                continue
            dx, dy, dz = displacement(position, i, j, period)
            w = weight(np.sqrt(dx * dx + dy * dy + dz * dz), re)
            sx += w * normal[j, 0]
            sy += w * normal[j, 1]
            sz += w * normal[j, 2]
        norm = np.sqrt(sx * sx + sy * sy + sz * sz)
        if norm > 0.0:
            out[i, 0] = sx / norm
            out[i, 1] = sy / norm
            out[i, 2] = sz / norm
            now[i] = True
    return out, now


@nb.njit(parallel=True, cache=True)
def _deepen(position, indptr, indices, moving, snow, normal, depth, spacing, period):
    """One pass of the depth: h_i = mean over the next layer up of (h_j + s_ij), or l0/2."""
    out = depth.copy()
    lo, hi, lat = ABOVE_MIN * spacing, ABOVE_MAX * spacing, LATERAL * spacing
    rows_on = np.flatnonzero(moving)
    for slot in nb.prange(rows_on.shape[0]):
        i = rows_on[slot]
        nx, ny, nz = normal[i, 0], normal[i, 1], normal[i, 2]
        num = 0.0
        den = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            if not snow[j]:
                continue
            dx, dy, dz = displacement(position, i, j, period)
            s = dx * nx + dy * ny + dz * nz
            if s <= lo or s >= hi:
                continue
            ex, ey, ez = dx - s * nx, dy - s * ny, dz - s * nz
            side = np.sqrt(ex * ex + ey * ey + ez * ez)
            if side >= lat:
                continue
            w = 1.0 - side / lat
            num += w * (depth[j] + s)
            den += w
        out[i] = num / den if den > 0.0 else 0.5 * spacing
    return out


def bed_normals(position, indptr, indices, moving, re, period, gravity, wall_g=None):
    """Unit bed normal per particle (rows: the moving ones; see the module docstring)."""
    g = np.asarray(gravity, dtype=np.float64)
    up = -g / max(float(np.linalg.norm(g)), 1e-300)
    raw = _bed_sums(position, indptr, indices, moving, re, as_period(period), absent(wall_g, 3))
    norm = np.sqrt((raw ** 2).sum(axis=1))
    known = moving & (norm > 0.0)
    normal = np.zeros_like(raw)
    normal[known] = raw[known] / norm[known, None]
    for _ in range(SWEEPS):
        if known[moving].all():
            break
        normal, known = _spread_normals(position, indptr, indices, moving, re, period, normal,
                                        known)
    normal[moving & ~known] = up
    return normal


def overburden(position, indptr, indices, moving, snow, spacing, re, period, gravity,
               density, wall_g=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(p_ob (Pa), (g . -n)_+ (m/s^2), n) per moving particle, 0 elsewhere (module docstring).
    ``indptr, indices``: a neighbour list reaching at least 1.8 l0 (and r_e for the bed
    normal)."""
    period = as_period(period)
    normal = bed_normals(position, indptr, indices, moving, re, period, gravity, wall_g)
    depth = np.where(moving, 0.5 * spacing, 0.0)
    for _ in range(SWEEPS):
        depth = _deepen(position, indptr, indices, moving, snow, normal, depth, spacing,
                        period)
    g = np.asarray(gravity, dtype=np.float64)
    load = np.where(moving, np.maximum(-(normal @ g), 0.0), 0.0)
    return np.where(moving, density * load * depth, 0.0), load, normal



def coulomb_normal_stress(strength, pressure: np.ndarray) -> np.ndarray:
    """sigma for tau0 = c + sigma tan(phi): the pressure itself when ``strength`` is None,
    else max(p, p_ob) times tan(delta)/tan(phi) at the snow in contact with a wall.
    ``strength``: (p_ob or None, bed factor per particle or None), from the rheology stage."""
    if strength is None:
        return pressure
    floor, factor = strength
    sigma = pressure if floor is None else np.maximum(pressure, floor)
    return sigma if factor is None else sigma * factor
