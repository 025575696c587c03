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


def add_solves(a: SolveInfo, b: SolveInfo) -> SolveInfo:
    """Two solves as one: iterations and seconds summed, the larger residual kept."""
    return SolveInfo(a.iterations + b.iterations, max(a.residual, b.residual),
                     a.converged and b.converged, a.setup_seconds + b.setup_seconds,
                     a.solve_seconds + b.solve_seconds, a.rebuilt or b.rebuilt)


@nb.njit(parallel=True, cache=True)
def _diagonal(a_ptr, a_idx, a_val):
    m = a_ptr.shape[0] - 1
    d = np.ones(m)
    for r in nb.prange(m):
        for k in range(a_ptr[r], a_ptr[r + 1]):
            if a_idx[k] == r:
                d[r] = a_val[k]
    return d


DOT_CHUNK = 4096  # entries per partial sum of _dot: fixed, so the bits do not follow the threads


@nb.njit(parallel=True, cache=True)
def _dot(a, b):
    """a . b summed in chunks of DOT_CHUNK entries, then the chunks' sums in order: the same
    bits whatever the number of threads (a prange reduction splits the sum by thread, and a
    run on one thread then differed from one on two: the viscous CG's step length, then the
    whole flow; measured on slope-runout from its second step)."""
    n = a.shape[0]
    chunks = (n + DOT_CHUNK - 1) // DOT_CHUNK
    partial = np.zeros(chunks)
    for c in nb.prange(chunks):
        s = 0.0
        for i in range(c * DOT_CHUNK, min(n, (c + 1) * DOT_CHUNK)):
            s += a[i] * b[i]
        partial[c] = s
    total = 0.0
    for c in range(chunks):
        total += partial[c]
    return total


@nb.njit(parallel=True, cache=True)
def _matvec_columns(ptr, idx, val, x, out):
    """out[j] = A x[j] for the k <= 3 rows of x (k, m) in one pass over A: each row's sum runs
    in its stored order, so every column has the bits of csr_matvec."""
    k = x.shape[0]
    for r in nb.prange(ptr.shape[0] - 1):
        s0 = s1 = s2 = 0.0
        for q in range(nb.uint64(ptr[r]), nb.uint64(ptr[r + 1])):
            v = val[q]
            c = nb.uint64(idx[q])
            s0 += v * x[0, c]
            if k > 1:
                s1 += v * x[1, c]
            if k > 2:
                s2 += v * x[2, c]
        out[0, r] = s0
        if k > 1:
            out[1, r] = s1
        if k > 2:
            out[2, r] = s2


@nb.njit(cache=True)
def jacobi_cg_columns(a_ptr, a_idx, a_val, b, x0, rtol, maxiter):
    """Jacobi-preconditioned CG (Saad 2003, Alg. 9.1) on up to three right-hand sides b (k, m)
    with one matrix (the velocity components of the viscous step): each iteration passes over
    A once for every column still iterating, which is what the solve's time is spent on. Each
    column runs its own CG (its own scalars, its own stop), in the order one column alone
    would, so a column gets the same bits as solved alone (k = 1: PressureSolver.solve).
    Returns (x (k, m), iterations (k,), relative residuals (k,))."""
    k, m = b.shape
    x = x0.copy()
    inv_d = 1.0 / _diagonal(a_ptr, a_idx, a_val)
    r = np.empty((k, m))
    z = np.empty((k, m))
    p = np.empty((k, m))
    q = np.empty((k, m))
    bnorm = np.zeros(k)
    rz = np.zeros(k)
    rnorm = np.zeros(k)
    iterations = np.zeros(k, dtype=np.int64)
    active = np.zeros(k, dtype=np.bool_)
    _matvec_columns(a_ptr, a_idx, a_val, x, q)
    for j in range(k):
        bnorm[j] = np.sqrt(_dot(b[j], b[j]))
        if bnorm[j] == 0.0:
            x[j] = 0.0
            continue
        r[j] = b[j] - q[j]
        z[j] = r[j] * inv_d
        p[j] = z[j]
        rz[j] = _dot(r[j], z[j])
        rnorm[j] = np.sqrt(_dot(r[j], r[j]))
        active[j] = rnorm[j] > rtol * bnorm[j] and maxiter > 0
    while active.any():
        _matvec_columns(a_ptr, a_idx, a_val, p, q)
        for j in range(k):
            if not active[j]:
                continue
            alpha = rz[j] / _dot(p[j], q[j])
            rr = 0.0
            rz_new = 0.0
            for i in range(m):
                x[j, i] += alpha * p[j, i]
                r[j, i] -= alpha * q[j, i]
                z[j, i] = r[j, i] * inv_d[i]
                rr += r[j, i] * r[j, i]
                rz_new += r[j, i] * z[j, i]
            beta = rz_new / rz[j]
            rz[j] = rz_new
            for i in range(m):
                p[j, i] = z[j, i] + beta * p[j, i]
            rnorm[j] = np.sqrt(rr)
            iterations[j] += 1
            active[j] = rnorm[j] > rtol * bnorm[j] and iterations[j] < maxiter
    residual = np.zeros(k)
    for j in range(k):
        if bnorm[j] > 0.0:
            residual[j] = rnorm[j] / bnorm[j]
    return x, iterations, residual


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
            x, its, res = jacobi_cg_columns(a.indptr, a.indices, a.data,
                                            np.ascontiguousarray(b, dtype=np.float64)[None],
                                            np.ascontiguousarray(x0, dtype=np.float64)[None],
                                            self.rtol, self.maxiter)
            return x[0], SolveInfo(int(its[0]), float(res[0]), bool(res[0] <= self.rtol), 0.0,
                                   time.perf_counter() - t0, False)
        return self._solve_amg(a, b, x0, preconditioner_matrix)

    def solve_columns(self, a, b, x0) -> tuple[np.ndarray, SolveInfo]:
        """Solve A x_j = b_j for the up to three columns of b (m, k) from x0 (m, k): with
        jacobi-cg all at once (jacobi_cg_columns: the same bits as one column at a time, in
        about the time of one); otherwise column after column. The SolveInfo sums the
        iterations and seconds over the columns and keeps the largest residual."""
        if self.method != "jacobi-cg":
            total = SolveInfo(0, 0.0, True, 0.0, 0.0, False)
            x = np.empty_like(b, dtype=np.float64)
            for j in range(b.shape[1]):
                x[:, j], info = self.solve(a, b[:, j], x0[:, j])
                total = add_solves(total, info)
            return x, total
        t0 = time.perf_counter()
        x, its, res = jacobi_cg_columns(a.indptr, a.indices, a.data,
                                        np.ascontiguousarray(b.T, dtype=np.float64),
                                        np.ascontiguousarray(x0.T, dtype=np.float64),
                                        self.rtol, self.maxiter)
        worst = float(res.max(initial=0.0))
        return x.T, SolveInfo(int(its.sum()), worst, worst <= self.rtol, 0.0,
                              time.perf_counter() - t0, False)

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
