"""The Coulomb bed (``[snow] bed_friction = "coulomb"``, physics/bed.py): the friction law's
numbers, and blocks on a 2D chute that slide at g (sin(theta) - cos(theta) tan(delta)) or rest."""

import numpy as np
import pytest

from snowmps.cases.periodic import slope_layer
from snowmps.cases.slope import snow_block
from snowmps.physics.bed import (bed_load, bed_rows, friction_deceleration, friction_rate,
                                 slip_gap)
from snowmps.physics.rheology import Rheology
from snowmps.simulation import Simulation
from snowmps.stages import viscous
from snowmps.state import Kind

G = 9.81


def test_friction_law_numbers():
    # the load on the face: max(p, p_ob) plus the half layer under the particle's centre
    load = bed_load(np.array([50.0, 0.0]), np.array([20.0, 30.0]), np.array([9.0, 9.0]),
                    200.0, 0.01)
    assert load == pytest.approx([50.0 + 9.0, 30.0 + 9.0])
    # k u is tan(delta) sigma_b / (rho l0) against the motion above the regularising speed
    decel = friction_deceleration(np.array([100.0, 100.0]), 0.5, 200.0, 0.01)
    k = friction_rate(decel, np.array([2.0, 0.0]), 0.01, 1000.0)
    assert k[0] * 2.0 == pytest.approx(0.5 * 100.0 / (200.0 * 0.01))
    assert k[1] == pytest.approx(0.5 * 100.0 / (200.0 * 0.01 * 1e-5))  # u_reg = l0 / m
    gap = np.array([0.004, 0.012, np.inf])
    moving = np.array([True, True, False])
    assert bed_rows(moving, gap, 0.01).tolist() == [True, False, False]
    assert slip_gap(gap, moving).tolist() == [-np.inf, -np.inf, np.inf]


def test_bed_friction_is_a_named_choice():
    assert Rheology("bingham").bed_friction == "yield"
    with pytest.raises(ValueError, match=r"^bed_friction must be one of 'yield', 'coulomb'"):
        Rheology("bingham", bed_friction="sticky")
    assert Rheology("bingham", friction_angle_deg=24.0).tan_delta == pytest.approx(
        np.tan(np.radians(24.0)))
    assert Rheology("bingham", friction_angle_deg=24.0,
                    bed_friction_angle_deg=30.0).tan_delta == pytest.approx(np.tan(np.radians(30)))


def _block(walls, slope, delta, layers=3, end_time=0.35, l0=0.02, rheology=None, **options):
    """(centre-of-mass acceleration along the slope from 0.1 s, largest speed, t, x) of a block
    on a 2D chute; the rheology a Coulomb bed of bed friction angle ``delta`` unless given."""
    rh = rheology or Rheology("bingham", adhesive_force=0.0, friction_angle_deg=24.0,
                              normal_stress="overburden", bed_friction="coulomb",
                              bed_friction_angle_deg=delta)
    case = snow_block(dim=2, spacing=l0, slope_deg=slope, block_length=20 * l0,
                      block_height=layers * l0, width=4 * l0, chute_length=1.2, end_time=end_time,
                      rheology=rh, block_start=4 * l0, wall_model=walls, **options)
    rec = []

    def record(sim, info):
        snow = sim.state.kind == Kind.MOVING
        rec.append((sim.time, sim.state.position[snow, 0].mean(),
                    float(np.abs(sim.state.velocity[snow]).max())))

    sim = Simulation(case, None, progress=False, callbacks=[record], output_interval=end_time)
    sim.run()
    t, x, vmax = np.array(rec).T
    use = t >= 0.1
    return 2.0 * np.polyfit(t[use], x[use], 2)[0], vmax, t, x


@pytest.mark.parametrize("walls, tolerance", [("surface", 0.05), ("particles", 0.10)])
def test_frictionless_bed_lets_a_block_fall_freely(walls, tolerance):
    """delta = 0: no wall, viscous term or lattice holds the block back; g sin(theta)."""
    a = _block(walls, 34.0, 0.0)[0]
    assert a == pytest.approx(G * np.sin(np.radians(34.0)), rel=tolerance)


@pytest.mark.parametrize("walls", ["surface", "particles"])
def test_block_slides_at_the_coulomb_rate(walls):
    """delta = phi = 24 deg on 34 deg: the centre of mass at g (sin - cos tan delta)."""
    a = _block(walls, 34.0, None)[0]
    t, d = np.radians(34.0), np.radians(24.0)
    assert a == pytest.approx(G * (np.sin(t) - np.cos(t) * np.tan(d)), rel=0.12)


def test_single_layer_rests_below_the_bed_friction_angle():
    """One layer (all free surface: p = 0) on 20 deg with delta = 24 deg stays put."""
    _, vmax, t, x = _block("surface", 20.0, None, layers=1, end_time=0.5)
    assert vmax[-1] < 1e-3
    late = t >= 0.25  # after the release's settling: the centre of mass stands
    assert np.ptp(x[late]) < 1e-4


def test_normal_wall_forces_take_the_lattice_drag_off_particle_walls():
    """``wall_forces = "normal"``: the walls' part of grad p and of the stabilisation along
    the wall normal only. Measured: 0.95 g sin(theta) (the rest the no-slip viscous term),
    against 0.73 with the lattice's bumps ("lattice", the default)."""
    free_fall = G * np.sin(np.radians(34.0))
    water = Rheology("newtonian")  # no friction law: only the walls and viscosity hold it
    smooth = _block("particles", 34.0, None, rheology=water, wall_forces="normal")[0]
    rough = _block("particles", 34.0, None, rheology=water, wall_forces="lattice")[0]
    assert 0.92 * free_fall < smooth < 1.01 * free_fall
    assert rough < 0.85 * smooth


def _sheet_creep(walls, slope=16.0, layers=3, l0=0.01, end_time=0.3):
    """Mean speed along the slope (m/s) at the end of a run of the snow above the bed row of
    a sheet periodic along a 2D slope, on a Coulomb bed with delta = phi = 24 deg."""
    rh = Rheology("bingham", adhesive_force=0.0, friction_angle_deg=24.0,
                  normal_stress="overburden", bed_friction="coulomb")
    case = slope_layer(dim=2, spacing=l0, depth=layers * l0, slope_deg=slope, viscosity=0.012,
                       end_time=end_time, rheology=rh, wall_model=walls)
    sim = Simulation(case, None, progress=False, output_interval=end_time)
    sim.run()
    s = sim.state
    above = (s.kind == Kind.MOVING) & (s.position[:, 2] > l0)
    return float(s.velocity[above, 0].mean())


@pytest.mark.parametrize("walls", ["surface", "particles"])
def test_snow_above_a_stuck_bed_row_rests_with_it(walls, monkeypatch):
    """The stick passes (physics/bed.py, "Stick and slip"): on 16 deg the bed row sticks and
    the layers above rest on it (measured: 3e-5 m/s, the regularised law's creep). Without
    them the bed row, pulled along within the solve and stopped only after it, let the
    layers above slide over it at a steady 4 mm/s."""
    assert abs(_sheet_creep(walls)) < 3e-4
    monkeypatch.setattr(viscous, "STICK_PASSES", 0)
    assert _sheet_creep(walls) > 2e-3
