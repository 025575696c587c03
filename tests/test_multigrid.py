"""The threaded V-cycle of amg-cg (solvers/multigrid.py) against pyamg's own cycle."""

import numba
import numpy as np
import pytest
import scipy.sparse as sp

from snowmps.cases.tanks import hydrostatic
from snowmps.solvers.linear import PressureSolver, _deterministic_hierarchy
from snowmps.solvers.multigrid import ThreadedVCycle, csr_matvec

from test_pressure import _system


@pytest.fixture(scope="module")
def ppe():
    """A 3D still-tank PPE, big enough (about 5,000 unknowns) for a two-level hierarchy."""
    (a, b, _rows, _), _ = _system(hydrostatic(dim=3, spacing=0.05, height=0.6, width=0.6))
    return a, b


def test_product_is_scipys_to_the_bit(ppe):
    a, b = ppe
    x = np.random.default_rng(0).normal(size=a.shape[0])
    out = np.empty_like(x)
    csr_matvec(a.indptr, a.indices, a.data, x, out)
    assert np.array_equal(out, a @ x)


def test_cycle_is_symmetric_positive_and_independent_of_the_thread_count(ppe):
    a, _ = ppe
    ml = _deterministic_hierarchy(a)
    assert len(ml.levels) >= 2  # a real coarse correction is exercised
    cycle = ThreadedVCycle(ml)
    rng = np.random.default_rng(1)
    u, v = rng.normal(size=(2, a.shape[0]))
    mu, mv = cycle(u), cycle(v)
    assert abs(u @ mv - v @ mu) < 1e-10 * abs(u @ mv)  # a valid CG preconditioner
    w = rng.normal(size=(20, a.shape[0]))
    assert all(x @ cycle(x) > 0 for x in w)  # positive on every probe
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("numba has one thread here: nothing to compare")
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = cycle(u)
        numba.set_num_threads(2)
        two = cycle(u)
    finally:
        numba.set_num_threads(threads)
    assert np.array_equal(one, two) and np.array_equal(one, mu)  # the same bits on any count


def test_threaded_cycle_converges_like_pyamgs(ppe):
    a, b = ppe
    exact = sp.linalg.spsolve(a.tocsc(), b)
    counts = {}
    for method in ("amg-cg", "pyamg-cg"):
        x, info = PressureSolver(method, rtol=1e-10).solve(a, b, np.zeros_like(b))
        assert info.converged
        np.testing.assert_allclose(x, exact, rtol=1e-7, atol=1e-7 * abs(exact).max())
        counts[method] = info.iterations
    # hybrid Gauss-Seidel (Jacobi across 64 blocks) smooths a little less than sequential
    assert counts["amg-cg"] <= counts["pyamg-cg"] + 2, counts


def test_one_level_hierarchy_is_a_direct_solve():
    """Below max_coarse pyamg builds no coarse level: the cycle is then the exact inverse."""
    (a, b, _rows, _), _ = _system(hydrostatic(dim=2, spacing=0.05))
    ml = _deterministic_hierarchy(a)
    assert len(ml.levels) == 1
    x, info = PressureSolver("amg-cg", rtol=1e-10).solve(a, b, np.zeros_like(b))
    assert info.iterations <= 1
    np.testing.assert_allclose(a @ x, b, atol=1e-9 * abs(b).max())


def test_list_radius_covers_every_kernel_radius():
    """A kernel radius beyond r_e,lap (here the shear rate's) widens the neighbour list instead
    of being cut off at it."""
    from snowmps.model import MPSModel
    from snowmps.physics.rheology import Rheology
    from snowmps.timestep import Workspace, step

    case = hydrostatic(dim=2, spacing=0.05, radius_shear_rate=3.5,
                       rheology=Rheology("bingham", adhesive_force=1.0))
    m = case.model
    assert m.neighbor_radius == pytest.approx(3.5 * m.spacing)
    w = Workspace(m)
    step(case.state, m, w, 1e-3)  # the shear rate asks for 3.5 l0: no error
    assert w.neighbors.cutoff == pytest.approx((3.5 + m.performance.skin) * m.spacing)
    assert w.neighbors.within(m.re_shear_rate)[1] is w.neighbors.indices
    assert MPSModel(dim=2, spacing=0.05).neighbor_radius == pytest.approx(3.1 * 0.05)


