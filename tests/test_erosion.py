"""Erosion-deposition (Eq. 23): the transition kernel, mass accounting, fast validations."""

import numpy as np
import pytest

from snowmps.cases.periodic import covered_slope
from snowmps.cases.slope import slope_runout
from snowmps.geometry import lattice_block
from snowmps.neighbors import build_neighbor_csr
from snowmps.operators import absent, as_period
from snowmps.physics.erosion import ErosionDeposition, transitions
from snowmps.simulation import Simulation
from snowmps.state import Kind
from snowmps.validate import erosion_threshold

L0 = 0.01
TAN_PHI = np.tan(np.radians(24.0))


def _bed_with_particle(slope_deg, particle_kind, speed, mobilised=True, neighbour_speed=None,
                       pressure=50.0, cohesion=0.0, as_printed=False):
    """A fixed bed lattice (3 layers) with one particle of ``particle_kind`` resting on it,
    gravity tilted by ``slope_deg`` relative to the bed normal (bed frame)."""
    bed = lattice_block([0, 0, -3 * L0], [11 * L0, 0, 0], L0, 2)
    top = np.array([[5.5 * L0, 0.0, 0.5 * L0]])
    pos = [bed, top]
    kind = [np.full(len(bed), Kind.INNER_WALL, np.int8), np.array([particle_kind], np.int8)]
    if particle_kind == Kind.ERODIBLE:  # the snow above it
        pos.append(np.array([[5.5 * L0, 0.0, 1.5 * L0]]))
        kind.append(np.array([Kind.MOVING], np.int8))
    pos = np.vstack(pos)
    kind = np.concatenate(kind)
    vel = np.zeros_like(pos)
    vel[len(bed), 0] = speed
    if neighbour_speed is not None:
        vel[-1, 0] = neighbour_speed
    ip, ix = build_neighbor_csr(pos, 3.4 * L0)
    a = np.radians(slope_deg)
    down = np.array([np.sin(a), 0.0, -np.cos(a)])
    pressure = np.full(len(pos), pressure)
    mob = np.full(len(pos), mobilised)
    return transitions(pos, vel, kind, pressure, mob, ip, ix, down, 2.1 * L0, 1.5 * L0,
                       np.cos(np.radians(60.0)), cohesion, TAN_PHI, 0.5, 0.1, 9.81,
                       as_period(None), absent(None, dtype=bool), absent(None, 3),
                       as_printed), len(bed)


@pytest.mark.parametrize("slope, speed, mobilised, expected", [
    (0.0, 0.1, True, True),     # slow, at rest on a flat bed: deposits
    (20.0, 0.1, True, True),    # flatter than phi
    (35.0, 0.1, True, False),   # steeper than phi without cohesion: cannot rest there
    (0.0, 0.8, True, False),    # too fast (Eq. 23: v < 0.5 m/s)
    (0.0, 0.1, False, False),   # never flowed (slow at release)
])
def test_deposition_conditions(slope, speed, mobilised, expected):
    (deposit, erode), i = _bed_with_particle(slope, Kind.MOVING, speed, mobilised)
    assert deposit[i] == expected
    assert not erode.any()


@pytest.mark.parametrize("slope, flow_speed, expected", [
    (35.0, 1.0, True),    # flowing snow over a cover steeper than phi: entrained
    (20.0, 1.0, False),   # below the Mohr-Coulomb threshold
    (35.0, 0.01, False),  # snow creeping over it does not erode
])
def test_erosion_conditions(slope, flow_speed, expected):
    (deposit, erode), i = _bed_with_particle(slope, Kind.ERODIBLE, 0.0,
                                             neighbour_speed=flow_speed)
    assert erode[i] == expected


@pytest.mark.parametrize("kind, pressure, cohesion, speed, deposits, erodes", [
    # c = 0: p <= p tan(phi) only where p = 0, so only free-surface snow deposits ...
    (Kind.MOVING, 0.0, 0.0, 0.1, True, False),
    (Kind.MOVING, 50.0, 0.0, 0.1, False, False),
    # ... and every loaded erodible particle erodes, whatever the slope or the snow above it
    (Kind.ERODIBLE, 50.0, 0.0, 0.0, False, True),
    # c = 100 Pa: 50 Pa <= 100 + 50 tan(phi); slow snow deposits, unsupported and unflowed too
    (Kind.MOVING, 50.0, 100.0, 0.1, True, False),
    (Kind.MOVING, 50.0, 100.0, 0.8, False, False),   # too fast
    (Kind.ERODIBLE, 50.0, 100.0, 0.0, False, False),
    (Kind.ERODIBLE, 300.0, 100.0, 0.0, False, True),  # 300 (1 - tan 24 deg) = 166 > 100
])
def test_eq23_as_printed(kind, pressure, cohesion, speed, deposits, erodes):
    """rule = "paper": p against tau0 = c + p tan(phi) alone, on a flat bed and at 35 deg alike."""
    for slope in (0.0, 35.0):
        (deposit, erode), i = _bed_with_particle(slope, kind, speed, mobilised=False,
                                                 neighbour_speed=None if kind == Kind.MOVING
                                                 else 0.0, pressure=pressure,
                                                 cohesion=cohesion, as_printed=True)
        assert (deposit[i], erode[i]) == (deposits, erodes)


