"""The overburden floor of the Coulomb normal stress (physics/overburden.py, issue 22)."""

import numpy as np
import pytest

from snowmps.geometry import lattice_block
from snowmps.neighbors import build_neighbor_csr
from snowmps.physics.overburden import coulomb_normal_stress, overburden
from snowmps.physics.rheology import Rheology

L0, RHO = 0.01, 200.0


def _sheet(layers, theta_deg, spray=False):
    """A 2D sheet of ``layers`` on three layers of bed particles, gravity tilted by theta."""
    snow = lattice_block([0, 0, 0], [40 * L0, 0, layers * L0], L0, 2)
    bed = lattice_block([-4 * L0, 0, -3 * L0], [44 * L0, 0, 0], L0, 2)
    parts = [snow, bed]
    if spray:  # one particle 3 l0 above the middle of the top
        parts.append(np.array([[20.5 * L0, 0.0, (layers + 3.5) * L0]]))
    pos = np.ascontiguousarray(np.vstack(parts))
    moving = np.zeros(len(pos), bool)
    moving[:len(snow)] = True
    if spray:
        moving[-1] = True
    t = np.radians(theta_deg)
    g = np.array([9.81 * np.sin(t), 0.0, -9.81 * np.cos(t)])
    ip, ix = build_neighbor_csr(pos, 2.1 * L0)
    p = overburden(pos, ip, ix, moving, moving, L0, 2.1 * L0, None, g, RHO)[0]
    return pos, moving, p, 9.81 * np.cos(t)


@pytest.mark.parametrize("layers", [1, 2, 5])
def test_the_floor_is_the_weight_of_the_layers_above_along_the_bed_normal(layers):
    pos, moving, p, gn = _sheet(layers, 30.0)
    middle = moving & (np.abs(pos[:, 0] - 20.5 * L0) < 8 * L0)
    for k in range(layers):  # k-th layer from the top: (k + 1/2) l0 of snow above its centre
        row = middle & np.isclose(pos[:, 2], (layers - k - 0.5) * L0)
        assert row.any()
        np.testing.assert_allclose(p[row], RHO * gn * (k + 0.5) * L0, rtol=1e-12)
    assert (p[~moving] == 0.0).all()


def test_spray_above_the_sheet_does_not_load_it():
    pos, moving, p, gn = _sheet(2, 20.0, spray=True)
    top = moving & np.isclose(pos[:, 2], 1.5 * L0) & (np.abs(pos[:, 0] - 20.5 * L0) < 2 * L0)
    np.testing.assert_allclose(p[top], RHO * gn * 0.5 * L0, rtol=1e-12)
    # the lone particle: its own half layer, along the vertical (no bed or snow in reach)
    np.testing.assert_allclose(p[-1], RHO * 9.81 * 0.5 * L0, rtol=1e-12)


def test_the_normal_stress_is_the_pressure_unless_asked_otherwise():
    p = np.array([0.0, 5.0, 40.0])
    assert coulomb_normal_stress(None, p) is p
    floor = np.array([10.0, 10.0, 10.0])
    np.testing.assert_array_equal(coulomb_normal_stress((floor, None), p), [10.0, 10.0, 40.0])
    factor = np.array([0.5, 1.0, 1.0])
    np.testing.assert_array_equal(coulomb_normal_stress((floor, factor), p), [5.0, 10.0, 40.0])


def test_bed_friction_angle():
    r = Rheology("bingham", friction_angle_deg=24.0, bed_friction_angle_deg=20.0)
    assert r.bed_ratio == pytest.approx(np.tan(np.radians(20.0)) / np.tan(np.radians(24.0)))
    assert Rheology("bingham", friction_angle_deg=24.0).bed_ratio == 1.0
    with pytest.raises(ValueError, match="bed_friction_angle_deg"):
        Rheology("bingham", friction_angle_deg=0.0, bed_friction_angle_deg=20.0)
    with pytest.raises(ValueError, match="normal_stress"):
        Rheology("bingham", normal_stress="weight")
