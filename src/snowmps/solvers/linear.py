"""Preconditioned conjugate-gradient solvers for the symmetric PPE (named plug-ins).

``amg-cg``
    scipy's CG preconditioned by one V-cycle of a pyamg smoothed-aggregation hierarchy
    (Vanek, Mandel & Brezina 1996); the cycle and the products A x run on all threads
    (:mod:`snowmps.solvers.multigrid`, hybrid symmetric Gauss-Seidel smoothing). Building the
    hierarchy costs several solves, so it is kept while the matrix keeps its size and the
    iteration count stays below
    ``rebuild_factor`` times the count right after the last build; any SPD preconditioner keeps
    CG exact, a stale one only converges more slowly. The hierarchy may be built on another,
    spectrally equivalent matrix (``solve(..., preconditioner_matrix=...)``): the step passes
    the same PPE assembled with a smaller Laplacian radius (``MPSModel.preconditioner_radius``),
    whose V-cycle is about 3.5 times cheaper for 1.5 times the iterations (docs/performance.md).
``pyamg-cg``
    The same, with pyamg's own single-threaded cycle (sequential symmetric Gauss-Seidel) and
    scipy's products: the reference ``amg-cg`` is measured against (docs/performance.md).
``jacobi-cg``
    A compiled CG with diagonal (Jacobi) preconditioning: cheap iterations, but their number
    grows with the domain size in particles.

Both stop when ||b - A x|| <= rtol ||b|| (``rtol`` relative to the right-hand side, so a
warm start from the previous pressure changes the cost, not the accuracy).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import partial

import numba as nb
import numpy as np
import scipy.sparse.linalg as spla

from .multigrid import ThreadedVCycle, csr_matvec

SOLVERS = ("amg-cg", "pyamg-cg", "jacobi-cg")


@dataclass
class SolveInfo:
    iterations: int
    residual: float  # ||b - A x|| / ||b||
    converged: bool
    setup_seconds: float
    solve_seconds: float
    rebuilt: bool


@nb.njit(parallel=True, cache=True)
def _diagonal(a_ptr, a_idx, a_val):
    m = a_ptr.shape[0] - 1
    d = np.ones(m)
    for r in nb.prange(m):
        for k in range(a_ptr[r], a_ptr[r + 1]):
            if a_idx[k] == r:
                d[r] = a_val[k]
    return d


@nb.njit(parallel=True, cache=True)
def _dot(a, b):
    s = 0.0
    for i in nb.prange(a.shape[0]):
        s += a[i] * b[i]
    return s


@nb.njit(cache=True)
def jacobi_cg(a_ptr, a_idx, a_val, b, x0, rtol, maxiter):
    """Jacobi-preconditioned CG (Saad 2003, Alg. 9.1). Returns (x, iterations, rel. residual)."""
    m = b.shape[0]
    x = x0.copy()
    bnorm = np.sqrt(_dot(b, b))
    if bnorm == 0.0:
        return np.zeros(m), 0, 0.0
    inv_d = 1.0 / _diagonal(a_ptr, a_idx, a_val)
    ax = np.empty(m)
    csr_matvec(a_ptr, a_idx, a_val, x, ax)
    r = b - ax
    z = r * inv_d
    p = z.copy()
    rz = _dot(r, z)
    rnorm = np.sqrt(_dot(r, r))
    it = 0
    q = np.empty(m)
    while rnorm > rtol * bnorm and it < maxiter:
        csr_matvec(a_ptr, a_idx, a_val, p, q)
        alpha = rz / _dot(p, q)
        rr = 0.0
        rz_new = 0.0
        for i in nb.prange(m):
            x[i] += alpha * p[i]
            r[i] -= alpha * q[i]
            z[i] = r[i] * inv_d[i]
            rr += r[i] * r[i]
            rz_new += r[i] * z[i]
        beta = rz_new / rz
        rz = rz_new
        for i in nb.prange(m):
            p[i] = z[i] + beta * p[i]
        rnorm = np.sqrt(rr)
        it += 1
    return x, it, rnorm / bnorm


def _deterministic_hierarchy(a):
    """pyamg smoothed-aggregation hierarchy that is the same in every run.

    pyamg estimates spectral radii (for the prolongation smoother) from a random start vector
    drawn from NumPy's global generator, so two identical runs got different preconditioners,
    different CG iterates within the tolerance, and diverging trajectories (measured: 2D dam
    break, 0.35 s, different final positions in every run). The global generator is seeded
    for the set-up only and restored afterwards, so the caller's random state is untouched.
    """
    import pyamg

    saved = np.random.get_state()
    np.random.seed(20120101)
    try:
        return pyamg.smoothed_aggregation_solver(
            a, symmetry="symmetric", strength="symmetric", max_coarse=500,
            presmoother=("gauss_seidel", {"sweep": "symmetric"}),
            postsmoother=("gauss_seidel", {"sweep": "symmetric"}))
    finally:
        np.random.set_state(saved)


def _product(a, x):
    """A x on all threads (scipy's CSR product runs on one)."""
    out = np.empty(a.shape[0])
    csr_matvec(a.indptr, a.indices, a.data, np.ascontiguousarray(x, dtype=np.float64).ravel(),
               out)
    return out


class PressureSolver:
    """Solves A p = b for one named method, keeping what can be reused between steps."""

    def __init__(self, method: str = "amg-cg", rtol: float = 1e-8, maxiter: int = 2000,
                 rebuild_factor: float = 2.0):
        if method not in SOLVERS:
            raise ValueError(f"unknown pressure solver {method!r}; valid: {', '.join(SOLVERS)}")
        self.method = method
        self.rtol = rtol
        self.maxiter = maxiter
        self.rebuild_factor = rebuild_factor
        self._refresh_due = False
        self._hierarchy = None
        self._cycle = None  # amg-cg: the threaded cycle on the hierarchy
        self._fresh_iterations = None
        self.setups = 0

    @property
    def has_preconditioner(self) -> bool:
        """An AMG hierarchy is kept for the next solve (never for jacobi-cg)."""
        return self._hierarchy is not None

    def invalidate(self) -> None:
        """Forget the preconditioner (particles were reordered or removed)."""
        self._hierarchy = None
        self._cycle = None
        self._refresh_due = False

    def solve(self, a, b, x0, preconditioner_matrix=None) -> tuple[np.ndarray, SolveInfo]:
        """Solve A x = b from x0. ``preconditioner_matrix``: a callable giving the SPD matrix
        (same size as A) to build the AMG hierarchy on, called only when one is built;
        None = A itself."""
        if self.method == "jacobi-cg":
            t0 = time.perf_counter()
            # contiguous b and x0: one compiled version (a column of a (m, 3) right-hand
            # side is a strided view)
            x, it, res = jacobi_cg(a.indptr, a.indices, a.data, np.ascontiguousarray(b),
                                   np.ascontiguousarray(x0), self.rtol, self.maxiter)
            return x, SolveInfo(it, res, res <= self.rtol, 0.0, time.perf_counter() - t0, False)
        return self._solve_amg(a, b, x0, preconditioner_matrix)

    def _solve_amg(self, a, b, x0, preconditioner_matrix=None):
        setup = 0.0
        rebuilt = False
        if self._hierarchy is None or self._hierarchy.levels[0].A.shape != a.shape:
            t0 = time.perf_counter()
            base = a if preconditioner_matrix is None else preconditioner_matrix()
            if base.shape != a.shape:
                raise ValueError(f"preconditioner matrix {base.shape} does not match the "
                                 f"system {a.shape}")
            self._hierarchy = _deterministic_hierarchy(base)
            if self.method == "amg-cg":
                self._cycle = ThreadedVCycle(self._hierarchy)
            setup = time.perf_counter() - t0
            rebuilt = True
            self.setups += 1
        elif self._refresh_due:
            t0 = time.perf_counter()
            self._cycle.refresh_fine(a if preconditioner_matrix is None
                                     else preconditioner_matrix())
            setup = time.perf_counter() - t0
        x, it, res, t_solve = self._pcg(a, b, x0)
        if rebuilt:
            self._fresh_iterations = max(it, 1)
        elif it > self.rebuild_factor * self._fresh_iterations + 2 or res > self.rtol:
            self.invalidate()  # stale: rebuild for the next step
        # the particles moved on: smooth with the current matrix once CG starts to need more
        self._refresh_due = (self._cycle is not None and bool(self._cycle.levels)
                             and it > self._fresh_iterations + 1)
        return x, SolveInfo(it, res, res <= self.rtol, setup, t_solve, rebuilt)

    def _pcg(self, a, b, x0):
        t0 = time.perf_counter()
        bnorm = float(np.linalg.norm(b))
        if bnorm == 0.0:
            return np.zeros_like(b), 0, 0.0, time.perf_counter() - t0
        count = [0]

        def _count(_xk):
            count[0] += 1

        product = partial(_product, a)
        if self.method == "pyamg-cg":
            op, m = a, self._hierarchy.aspreconditioner(cycle="V")
        else:
            op = spla.LinearOperator(a.shape, matvec=product, dtype=np.float64)
            m = spla.LinearOperator(a.shape, matvec=self._cycle, dtype=np.float64)
        x = x0
        for _restart in range(3):
            x, _info = spla.cg(op, b, x0=x, rtol=self.rtol, atol=0.0,
                               maxiter=self.maxiter - count[0], M=m, callback=_count)
            res = float(np.linalg.norm(b - product(x))) / bnorm  # the same bits as a @ x
            # CG stops on its recursive residual, which can sit just below the tolerance
            # while the true one is just above it (measured: 1.00e-8 against rtol 1e-8):
            # restart from x rather than report a converged solve as failed
            if res <= self.rtol or count[0] >= self.maxiter:
                break
        return x, count[0], res, time.perf_counter() - t0