def test_erosion_rule_is_a_named_choice():
    assert ErosionDeposition().rule == "supported"
    with pytest.raises(ValueError, match=r"^rule must be one of 'paper', 'supported'"):
        ErosionDeposition(rule="printed")


def test_parameters_are_checked():
    with pytest.raises(ValueError, match="deposition_speed"):
        ErosionDeposition(deposition_speed=0.0)
    with pytest.raises(ValueError, match="contact_distance"):
        ErosionDeposition(contact_distance=5.0)


def test_erosion_threshold_static_against_flowing(tmp_path):
    # 0.4 s (measured: the flowing layer has entrained 72 cover particles by 0.3 s)
    static = covered_slope(slope_deg=20.0, end_time=0.4)
    flowing = covered_slope(slope_deg=35.0, viscosity=0.012, end_time=0.4)
    eroded = []
    for case in (static, flowing):
        s = Simulation(case, None, progress=False).run()
        eroded.append(s["mass_balance"]["entrained_particles"])
    assert eroded[0] == 0
    assert eroded[1] > 0


def test_erosion_threshold_cohesion_value():
    # h_c = c / (rho g cos(theta) (tan(theta) - tan(phi))) inverts _cohesion
    c = erosion_threshold._cohesion(0.04)
    t = np.radians(35.0)
    assert c / (200 * 9.81 * np.cos(t) * (np.tan(t) - TAN_PHI)) == pytest.approx(0.04)


def test_cli_runs_the_snow_case_and_rejects_3d(tmp_path, capsys):
    import json

    from snowmps.cli import main

    out = tmp_path / "run"
    assert main(["run", "slope-runout", "--spacing", "0.04", "--end-time", "0.05", "--quiet",
                 "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "finished"
    for name in ("propagation.png", "snapshots.png"):  # figures written at the end
        assert (out / "figures" / name).stat().st_size > 10_000
    rows = (out / "figures" / "propagation.csv").read_text().splitlines()
    assert rows[0] == "time_s,front_m,moving,erodible" and len(rows) == summary["steps"] + 1
    assert main(["plot", str(out)]) == 0
    assert main(["plot", str(tmp_path)]) == 2  # not a run folder
    assert summary["model"]["erosion"]["enabled"] is True
    assert summary["model"]["rheology"]["name"] == "bingham_dilatant"
    assert main(["run", "slope-runout", "--dim", "3", "--quiet", "--out", str(out)]) == 2
    assert "2D case" in capsys.readouterr().err


def test_cover_layers_on_a_profile_and_a_run_over_them():
    from snowmps.geometry import profile_cover_2d

    xs, zs = [-1.0, 0.0, 1.5], [np.tan(np.radians(35.0)), 0.0, 0.0]
    cover = profile_cover_2d(xs, zs, 0.01, 0.03, (0.1, 1.5))
    flat = cover[cover[:, 0] > 0.2]
    # three layers at l0/2, 3 l0/2, 5 l0/2 above the flat bed, spaced l0 along it
    assert np.allclose(np.unique(np.round(flat[:, 2], 6)), [0.005, 0.015, 0.025])
    assert len(cover) == 3 * 140
    # a block over a cover on the slope and runout: every particle accounted for
    case = slope_runout(spacing=0.02, cover_thickness=0.02, end_time=0.3)
    n_cover = case.state.count(Kind.ERODIBLE)
    assert n_cover > 0
    d = np.sqrt(((case.state.position[:, None, :] - case.state.position[None, :, :]) ** 2)
                .sum(axis=-1))
    np.fill_diagonal(d, np.inf)
    assert d.min() > 0.49 * 0.02  # no overlap between snow, cover and walls
    s = Simulation(case, None, progress=False).run()
    mb = s["mass_balance"]
    assert mb["initial_erodible"] == n_cover
    assert s["particles"]["moving"] + s["particles"]["erodible"] == n_cover + 50