def test_fine_level_refresh(ppe):
    """Refreshing the finest level with the matrix the hierarchy was built on changes no bit;
    with another matrix of the same size (here the diagonal raised by 10 %) the cycle
    smooths with it, keeps the coarse levels, and stays symmetric positive definite; a matrix
    of another size is refused."""
    a, _ = ppe
    ml = _deterministic_hierarchy(a)
    cycle = ThreadedVCycle(ml)
    rng = np.random.default_rng(3)
    u, v = rng.normal(size=(2, a.shape[0]))
    before = cycle(u)
    cycle.refresh_fine(a.copy())
    assert np.array_equal(cycle(u), before)
    changed = (a + 0.1 * sp.diags(a.diagonal())).tocsr()
    cycle.refresh_fine(changed)
    after = cycle(u)
    assert not np.allclose(after, before)
    fresh = ThreadedVCycle(_deterministic_hierarchy(changed))  # another hierarchy entirely
    assert not np.array_equal(after, fresh(u))
    assert abs(u @ cycle(v) - v @ cycle(u)) < 1e-10 * abs(u @ cycle(v))
    assert all(x @ cycle(x) > 0 for x in rng.normal(size=(10, a.shape[0])))
    with pytest.raises(ValueError, match="does not match"):
        cycle.refresh_fine(a[:-1, :-1])


def test_spare_rows_in_a_step_give_the_plain_pressures():
    """One step with spare rows and the kept hierarchy against the same step (a copy of the
    state and workspace) without spare rows and with a fresh hierarchy: the same pressures to
    the solver tolerance; the spare rows' particles have p = 0 and are not free surface."""
    import copy

    from snowmps.cases.tanks import dam_break
    from snowmps.state import Kind
    from snowmps.timestep import Workspace, step

    case = dam_break(dim=2, spacing=0.01, solver_rtol=1e-12)
    m, s = case.model, case.state
    w = Workspace(m)
    for _ in range(30):
        step(s, m, w, 1e-3)
    plain_state, plain_work = s.copy(), copy.deepcopy(w)
    plain_work.walls.ppe_rows = lambda has_pressure, walls, nb, solver: has_pressure
    plain_work.solver.invalidate()
    info = step(s, m, w, 1e-3)
    plain = step(plain_state, m, plain_work, 1e-3)
    assert not info.solve.rebuilt and plain.solve.rebuilt
    assert info.solve.converged and plain.solve.converged
    spare = w.walls._ppe_rows & (s.kind == Kind.INNER_WALL) & (plain_state.pressure == 0)
    spare &= ~plain_state.free_surface
    assert spare.any()
    assert len(w.solver._hierarchy.levels[0].A.indptr) > (plain_state.pressure != 0).sum()
    np.testing.assert_allclose(s.pressure, plain_state.pressure, rtol=1e-9,
                               atol=1e-10 * abs(plain_state.pressure).max())
    assert np.all(s.pressure[spare] == 0) and not s.free_surface[spare].any()


def test_rows_stay_while_the_hierarchy_is_kept():
    """The PPE's row set (active walls plus spare rows) is kept between steps while amg-cg
    keeps its hierarchy, covers every pressure-carrying particle, and is chosen anew after
    the hierarchy is dropped."""
    from snowmps.cases.tanks import dam_break
    from snowmps.state import Kind
    from snowmps.timestep import Workspace, step

    case = dam_break(dim=2, spacing=0.01)
    m, s = case.model, case.state
    w = Workspace(m)
    step(s, m, w, 1e-3)
    first = w.walls._ppe_rows
    inner = s.kind == Kind.INNER_WALL
    assert first is not None and (first & inner).sum() < inner.sum()  # not all walls
    for _ in range(3):
        info = step(s, m, w, 1e-3)
        assert not info.solve.rebuilt
    assert w.walls._ppe_rows is first
    w.solver.invalidate()
    step(s, m, w, 1e-3)
    assert w.walls._ppe_rows is not first


def test_a_solve_reports_converged_when_its_true_residual_is_within_the_tolerance():
    """CG stops on its recursive residual, which can end just below rtol while the true
    residual is just above it; the solver restarts from there instead of reporting a failed
    solve. This 2D still-tank system at rtol 1e-13 is such a case (true residual 1.17e-13
    after the first CG run); runs stopped on it with messages like 'residual 1.00e-08'."""
    (a, b, _rows, _), _ = _system(hydrostatic(dim=2, spacing=0.02, height=0.5, width=0.5))
    x, info = PressureSolver("amg-cg", rtol=1e-13).solve(a, b, np.zeros_like(b))
    true = np.linalg.norm(b - a @ x) / np.linalg.norm(b)
    assert info.converged and info.residual <= 1e-13
    assert true == pytest.approx(info.residual, rel=1e-6)
