"""A threaded V-cycle on a pyamg smoothed-aggregation hierarchy (the ``amg-cg`` preconditioner).

pyamg builds the hierarchy (aggregation, smoothed prolongators P, Galerkin coarse matrices
R A P with R = P^T; Vanek, Mandel & Brezina 1996); its own cycle runs on one thread: its
Gauss-Seidel smoother is sequential by nature and scipy's sparse products are single-threaded.
Here the cycle runs compiled on all of numba's threads:

* products A x, P x, R x row by row (``prange`` over rows);
* the smoother is *hybrid* symmetric Gauss-Seidel (the hypre default, Baker, Falgout, Kolev &
  Yang 2011, SIAM J. Sci. Comput. 33:2864): the rows are cut into ``BLOCKS`` contiguous
  blocks; inside a block a forward (then backward) Gauss-Seidel sweep, across blocks the
  values from before the sweep (Jacobi). The block count is fixed, not the thread count, so
  the result is the same on any number of threads. With the rows in cell order a block is a
  slab of space and few couplings cross blocks, so it smooths nearly as well as sequential
  Gauss-Seidel;
* the coarsest level is solved exactly with a dense pseudo-inverse (as pyamg's ``pinv``).

The cycle is symmetric (a symmetric sweep before and after the coarse correction: the
forward hybrid sweep's matrix, blockdiag(D + L), has the backward sweep's as its transpose),
so it is a valid preconditioner for CG.
"""

from __future__ import annotations

import numba as nb
import numpy as np
import scipy.linalg
import scipy.sparse as sp

BLOCKS = 64  # smoother blocks per level (independent of the thread count, see above)


# Indices are cast to unsigned before they index: numba then skips its negative-index
# wrap-around, which halved the time of the product (3.5 -> 1.8 ms per thread pair at 3.8M
# non-zeros; the signed kernel on one thread took twice scipy's time, the unsigned one the same).


@nb.njit(parallel=True, cache=True)
def csr_matvec(ptr, idx, val, x, out):
    """out = A x for CSR arrays (rows summed in their stored order: the same bits as scipy)."""
    for r in nb.prange(ptr.shape[0] - 1):
        s = 0.0
        for k in range(nb.uint64(ptr[r]), nb.uint64(ptr[r + 1])):
            s += val[k] * x[nb.uint64(idx[k])]
        out[r] = s


@nb.njit(parallel=True, cache=True)
def _residual(ptr, idx, val, x, b, out):
    for r in nb.prange(ptr.shape[0] - 1):
        s = b[r]
        for k in range(nb.uint64(ptr[r]), nb.uint64(ptr[r + 1])):
            s -= val[k] * x[nb.uint64(idx[k])]
        out[r] = s


@nb.njit(parallel=True, cache=True)
def _hybrid_sweep(ptr, idx, val, inv_diag, x, b, forward, blocks):
    """One hybrid Gauss-Seidel sweep on A x = b, in place (module docstring)."""
    m = ptr.shape[0] - 1
    before = x.copy()
    for blk in nb.prange(blocks):
        lo = nb.uint64(blk * m // blocks)
        hi = nb.uint64((blk + 1) * m // blocks)
        for t in range(hi - lo):
            i = lo + t if forward else hi - nb.uint64(1) - t
            s = b[i]
            for k in range(nb.uint64(ptr[i]), nb.uint64(ptr[i + 1])):
                j = nb.uint64(idx[k])
                if j == i:
                    continue
                if lo <= j < hi:
                    s -= val[k] * x[j]
                else:
                    s -= val[k] * before[j]
            x[i] = s * inv_diag[i]


def _csr(a) -> sp.csr_matrix:
    """CSR with float64 values and int32 columns, without copies where it already is one. The
    kernels need no sorted columns; pyamg's matrices and the PPE have no duplicate entries."""
    a = a.tocsr() if sp.issparse(a) else sp.csr_matrix(a)
    if a.data.dtype != np.float64 or a.indices.dtype != np.int32:
        a = sp.csr_matrix((a.data.astype(np.float64), a.indices.astype(np.int32), a.indptr),
                          shape=a.shape)
    return a


class _Level:
    def __init__(self, a, p=None, r=None):
        self.a = _csr(a)
        self.p = None if p is None else _csr(p)
        self.r = None if r is None else _csr(r)
        d = self.a.diagonal()
        self.inv_diag = np.where(d != 0.0, 1.0 / np.where(d != 0.0, d, 1.0), 0.0)
        self.res = np.zeros(self.a.shape[0])
        self.blocks = min(BLOCKS, max(self.a.shape[0] // 64, 1))  # no block is empty


class ThreadedVCycle:
    """Applies one V-cycle of a pyamg ``MultilevelSolver``'s hierarchy as M^-1 r."""

    def __init__(self, ml):
        levels = ml.levels
        self.levels = [_Level(lv.A, lv.P, lv.R) for lv in levels[:-1]]
        self.coarse = scipy.linalg.pinvh(_csr(levels[-1].A).toarray())

    def refresh_fine(self, a) -> None:
        """Smooth the finest level with ``a`` (same size and rows as the matrix the hierarchy
        was built on, the current step's), keeping the coarse levels."""
        if self.levels:
            lv = self.levels[0]
            if a.shape != lv.a.shape:
                raise ValueError(f"fine matrix {a.shape} does not match {lv.a.shape}")
            self.levels[0] = _Level(a, lv.p, lv.r)

    def _smooth(self, lv, x, b):
        a = lv.a
        for forward in (True, False):  # symmetric sweep
            _hybrid_sweep(a.indptr, a.indices, a.data, lv.inv_diag, x, b, forward, lv.blocks)

    def _cycle(self, k, b):
        if k == len(self.levels):
            return self.coarse @ b
        lv = self.levels[k]
        x = np.zeros_like(b)
        self._smooth(lv, x, b)
        a = lv.a
        _residual(a.indptr, a.indices, a.data, x, b, lv.res)
        rc = np.empty(lv.r.shape[0])
        csr_matvec(lv.r.indptr, lv.r.indices, lv.r.data, lv.res, rc)
        xc = self._cycle(k + 1, rc)
        correction = np.empty(lv.p.shape[0])
        csr_matvec(lv.p.indptr, lv.p.indices, lv.p.data, xc, correction)
        x += correction
        self._smooth(lv, x, b)
        return x

    def __call__(self, r: np.ndarray) -> np.ndarray:
        return self._cycle(0, np.ascontiguousarray(r, dtype=np.float64).ravel())
