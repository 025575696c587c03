"""The constitutive law (Eqs. 20-22), the shear rate (Eq. 4 on u) and the viscous step."""

import numpy as np
import pytest
import scipy.sparse.linalg as spla

from snowmps.geometry import lattice_block
from snowmps.neighbors import build_neighbor_csr
from snowmps.operators import absent, as_period, as_volume, lattice_constants
from snowmps.physics.rheology import Rheology, shear_rate
from snowmps.physics.viscosity import assemble_viscous, predict_velocity

ETA = 0.012  # Pa s, the paper's plastic viscosity of the chute experiments


def test_bingham_limits():
    law = Rheology("bingham", adhesive_force=100.0, stress_growth=1000.0)
    p = np.zeros(4)
    gdot = np.array([0.0, 1e-9, 1.0, 50.0])
    eta = law.viscosity(gdot, p, ETA)
    # finite at rest: eta + m tau0
    assert eta[0] == pytest.approx(ETA + 1000.0 * 100.0, rel=1e-12)
    assert eta[1] == pytest.approx(ETA + 1000.0 * 100.0, rel=1e-5)
    # m gdot >> 1: the Bingham stress of Eq. 20
    assert law.stress(gdot[2:], p[2:], ETA) == pytest.approx(ETA * gdot[2:] + 100.0, rel=1e-12)
    stiff = Rheology("bingham", adhesive_force=100.0, stress_growth=1e9)
    g = np.array([1e-3, 0.1])
    assert stiff.stress(g, np.zeros(2), ETA) == pytest.approx(ETA * g + 100.0, rel=1e-9)
    # tau0 -> 0: Newtonian
    soft = Rheology("bingham", adhesive_force=1e-12)
    assert soft.viscosity(gdot, p, ETA) == pytest.approx(np.full(4, ETA), rel=1e-6)
    assert Rheology("bingham").is_newtonian
    assert not Rheology("bingham", friction_angle_deg=24.0).is_newtonian


def test_mohr_coulomb_critical_stress():
    law = Rheology("bingham", adhesive_force=50.0, friction_angle_deg=24.0, stress_growth=1e8)
    p = np.array([-300.0, 0.0, 1000.0])  # negative pressure does not lower tau0 below c
    tau = law.stress(np.ones(3), p, 0.0)
    assert tau == pytest.approx(50.0 + np.maximum(p, 0) * np.tan(np.radians(24.0)), rel=1e-9)


def test_bingham_dilatant_is_continuous_at_the_switch():
    law = Rheology("bingham_dilatant", adhesive_force=20.0, friction_angle_deg=24.0,
                   stress_growth=100.0, switching_shear_rate=10.0)
    p = np.full(2, 500.0)
    g = 10.0 * np.array([1.0 - 1e-12, 1.0 + 1e-12])
    tau = law.stress(g, p, ETA)
    assert tau[1] == pytest.approx(tau[0], rel=1e-9)
    assert law.viscosity(g, p, ETA)[1] == pytest.approx(law.viscosity(g, p, ETA)[0], rel=1e-9)
    # above the switch: tau = k gdot^2 (Eq. 21) with that k
    k = tau[0] / 10.0**2
    assert law.stress(np.array([30.0]), p[:1], ETA)[0] == pytest.approx(k * 900.0, rel=1e-12)
    given = Rheology("bingham_dilatant", switching_shear_rate=10.0, dilatant_coefficient=0.5)
    assert given.stress(np.array([20.0]), np.zeros(1), ETA)[0] == pytest.approx(0.5 * 400.0)
    # the Bingham-only law has no dilatant branch
    only = Rheology("bingham", adhesive_force=20.0, friction_angle_deg=24.0, stress_growth=100.0)
    assert only.stress(np.array([30.0]), p[:1], ETA)[0] < k * 900.0 / 5


@pytest.mark.parametrize("field, value", [
    ("name", "herschel"), ("adhesive_force", -1.0), ("friction_angle_deg", 95.0),
    ("stress_growth", 0.0), ("switching_shear_rate", -1.0), ("dilatant_coefficient", 0.0)])
def test_bad_parameters_name_the_field(field, value):
    with pytest.raises(ValueError, match=field if field != "name" else "rheology"):
        Rheology(**{field: value})


def _harmonic(pos):
    """midpoint, shear rate, pressure, law for the harmonic pair viscosity (law unused)."""
    return False, np.zeros(len(pos)), np.zeros(len(pos)), Rheology().law_parameters(1.0)


def _plain_walls(pos):
    """wall_depth, gap, beta_max, period, volume for zero-velocity walls, nothing periodic."""
    return np.zeros(len(pos)), np.full(len(pos), np.inf), 1.0, as_period(None), as_volume(None)


def _lattice(dim, n=9, spacing=0.1):
    pos = lattice_block([0, 0, 0], [n * spacing] * 3, spacing, dim)
    centre = np.argmin(((pos - pos.mean(axis=0)) ** 2).sum(axis=1))
    return pos, centre


