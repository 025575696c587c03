"""The yield part of the viscous term as the divergence of a particle stress (``viscous_form
= "stress"``, the default; docs/rheology.md).

The pairwise term of physics/viscosity.py puts a viscosity on every pair within r_e,lap
(3.1 l0). At a Bingham plug's edge those pairs reach from the sheared layer deep into the
plug, and the measured shear keeps running about 2 l0 into the analytic plug whatever the
pair mean, m or the radii (docs/validation.md). This form leaves on the pairs only the
plastic viscosity eta plus a share theta (``yield_pair_fraction``, 0.05) of the rest of
Eq. 22, eta_y,i = eta'_i - eta (>= 0), and writes (1 - theta) eta_y as a stress carried by
the particle itself:

    (1/rho) div(eta_y grad u_a)_i  ~=  -(1/rho) sum_b [G_b^T diag(eta_y) G_b u_a]_i ,

with G_b the matrix of Eq. 4 (component b of the gradient, radius r_e,shear) over the moving
particles: the same gradient that measures the shear rate (physics/rheology.py), wall
particles carrying the mirrored no-slip velocity. On a perfect lattice G_b^T = -G_b, so this
is the MPS divergence of the particle stress eta_y,i (grad u_a)_i; elsewhere (surface,
walls) it is the variational form: the force is minus the derivative of the dissipation
sum_i eta_y,i |G u_a|_i^2 / 2, so the term is symmetric negative semi-definite and can only
remove energy, and backward Euler with it stays a symmetric positive-definite system.

The stress form is component-wise, div(eta_y grad u_a), not div(2 eta_y D): the two are equal
for uniform eta_y in incompressible flow and for the simple shear of the validations; the
component-wise form keeps one matrix for all velocity components. G has a null mode on a
lattice (a velocity alternating from one layer to the next has a zero Eq. 4 gradient); the
pairs' eta + theta eta_y damp it (with theta = 0 a deposit kept jittering for seconds).
"""

from __future__ import annotations

import numba as nb
import numpy as np
import scipy.sparse as sp

from ..operators import as_period, as_volume, displacement, share, weight
from ..solvers.sparse import row_blocks as _blocks  # (tests vary the count through _blocks)
from ..solvers.sparse import close_gaps, csr_add, index_dtype, link_first, sorted_rows
from .viscosity import moving_row_counts
from .walls import wall_factor


@nb.njit(parallel=True, cache=True)
def _gradient_fill(position, velocity, indptr, indices, moving, index, re, scale, wall_depth,
                   gap, beta_max, period, volume, g_ptr, g_idx, g_val, known):
    rows_on = np.flatnonzero(moving)  # balanced threads (see operators.py)
    for slot in nb.prange(rows_on.shape[0]):
        i = rows_on[slot]
        row = index[i]
        p = g_ptr[row]
        q = p + 1
        d0 = d1 = d2 = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            dx, dy, dz = displacement(position, i, j, period)
            r2 = dx * dx + dy * dy + dz * dz
            r = np.sqrt(r2)
            if r >= re:
                continue
            f = scale * weight(r, re) * share(volume, j) / r2
            if moving[j]:
                g_idx[q] = index[j]
                g_val[q, 0] = f * dx
                g_val[q, 1] = f * dy
                g_val[q, 2] = f * dz
                q += 1
                d0 -= f * dx
                d1 -= f * dy
                d2 -= f * dz
            else:  # (u_j - beta u_i): beta on the diagonal, u_j known
                b = wall_factor(gap[i], wall_depth[j], beta_max)
                d0 -= b * f * dx
                d1 -= b * f * dy
                d2 -= b * f * dz
                for a in range(3):
                    known[row, 0, a] += f * dx * velocity[j, a]
                    known[row, 1, a] += f * dy * velocity[j, a]
                    known[row, 2, a] += f * dz * velocity[j, a]
        g_idx[p] = row
        g_val[p, 0] = d0
        g_val[p, 1] = d1
        g_val[p, 2] = d2


