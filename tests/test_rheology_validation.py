"""Fast versions of the rheology validations and the Newtonian limit of the snow laws.

Full versions: `snowmps validate bingham-poiseuille | coulomb-slope` (docs/validation.md).
"""

import numpy as np
import pytest

from snowmps.cases.tanks import dam_break
from snowmps.physics.rheology import Rheology
from snowmps.simulation import Simulation
from snowmps.validate import bingham_poiseuille, coulomb_slope


def test_coulomb_slope_coarse(tmp_path):
    # the four cases of the validation at half its resolution (5 layers instead of 10; the
    # standard itself, `snowmps validate coulomb-slope`, passes with 0.08 % and 0.04 % of the
    # flowing speed at rest and 5.1 % and 5.9 % velocity errors, docs/validation.md). The two
    # flowing cases run the standard 1 s (at 0.6 s they are not yet steady: 2.2 % and 14.4 %);
    # the two resting ones 0.5 s, where a layer that slips would already move at a good part
    # of the reference speed. Measured: at rest 2.86 % (c = 0 below phi; 1.50 % at 1 s, 4.6 %
    # at 0.3 s: it is still settling) and 0.05 % (c > 0, h < h_c) of the flowing speed;
    # surface velocity errors 16.9 % (c = 0) and 3.4 % (c > 0).
    e = coulomb_slope.run(2, tmp_path / "rest", spacing=0.01, end_time=0.5, progress=False,
                          cases=["c0-below-phi", "c-thinner-than-hc"]).errors
    assert e["c0_below_phi_max_layer_speed_over_reference"] < 0.04
    assert e["c_thinner_than_hc_max_layer_speed_over_reference"] < 0.002
    e = coulomb_slope.run(2, tmp_path / "flow", spacing=0.01, progress=False,
                          cases=["c0-above-phi", "c-thicker-than-hc"]).errors
    assert e["c0_above_phi_surface_velocity_rel_error"] < 0.20
    assert e["c_thicker_than_hc_surface_velocity_rel_error"] < 0.06
    # the Bingham branch applies: shear rates below the switching shear rate
    assert e["c0_above_phi_max_shear_rate_1_s"] < Rheology().switching_shear_rate
    assert (tmp_path / "flow" / "coulomb-slope.png").stat().st_size > 10_000


def test_bingham_poiseuille_standard_resolution(tmp_path):
    # H = 10 l0, 1 s (steady after ~0.3 s), the yield stress as a particle stress (the
    # validation's standard). Measured at 1.5 s: L2 1.7 %, plug half-width 0.45 l0 narrow.
    r = bingham_poiseuille.run(2, tmp_path, end_time=1.0, refine=False, progress=False)
    e = r.errors
    assert r.extra["viscous_form"] == "stress"
    assert e["velocity_l2_rel_error"] < 0.05
    assert e["plug_half_width_error_l0"] < 1.0
    assert r.passed


def test_pairwise_yield_viscosity_smears_the_plug_edge(tmp_path):
    # The same channel with all of eta' on the pairs: the shear runs ~2.3 l0 into the plug
    # (docs/validation.md); the particle stress is what makes the plug edge sharp.
    r = bingham_poiseuille.run(2, tmp_path, end_time=0.6, refine=False, progress=False,
                               viscous_form="pairwise")
    assert r.extra["viscous_form"] == "pairwise"
    assert r.errors["plug_half_width_error_l0"] > 1.8


def test_bingham_analytic_profile():
    z = np.linspace(0, 0.1, 11)
    u = bingham_poiseuille.analytic_velocity(z, 0.05, 400.0, 10.0, 2.0)
    assert u[0] == pytest.approx(0.0, abs=1e-15) and u[-1] == pytest.approx(0.0, abs=1e-15)
    assert u[5] == pytest.approx(400.0 / 4.0 * 0.025**2)  # plug speed f (H - z0)^2 / (2 eta)
    assert np.allclose(u[3:8], u[5])  # the plug |z - H| <= z0 = 0.025 m moves rigidly


def _front_after(steps, **options):
    # at the engine's Courant 0.2 (the case's own default is 0.025): 150 steps reach the surge
    case = dam_break(dim=2, spacing=0.02, **{"courant": 0.2, **options})
    sim = Simulation(case, None, progress=False, end_time=10.0)
    done = []

    def stop(s, info):
        if s.steps >= steps:
            done.append(s.front())
            raise StopIteration

    sim.callbacks.append(stop)
    with pytest.raises(StopIteration):
        sim.run()
    return done[0], sim.state


def test_newtonian_limit_of_the_bingham_laws():
    front, state = _front_after(150)
    # Bingham with c = 0 and phi = 0 is Newtonian: the same run, bit for bit
    front_b, state_b = _front_after(150, rheology=Rheology("bingham"))
    assert np.array_equal(state.position, state_b.position)
    # a vanishing yield stress through the full non-Newtonian path (shear rate, eta', midpoint
    # pair viscosity): the same front within 1 %
    front_c, _ = _front_after(150, rheology=Rheology("bingham", adhesive_force=1e-6))
    assert front_c == pytest.approx(front, rel=0.01)


def test_implicit_viscous_path_matches_explicit_on_a_dam_break():
    # water forced through the implicit solve (after the projection) against Eq. 10
    front, _ = _front_after(150)
    front_i, _ = _front_after(150, viscous_scheme="implicit")
    assert front_i == pytest.approx(front, rel=0.02)
