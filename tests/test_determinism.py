"""The same input gives the same output, bit for bit (needed for restart comparisons)."""

import numpy as np

from snowmps.cases.tanks import dam_break
from snowmps.simulation import Simulation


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