@nb.njit(parallel=True, cache=True)
def near_free_surface(position, indptr, indices, rows, surface, re, period):
    """True for the ``rows`` that are on the free surface or have a surface particle within
    ``re``: where Eq. 4's stencil is cut by the surface."""
    n = position.shape[0]
    out = np.zeros(n, dtype=np.bool_)
    rows_on = np.flatnonzero(rows)  # balanced threads (see operators.py)
    for slot in nb.prange(rows_on.shape[0]):
        i = rows_on[slot]
        if surface[i]:
            out[i] = True
            continue
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            if not surface[j]:
                continue
            dx, dy, dz = displacement(position, i, j, period)
            if np.sqrt(dx * dx + dy * dy + dz * dz) < re:
                out[i] = True
                break
    return out


def gradient_matrices(position, velocity, indptr, indices, moving, *, re, n0, dim,
                      wall_depth, gap, beta_max, period=None, volume=None, wall_s=None):
    """Eq. 4 over the moving particles as matrices: (G, known, rows).

    G is a list of ``dim`` CSR matrices (m x m; the x and z components in 2D, x, y, z in 3D),
    ``known`` is (m, dim, 3): the part of (grad u_a)_b carried by fixed particles' own
    velocities, so that (grad u_a)_b = G[b] @ u_a[rows] + known[:, b, a]. ``rows`` are the
    particle indices of the matrix rows. Reproduces physics/rheology.shear_rate's gradient.
    ``wall_s`` (n, 3): the surface walls' sum_k omega beta_k w r / r^2 (walls/stamps.py), on
    the diagonal as -wall_s (the wall's mirrored velocity is -(beta - 1) u_i).
    """
    period, volume = as_period(period), as_volume(volume)
    rows = np.flatnonzero(moving)
    index = np.full(len(moving), -1, dtype=np.int64)
    index[rows] = np.arange(len(rows))
    m = len(rows)
    counts = moving_row_counts(position, indptr, indices, moving, index, re, period)
    g_ptr = np.zeros(m + 1, dtype=np.int64)
    np.cumsum(counts[:m], out=g_ptr[1:])
    g_idx = np.empty(g_ptr[-1], dtype=np.int32)
    g_val = np.empty((g_ptr[-1], 3))
    known = np.zeros((m, 3, 3))
    _gradient_fill(position, velocity, indptr, indices, moving, index, re, dim / n0,
                   wall_depth, gap, float(beta_max), period, volume, g_ptr, g_idx, g_val,
                   known)
    if wall_s is not None:  # the first entry of each row is its diagonal
        g_val[g_ptr[:-1]] -= (dim / n0) * wall_s[rows]
    axes = (0, 2) if dim == 2 else (0, 1, 2)
    mats = [sp.csr_matrix((np.ascontiguousarray(g_val[:, b]), g_idx, g_ptr), shape=(m, m))
            for b in axes]
    return mats, np.ascontiguousarray(known[:, list(axes), :]), rows


def velocity_gradient(gradients, known, velocity):
    """(m, dim, dim) array grad[i, a, b] = d u_a / d x_b of Eq. 4 at the rows (the ``dim``
    components and axes that ``gradients`` has)."""
    dim = len(gradients)
    comps = (0, 2) if dim == 2 else (0, 1, 2)
    out = np.empty((gradients[0].shape[0], dim, dim))
    for b, g in enumerate(gradients):
        gu = g @ velocity + known[:, b, :]
        for a, c in enumerate(comps):
            out[:, a, b] = gu[:, c]
    return out


@nb.njit(cache=True)
def _transpose(ptr, idx, val, m):
    """CSR transpose of a matrix with several value columns sharing one pattern (a counting
    sort by column; within a row of the transpose the entries keep the original row order)."""
    counts = np.zeros(m + 1, dtype=np.int64)
    for q in range(idx.shape[0]):
        counts[idx[q] + 1] += 1
    t_ptr = np.cumsum(counts)
    fill = t_ptr[:-1].copy()
    t_idx = np.empty(idx.shape[0], dtype=np.int32)
    t_val = np.empty_like(val)
    for k in range(m):
        for q in range(ptr[k], ptr[k + 1]):
            j = idx[q]
            slot = fill[j]
            fill[j] += 1
            t_idx[slot] = k
            t_val[slot] = val[q]
    return t_ptr, t_idx, t_val




