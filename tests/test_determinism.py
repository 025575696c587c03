"""The same input gives the same output, bit for bit (needed for restart comparisons)."""

import numba
import numpy as np
import pytest
import scipy.sparse as sp

from snowmps.cases.tanks import dam_break
from snowmps.simulation import Simulation
from snowmps.solvers.linear import DOT_CHUNK, jacobi_cg_columns


def _final_state():
    # l0 = 0.01 m: about 1,200 unknowns, enough for pyamg to build a coarse level (below
    # max_coarse = 500 there is no hierarchy and nothing random)
    case = dam_break(dim=2, spacing=0.01, end_time=0.15, courant=0.2)  # 0.2: fewer steps
    Simulation(case, None, progress=False).run()
    s = case.state
    order = np.argsort(s.particle_id)
    return s.position[order], s.pressure[order]


def test_two_runs_are_bitwise_identical():
    np.random.seed(1)  # a caller's random state must not matter...
    p1, q1 = _final_state()
    np.random.seed(2)
    p2, q2 = _final_state()
    assert np.array_equal(p1, p2)
    assert np.array_equal(q1, q2)
    # ...and must not be changed by a run
    np.random.seed(3)
    expected = np.random.rand()
    np.random.seed(3)
    _final_state()
    assert np.random.rand() == expected


def test_viscous_cg_has_the_same_bits_on_one_thread_and_on_two():
    """The Jacobi CG of the viscous step sums its dot products in fixed chunks
    (solvers/linear._dot): a prange reduction split them by thread, and a run on one thread
    (each pytest-xdist worker's) differed from a run on two from slope-runout's second step."""
    if numba.config.NUMBA_NUM_THREADS < 2:
        pytest.skip("numba has one thread here: nothing to compare")
    m = 3 * DOT_CHUNK + 17  # several chunks and a short last one
    rng = np.random.default_rng(7)
    off = rng.uniform(-1.0, 0.0, m - 1)
    a = sp.diags([off, 2.5 + rng.uniform(size=m), off], [-1, 0, 1], format="csr")
    b = rng.normal(size=(3, m))
    x0 = np.zeros_like(b)
    threads = numba.get_num_threads()
    try:
        numba.set_num_threads(1)
        one = jacobi_cg_columns(a.indptr, a.indices, a.data, b, x0, 1e-10, 1000)
        numba.set_num_threads(2)
        two = jacobi_cg_columns(a.indptr, a.indices, a.data, b, x0, 1e-10, 1000)
    finally:
        numba.set_num_threads(threads)
    assert np.array_equal(one[0], two[0]) and np.array_equal(one[1], two[1])
    assert one[1].min() > 5  # it iterated
    np.testing.assert_allclose(a @ one[0][0], b[0], atol=1e-8 * np.linalg.norm(b[0]))
