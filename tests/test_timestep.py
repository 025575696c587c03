"""Time-step control (Courant, gravity and viscous limits) and the end-of-run split."""

import numpy as np
import pytest

from snowmps.model import MPSModel
from snowmps.simulation import _step_to_end


def test_stable_dt_limits():
    m = MPSModel(dim=2, spacing=0.01, kinematic_viscosity=1e-6, max_dt=0.01)
    g_limit = 0.03 * np.sqrt(0.01 / 9.81)
    assert m.stable_dt(0.0) == pytest.approx(g_limit)
    assert m.stable_dt(10.0) == pytest.approx(0.2 * 0.01 / 10.0)
    viscous = MPSModel(dim=2, spacing=0.01, kinematic_viscosity=1.0, viscous_scheme="explicit")
    assert viscous.stable_dt(0.0) == pytest.approx(0.1 * 0.01**2 / 1.0)
    # eta' = 2000 Pa s (a Bingham plug) with rho = 1000: nu' = 2 m^2/s
    assert viscous.stable_dt(0.0, 2000.0) == pytest.approx(0.1 * 0.01**2 / 2.0)
    # "auto" and "implicit" leave dt to the Courant and gravity limits
    for scheme in ("auto", "implicit"):
        m = MPSModel(dim=2, spacing=0.01, kinematic_viscosity=1.0, viscous_scheme=scheme)
        assert m.stable_dt(0.0, 2000.0) == pytest.approx(g_limit)
    capped = MPSModel(dim=2, spacing=2.0, max_dt=0.01)
    assert capped.stable_dt(0.0) == 0.01


def test_run_ends_without_a_sliver_step():
    assert _step_to_end(0.1, 0.05) == 0.05
    # 0.1 s left with dt 0.03 -> four equal steps of 0.025 s, not 3 x 0.03 + 0.01
    assert _step_to_end(0.03, 0.1) == pytest.approx(0.025)
    assert _step_to_end(0.03, 0.09) == pytest.approx(0.03)


def test_model_rejects_bad_options():
    with pytest.raises(ValueError, match="dim"):
        MPSModel(dim=4, spacing=0.01)
    with pytest.raises(ValueError, match="source_term"):
        MPSModel(dim=2, spacing=0.01, source_term="nope")
    with pytest.raises(ValueError, match="spacing"):
        MPSModel(dim=2, spacing=-1.0)


def test_near_list_changes_no_bit_of_a_step(monkeypatch):
    """The r_e kernels loop over the near list; with the full list instead every number of
    20 steps of a 3D dam break (collisions, surface, PPE, correction) is the same."""
    from snowmps.cases.tanks import dam_break
    from snowmps.neighbors import NeighborList
    from snowmps.timestep import Workspace, step

    def run():
        case = dam_break(dim=3, spacing=0.04)
        m, s = case.model, case.state
        w = Workspace(m)
        for _ in range(20):
            step(s, m, w, 2e-3)
        return s.position.copy(), s.pressure.copy()

    near = run()
    monkeypatch.setattr(NeighborList, "within", lambda self, radius: (self.indptr, self.indices))
    full = run()
    assert np.array_equal(near[0], full[0]) and np.array_equal(near[1], full[1])
    assert np.abs(near[1]).max() > 0