# The Gram kernels index with unsigned integers (numba then skips the negative-index
# wrap-around) and take the row's column of G^T and w[k] out of the inner loop: half the time
# of the fill at l0 = 1 cm on the chute (80 -> 42 ms), the same bits (the products are the
# same, summed in the same order).


@nb.njit(inline="always", cache=True)
def _gram_term(t0, t1, t2, val, q, wk, three):
    """G[k, i] . G[k, j] w[k], the term of K[i, j] from particle k (t: G's column i at row k;
    val[q]: row k at column j): one definition for both Gram kernels, whose bits must agree."""
    if three:
        return (t0 * val[q, 0] + t1 * val[q, 1] + t2 * val[q, 2]) * wk
    return (t0 * val[q, 0] + t1 * val[q, 1]) * wk


@nb.njit(parallel=True, cache=True)
def _gram_fill(t_ptr, t_idx, t_val, ptr, idx, val, w, m, blocks, out_ptr, out_idx, out_val):
    three = val.shape[1] > 2  # 3D: x, y, z; 2D: x, z
    for block in nb.prange(blocks):
        slot = np.full(m, -1, dtype=np.int64)  # where column j sits in the current row
        for i in range(block * m // blocks, (block + 1) * m // blocks):
            start = out_ptr[i]
            n = 0
            for p in range(nb.uint64(t_ptr[i]), nb.uint64(t_ptr[i + 1])):
                k = nb.uint64(t_idx[p])  # G[k, i] != 0
                wk = w[k]
                t0 = t_val[p, 0]
                t1 = t_val[p, 1]
                t2 = t_val[p, 2] if three else 0.0
                for q in range(nb.uint64(ptr[k]), nb.uint64(ptr[k + 1])):
                    j = nb.uint64(idx[q])
                    v = _gram_term(t0, t1, t2, val, q, wk, three)
                    at = slot[j]
                    if at < start:  # first time in row i (earlier rows sit below start)
                        slot[j] = start + n
                        out_idx[start + n] = j
                        out_val[start + n] = v
                        n += 1
                    else:
                        out_val[at] += v


def _weighted_gram(t_ptr, t_idx, t_val, ptr, idx, val, w, m):
    """sum_b G_b^T diag(w) G_b as CSR, row by row (Gustavson) on all threads; the same bits
    whatever the thread count (a row's sums run in a fixed order)."""
    blocks = _blocks(m)
    none = np.zeros(m + 1, dtype=ptr.dtype)  # K's own columns: the union with no matrix
    counts = _union_counts(none, idx[:0], t_ptr, t_idx, ptr, idx, m, blocks)
    out_ptr = np.zeros(m + 1, dtype=np.int64)
    np.cumsum(counts, out=out_ptr[1:])
    out_idx = np.empty(out_ptr[-1], dtype=np.int32)
    out_val = np.empty(out_ptr[-1])
    _gram_fill(t_ptr, t_idx, t_val, ptr, idx, val, np.ascontiguousarray(w), m, blocks,
               out_ptr, out_idx, out_val)
    k = sp.csr_matrix((out_val, out_idx, out_ptr), shape=(m, m))
    k.has_sorted_indices = False
    return k


@nb.njit(parallel=True, cache=True)
def _union_counts(a_ptr, a_idx, t_ptr, t_idx, ptr, idx, m, blocks):
    """Per row, the columns of a's row and of G^T W G's row together."""
    counts = np.zeros(m, dtype=np.int64)
    for block in nb.prange(blocks):
        marker = np.full(m, -1, dtype=np.int64)
        for i in range(block * m // blocks, (block + 1) * m // blocks):
            n = 0
            for p in range(nb.uint64(a_ptr[i]), nb.uint64(a_ptr[i + 1])):
                j = nb.uint64(a_idx[p])
                if marker[j] != i:
                    marker[j] = i
                    n += 1
            for p in range(nb.uint64(t_ptr[i]), nb.uint64(t_ptr[i + 1])):
                k = nb.uint64(t_idx[p])
                for q in range(nb.uint64(ptr[k]), nb.uint64(ptr[k + 1])):
                    j = nb.uint64(idx[q])
                    if marker[j] != i:
                        marker[j] = i
                        n += 1
            counts[i] = n
    return counts


@nb.njit(parallel=True, cache=True)
def _gram_add_fill(a_ptr, a_idx, a_val, t_ptr, t_idx, t_val, ptr, idx, val, w, scale, m,
                   blocks, out_ptr, out_idx, out_val, kept, ordered):
    """Row i of a + scale K (K = sum_b G_b^T diag(w) G_b, each entry summed as _gram_fill
    sums it) into out[out_ptr[i]:], in the order of solvers/sparse.csr_add for unsorted rows
    (the columns in the reverse of their first appearance, a's row first, then K's; exact
    zeros left out); its length into kept[i], and whether K's row came in increasing column
    order into ordered[i]."""
    three = val.shape[1] > 2
    for block in nb.prange(blocks):
        a_row = np.zeros(m)
        k_row = np.zeros(m)
        nxt = np.full(m, -1, dtype=np.int32)
        in_k = np.full(m, -1, dtype=np.int32)  # i once column j is in K's row i
        for i in range(block * m // blocks, (block + 1) * m // blocks):
            head = -2
            length = 0
            for p in range(nb.uint64(a_ptr[i]), nb.uint64(a_ptr[i + 1])):
                a_row[a_idx[p]] += a_val[p]
                head, length = link_first(nxt, a_idx[p], head, length)
            last = -1
            rising = True
            for p in range(nb.uint64(t_ptr[i]), nb.uint64(t_ptr[i + 1])):
                k = nb.uint64(t_idx[p])  # G[k, i] != 0
                wk = w[k]
                t0 = t_val[p, 0]
                t1 = t_val[p, 1]
                t2 = t_val[p, 2] if three else 0.0
                for q in range(nb.uint64(ptr[k]), nb.uint64(ptr[k + 1])):
                    j = idx[q]
                    v = _gram_term(t0, t1, t2, val, q, wk, three)
                    if in_k[j] == i:
                        k_row[j] += v
                        continue
                    in_k[j] = i
                    k_row[j] = v
                    rising = rising and j > last
                    last = j
                    head, length = link_first(nxt, j, head, length)
            start = out_ptr[i]
            n = 0
            for _ in range(length):
                j = head
                b = 0.0 + scale * k_row[j] if in_k[j] == i else 0.0
                v = a_row[j] + b
                if v != 0.0:
                    out_idx[start + n] = j
                    out_val[start + n] = v
                    n += 1
                head = nxt[j]
                nxt[j] = -1
                a_row[j] = 0.0
            kept[i] = n
            ordered[i] = rising


def _gram_added(a, t_ptr, t_idx, t_val, ptr, idx, val, w, m, scale):
    """a + scale K with the bits of csr_add(a, K, scale) (solvers/sparse.py), without forming
    K: half the passes over memory of the two steps."""
    blocks = _blocks(m)
    a_ptr, a_idx = a.indptr, a.indices
    counts = _union_counts(a_ptr, a_idx, t_ptr, t_idx, ptr, idx, m, blocks)
    out_ptr = np.zeros(m + 1, dtype=np.int64)
    np.cumsum(counts, out=out_ptr[1:])
    index = index_dtype(a.nnz + out_ptr[-1], m)
    out_idx = np.empty(out_ptr[-1], dtype=index)
    out_val = np.empty(out_ptr[-1])
    kept = np.zeros(m, dtype=np.int64)
    ordered = np.zeros(m, dtype=np.bool_)
    _gram_add_fill(a_ptr, a_idx, a.data.astype(np.float64, copy=False), t_ptr, t_idx, t_val,
                   ptr, idx, val, np.ascontiguousarray(w), float(scale), m, blocks, out_ptr,
                   out_idx, out_val, kept, ordered)
    if ordered.all() and sorted_rows(a_ptr, a_idx):  # both sorted: csr_add merges instead
        return csr_add(a, _weighted_gram(t_ptr, t_idx, t_val, ptr, idx, val, w, m), scale)
    if kept.sum() == out_ptr[-1]:  # nothing summed to zero: no gaps to close
        out = sp.csr_matrix((out_val, out_idx, out_ptr.astype(index)), shape=(m, m))
    else:
        ptr_, idx_, val_ = close_gaps(out_ptr[:-1], kept, out_idx, out_val, index)
        out = sp.csr_matrix((val_, idx_, ptr_), shape=(m, m))
    out.has_sorted_indices = False
    return out


def stress_operator(gradients, known, eta_yield, velocity, *, rho, eta_yield_now=None,
                    bulk=None, into=None, scale=1.0):
    """(K, k0, c): the yield term per unit mass over the matrix rows,

        (1/rho) div(eta_y grad u_a)  =  -(K @ u_a + k0[:, a]) + c[:, a],

    with K = (1/rho) sum_b G_b^T diag(eta_y) G_b (symmetric positive semi-definite), k0 the
    fixed particles' share and c the correction that makes the divergence vanish for a
    uniform stress whatever the particle arrangement:

        F_i = -sum_k G_b[k, i] (tau_k - tau_i),  i.e.  -G_b^T tau + tau_i (G_b^T 1)_i .

    Without c, -G_b^T tau of a uniform tau is tau (G_b^T 1)_i, a force wherever the particles
    are off the lattice (measured on Bingham Poiseuille: layers of the sheared zone pushed by
    +-100 N/m^3 of a 400 N/m^3 body force, which drives the null mode of G). c is evaluated at
    ``velocity`` (the rows' velocities, (m, 3)) with ``eta_yield_now`` (default
    ``eta_yield``), the yield viscosity at that velocity's own |grad u|: then
    tau_y = eta_y |grad u| stays below tau0 whatever the velocity (rotation included), and
    the lagged c is bounded like a body force. (With eta_y of the step's start and a velocity that has moved
    since, eta_y |grad u| is not bounded: a block at rest with eta_y = m tau0 given a shear
    rate by the projection blew up in its first step.) ``eta_yield`` is per matrix row (Pa s).

    c is applied on the ``bulk`` rows only (default all): where the stencil is cut by a free
    surface, -G^T tau carries the surface's natural zero-traction condition, and c would
    replace it by the particle's own stress outside (measured on the cohesive slope layer of
    ``coulomb-slope``: a layer thinner than h_c, pushed down-slope by its top layers, flowed
    at 29 % of the reference speed).

    ``into``: a CSR matrix of the rows' size; then the first result is into + scale K, with
    the bits of solvers/sparse.csr_add(into, K, scale), formed without K itself (the
    backward-Euler matrix of the viscous step).
    """
    now = w = np.asarray(eta_yield, float) / rho
    if eta_yield_now is not None:
        now = np.asarray(eta_yield_now, float) / rho
    m = gradients[0].shape[0]
    ptr, idx = gradients[0].indptr, gradients[0].indices  # one pattern for every axis
    if not all(np.array_equal(g.indptr, ptr) and np.array_equal(g.indices, idx)
               for g in gradients[1:]):
        raise ValueError("stress_operator needs gradient matrices with one sparsity pattern "
                         "(as gradient_matrices builds them)")
    val = np.ascontiguousarray(np.column_stack([g.data for g in gradients]))
    t_ptr, t_idx, t_val = _transpose(ptr, idx, val, m)
    if into is None:
        k = _weighted_gram(t_ptr, t_idx, t_val, ptr, idx, val, w, m)
    else:
        k = _gram_added(into.tocsr(), t_ptr, t_idx, t_val, ptr, idx, val, w, m, scale)
    # G_b^T (w known_b), (G_b^T 1) and the lagged correction
    k0 = np.zeros((m, 3))
    c = np.zeros_like(k0)
    for b in range(len(gradients)):
        gt = sp.csr_matrix((t_val[:, b], t_idx, t_ptr), shape=(m, m))
        k0 += gt @ (w[:, None] * known[:, b, :])
        column_sum = gt @ np.ones(m)
        c += (column_sum * now)[:, None] * (gradients[b] @ velocity + known[:, b, :])
    if bulk is not None:
        c[~np.asarray(bulk, bool)] = 0.0
    return k, k0, c
