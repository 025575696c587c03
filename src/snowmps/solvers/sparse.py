"""The sum of two CSR matrices on all threads, with the bits of scipy's ``a + scale * b``.

The viscous step adds three matrices per step (the pairs' backward-Euler matrix, the surface
walls' no-slip diagonal, dt K of the particle stress, the Coulomb bed's drag), and scipy's sum
runs on one thread: 34 ms of a 0.39 s step at l0 = 1 cm on the chute. ``csr_add`` gives the same
matrix entry for entry and in the same order within each row, so that every product with it,
and so the whole run, keeps its bits. The order is scipy's for matrices whose rows are not
sorted (as ours are not): within a row, the columns in the reverse of the order in which they
first appear, a's row first, then b's; entries that sum to exactly zero are left out. (When
both operands have sorted rows scipy merges them in column order instead; ``csr_add`` does the
same then.)
"""

from __future__ import annotations

import numba as nb
import numpy as np
import scipy.sparse as sp


def row_blocks(m: int) -> int:
    """Row blocks of a row-by-row kernel, each with its own scratch arrays: a few per thread
    (the result does not depend on the count: each row is summed in its own fixed order)."""
    return max(1, min(m, 4 * nb.get_num_threads()))


@nb.njit(inline="always", cache=True)
def link_first(nxt, j, head, length):
    """scipy's order for a row: column j, seen for the first time in the row (nxt[j] == -1),
    goes to the front of the row's linked list; returns (head, length) after it."""
    if nxt[j] != -1:
        return head, length
    nxt[j] = head
    return np.int64(j), length + 1


@nb.njit(cache=True)
def sorted_rows(ptr, idx):
    """True when every row's columns increase strictly (scipy's canonical format)."""
    for i in range(ptr.shape[0] - 1):
        for q in range(ptr[i] + 1, ptr[i + 1]):
            if idx[q] <= idx[q - 1]:
                return False
    return True


@nb.njit(parallel=True, cache=True)
def _add_rows(a_ptr, a_idx, a_val, b_ptr, b_idx, b_val, scale, n_col, merge, blocks,
              out_idx, out_val, kept):
    """Row i of a + scale b into out[a_ptr[i] + b_ptr[i]:], its length into kept[i]."""
    m = a_ptr.shape[0] - 1
    for block in nb.prange(blocks):
        a_row = np.zeros(n_col)
        b_row = np.zeros(n_col)
        nxt = np.full(n_col, -1, dtype=np.int64)
        for i in range(block * m // blocks, (block + 1) * m // blocks):
            start = a_ptr[i] + b_ptr[i]
            n = 0
            if merge:  # both rows sorted: merge by column
                p, q = a_ptr[i], b_ptr[i]
                while p < a_ptr[i + 1] or q < b_ptr[i + 1]:
                    if q == b_ptr[i + 1] or (p < a_ptr[i + 1] and a_idx[p] < b_idx[q]):
                        j, v = a_idx[p], a_val[p]
                        p += 1
                    elif p == a_ptr[i + 1] or b_idx[q] < a_idx[p]:
                        j, v = b_idx[q], scale * b_val[q]
                        q += 1
                    else:
                        j, v = a_idx[p], a_val[p] + scale * b_val[q]
                        p += 1
                        q += 1
                    if v != 0.0:
                        out_idx[start + n] = j
                        out_val[start + n] = v
                        n += 1
                kept[i] = n
                continue
            head = -2
            length = 0
            for p in range(a_ptr[i], a_ptr[i + 1]):
                a_row[a_idx[p]] += a_val[p]
                head, length = link_first(nxt, a_idx[p], head, length)
            for q in range(b_ptr[i], b_ptr[i + 1]):
                b_row[b_idx[q]] += scale * b_val[q]
                head, length = link_first(nxt, b_idx[q], head, length)
            for _ in range(length):
                v = a_row[head] + b_row[head]
                if v != 0.0:
                    out_idx[start + n] = head
                    out_val[start + n] = v
                    n += 1
                j = head
                head = nxt[head]
                nxt[j] = -1
                a_row[j] = 0.0
                b_row[j] = 0.0
            kept[i] = n


@nb.njit(parallel=True, cache=True)
def _compact(starts, loose_idx, loose_val, out_ptr, idx, val):
    for i in nb.prange(out_ptr.shape[0] - 1):
        src = starts[i]
        for k in range(out_ptr[i + 1] - out_ptr[i]):
            idx[out_ptr[i] + k] = loose_idx[src + k]
            val[out_ptr[i] + k] = loose_val[src + k]


def close_gaps(starts, kept, loose_idx, loose_val, index):
    """CSR (indptr, indices, data) of rows written with room to spare: row i's ``kept[i]``
    entries from ``starts[i]`` in the loose arrays, packed; indices and indptr of ``index``."""
    out_ptr = np.zeros(len(kept) + 1, dtype=index)
    np.cumsum(kept, out=out_ptr[1:])
    idx = np.empty(out_ptr[-1], dtype=index)
    val = np.empty(out_ptr[-1])
    _compact(np.asarray(starts, np.int64), loose_idx, loose_val, out_ptr, idx, val)
    return out_ptr, idx, val


def index_dtype(room: int, n_col: int):
    """The index type scipy gives a sum with room for ``room`` entries."""
    return np.int32 if max(room, n_col) < np.iinfo(np.int32).max else np.int64


def csr_add(a: sp.csr_matrix, b: sp.csr_matrix, scale: float = 1.0) -> sp.csr_matrix:
    """a + scale * b as CSR, with scipy's entries in scipy's order (module docstring)."""
    if a.shape != b.shape:
        raise ValueError(f"csr_add: shapes {a.shape} and {b.shape} differ")
    a, b = a.tocsr(), b.tocsr()
    merge = bool(sorted_rows(a.indptr, a.indices) and sorted_rows(b.indptr, b.indices))
    m, n_col = a.shape
    room = a.nnz + b.nnz
    out_idx = np.empty(room, dtype=np.int64)
    out_val = np.empty(room)
    kept = np.zeros(m, dtype=np.int64)
    a_ptr, b_ptr = a.indptr.astype(np.int64), b.indptr.astype(np.int64)
    _add_rows(a_ptr, a.indices, a.data.astype(np.float64, copy=False), b_ptr, b.indices,
              b.data.astype(np.float64, copy=False), float(scale), n_col, merge, row_blocks(m),
              out_idx, out_val, kept)
    out_ptr, idx, val = close_gaps(a_ptr[:-1] + b_ptr[:-1], kept, out_idx, out_val,
                                   index_dtype(room, n_col))
    out = sp.csr_matrix((val, idx, out_ptr), shape=a.shape)
    out.has_sorted_indices = merge
    return out