@pytest.mark.parametrize("dim", [2, 3])
def test_shear_rate_of_linear_fields(dim):
    l0 = 0.1
    pos, c = _lattice(dim, spacing=l0)
    re = 2.1 * l0
    n0 = lattice_constants(l0, re, dim).n0
    ip, ix = build_neighbor_csr(pos, re)
    rows = np.ones(len(pos), bool)
    shear = np.zeros_like(pos)
    shear[:, 0] = 3.0 * pos[:, 2]  # simple shear u_x = G z: gdot = |G|
    g = shear_rate(pos, shear, ip, ix, rows, re, n0, dim, *_plain_walls(pos), absent(None, 3))
    assert g[c] == pytest.approx(3.0, rel=1e-10)
    # a general linear field u = G r: gdot = sqrt(2 D:D), D = (G + G^T) / 2
    grad = np.array([[0.5, -1.0, 2.0], [0.3, 0.2, 0.7], [-1.5, 0.4, -0.7]])
    if dim == 2:
        grad[1, :] = 0.0
        grad[:, 1] = 0.0
    u = pos @ grad.T
    d = 0.5 * (grad + grad.T)
    g = shear_rate(pos, u, ip, ix, rows, re, n0, dim, *_plain_walls(pos), absent(None, 3))
    assert g[c] == pytest.approx(np.sqrt(2.0 * (d * d).sum()), rel=1e-10)


def test_implicit_viscous_step_matches_explicit_for_small_dt_and_is_stable_for_large():
    """Backward Euler and forward Euler agree to O(dt^2); for dt far beyond the explicit
    limit the implicit step still damps a shear wave, the explicit one blows it up."""
    dim, l0 = 2, 0.01
    pos, _ = _lattice(dim, n=20, spacing=l0)
    lat = lattice_constants(l0, 3.1 * l0, dim)
    ip, ix = build_neighbor_csr(pos, 3.1 * l0)
    moving = np.ones(len(pos), bool)
    inner = (np.abs(pos[:, [0, 2]] - 0.1) < 0.05).all(axis=1)
    moving &= inner  # the outer ring is a fixed boundary with u = 0
    u = np.zeros_like(pos)
    u[:, 0] = np.where(moving, np.sin(2 * np.pi * pos[:, 2] / 0.2), 0.0)
    eta = np.where(moving, 10.0 * (1.0 + pos[:, 2]), 0.0)  # variable viscosity, Pa s
    rho, g = 1000.0, np.zeros(3)
    common = dict(rho=rho, gravity=g, re_lap=3.1 * l0, n0_lap=lat.n0, lam=lat.lam, dim=dim)
    limit = 0.1 * l0**2 * rho / eta.max()
    errors = []
    for dt in (limit / 10, limit / 20):
        a, rhs, rows = assemble_viscous(pos, u, ip, ix, moving, eta, dt=dt, **common)
        assert abs(a - a.T).max() < 1e-12 * abs(a).max()
        implicit = spla.spsolve(a.tocsc(), rhs[:, 0])
        explicit = predict_velocity(pos, u, ip, ix, moving, eta, rho, g, dt, 3.1 * l0,
                                    lat.n0, lat.lam, dim, *_harmonic(pos), *_plain_walls(pos))[rows, 0]
        errors.append(np.abs(implicit - explicit).max())
    assert errors[0] / errors[1] == pytest.approx(4.0, rel=0.1)  # O(dt^2)
    big = 1000 * limit
    a, rhs, rows = assemble_viscous(pos, u, ip, ix, moving, eta, dt=big, **common)
    implicit = spla.spsolve(a.tocsc(), rhs[:, 0])
    assert np.abs(implicit).max() < np.abs(u[rows, 0]).max()
    # the shortest wave (a checkerboard) with dt = 20 x the limit: explicit grows, implicit damps
    wave = u.copy()
    wave[:, 0] = np.where(moving, (-1.0) ** np.round(pos[:, 0] / l0 + pos[:, 2] / l0), 0.0)
    a, rhs, rows = assemble_viscous(pos, wave, ip, ix, moving, eta, dt=20 * limit, **common)
    assert np.abs(spla.spsolve(a.tocsc(), rhs[:, 0])).max() < 0.5
    explicit = predict_velocity(pos, wave, ip, ix, moving, eta, rho, g, 20 * limit, 3.1 * l0,
                                lat.n0, lat.lam, dim, *_harmonic(pos), *_plain_walls(pos))
    assert np.abs(explicit[rows, 0]).max() > 2.0


def test_cli_plots_the_constitutive_law(tmp_path):
    import csv

    from snowmps.cli import main

    out = tmp_path / "law.png"
    assert main(["plot", "rheology", "--pressure", "300", "--out", str(out)]) == 0
    assert out.stat().st_size > 10_000
    rows = list(csv.DictReader(open(tmp_path / "law.csv")))
    g = np.array([float(r["shear_rate_1_s"]) for r in rows])
    tau = np.array([float(r["stress_bingham_dilatant_Pa"]) for r in rows])
    tau0 = 100.0 + 300.0 * np.tan(np.radians(24.0))
    # yield stress plateau below the switch, k gdot^2 above it
    assert tau[(g > 1) & (g < 9)] == pytest.approx(tau0 + 0.012 * g[(g > 1) & (g < 9)], rel=1e-5)
    assert tau[-1] == pytest.approx(tau[np.argmin(abs(g - 10))] * (g[-1] / 10) ** 2, rel=1e-3)
    with pytest.raises(SystemExit) as bad:  # argparse: one-line usage error, exit status 2
        main(["plot", "rheology", "--friction-angle", "-3", "--out", str(out)])
    assert bad.value.code == 2
