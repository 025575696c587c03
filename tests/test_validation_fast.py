"""Fast versions of the engine validations (coarse resolution, short runs).

The full versions are `snowmps validate hydrostatic-2d|hydrostatic-3d|dam-break-2d|dam-break-3d`;
here the same code runs at a resolution that fits CI, with tolerances measured at that
resolution (stated per test) — each is a regression bound, not the physics criterion.
"""

import json

import numpy as np
import pytest

from snowmps.validate import dam_break, hydrostatic


def test_hydrostatic_2d_coarse(tmp_path):
    # 20 layers, 1 s. Measured: floor 1.9 %, profile 0.6 %, no rise.
    r = hydrostatic.run(2, tmp_path, spacing=0.025, end_time=1.0, progress=False)
    e = r.errors
    assert e["leaked_particles"] == 0
    assert e["floor_pressure_rel_error"] < 0.03
    assert e["profile_rms_rel_error"] < 0.03
    assert e["max_rise_l0"] < 0.5
    assert (tmp_path / "hydrostatic-2d.png").stat().st_size > 10_000
    assert json.loads((tmp_path / "result.json").read_text())["name"] == "hydrostatic-2d"


def test_the_pressure_datum_of_each_gradient_and_surface_condition(tmp_path):
    """docs/validation.md, "Gradient correction". Plain Eq. 4 holds the top row by half its
    weight, and the row below is compressed until its pressure makes up the rest: 1.44
    rho g l0 at the second layer. With the corrected gradient and p = 0 at the top row the
    layers sit at 1.04, 2.03, 3.04 rho g l0 (the datum at the top row's centres, every
    pressure rho g l0/2 low). With the `half-layer` surface pressure (the water defaults)
    the top row carries rho g l0/2 and the layers sit at 1.53, 2.52, 3.53: hydrostatic from
    the surface of the particle volumes, l0/2 above the top row."""
    rho_g_l0 = 1000.0 * 9.81 * 0.025
    layers = {}
    variants = {"plain": dict(pressure_gradient="plain", surface_pressure="zero"),
                "corrected": dict(pressure_gradient="corrected", surface_pressure="zero"),
                "water defaults": {}}
    for name, options in variants.items():
        out = tmp_path / name
        # 0.5 s: the layers' pressures are those of 1 s to 0.003 rho g l0 (measured)
        r = hydrostatic.run(2, out, spacing=0.025, end_time=0.5, progress=False, **options)
        assert r.errors["leaked_particles"] == 0 and r.errors["max_rise_l0"] < 0.1
        profile = np.loadtxt(out / "profile.csv", delimiter=",", skiprows=1)
        layers[name] = profile[::-1, 1][:4] / rho_g_l0
    np.testing.assert_allclose(layers["water defaults"], [0.5, 1.5, 2.5, 3.5], atol=0.05)
    np.testing.assert_allclose(layers["corrected"], [0.0, 1.0, 2.0, 3.0], atol=0.06)
    assert layers["plain"][1] == pytest.approx(1.44, abs=0.06)


def test_hydrostatic_3d_coarse(tmp_path):
    # 10 layers of water, 0.3 s, the water scheme. Measured (2026-12-22): floor pressure
    # 12.4 % low, profile 4.5 % RMS, oscillation amplitude 3.0 %, rise 0.013 l0, no leak (at
    # 0.5 s: 13.5 %, 5.1 %, 2.7 %, 0.013 l0). The floor error falls steeply with resolution
    # (8.7 % at 12.5 layers, 0.60 % at the standard 20; in 2D 6.7, 2.0 and 0.48 % at 10, 20
    # and 50 layers), so the 2 % criterion is not met at this size; the bounds guard against
    # regressions.
    r = hydrostatic.run(3, tmp_path, spacing=0.05, end_time=0.3, progress=False)
    e = r.errors
    assert e["leaked_particles"] == 0
    assert e["floor_pressure_rel_error"] < 0.16
    assert e["profile_rms_rel_error"] < 0.07
    assert e["floor_pressure_oscillation_rel_amplitude"] < 0.05
    assert e["max_rise_l0"] < 0.1


def test_dam_break_3d_coarse(tmp_path):
    # a/l0 = 5 (250 fluid, 5,138 particles) at Courant 0.1, to past the far wall. Measured
    # (2026-12-22): max front error 24.8 % (mean of the sections; leading particle 23.4 %;
    # 28.6 % at Courant 0.05, 36.7 % at 0.025; 26.9 % at a/8, 9.50 % at a/20, 9.17 % at the
    # standard a/30 and 0.025), count conserved. It must fail: the front is off, and the
    # issue's 3D criterion asks for at least 50,000 particles.
    r = dam_break.run(3, tmp_path, spacing=0.04, progress=False, courant=0.1)
    e = r.errors
    assert e["fluid_particles_final"] == e["fluid_particles"] == 250
    assert e["compared_points"] == 4
    assert e["max_front_rel_error"] < 0.32
    assert e["leading_particle_max_rel_error"] < 0.32
    assert e["particles"] == 5138 and r.criteria["particles"] == ">= 50000"
    assert not r.passed
    front = np.loadtxt(tmp_path / "front.csv", delimiter=",", skiprows=1)
    assert np.all(front[:, 2] >= front[:, 1] - 1e-9)  # the width's leading particle leads


def test_dam_break_2d_coarse(tmp_path):
    # a/l0 = 20 (800 fluid particles) at Courant 0.1, a quarter of the validation's steps
    # (707 instead of 2,411). Measured (docs/validation.md, "Accuracy at the defaults"):
    # 12.77 % max front error (10.48 % at Courant 0.025, 8.54 % at the standard a/40 and
    # 0.025); particle count conserved. The bound catches a broken water scheme, which runs
    # 20-30 % off (a/40 with the Koshizuka-Oka source: 20 %).
    r = dam_break.run(2, tmp_path, spacing=0.01, progress=False, courant=0.1)
    e = r.errors
    assert e["fluid_particles_final"] == e["fluid_particles"]
    assert e["compared_points"] >= 4
    assert e["max_front_rel_error"] < 0.15
    assert (tmp_path / "comparison.csv").exists()


def _sheet(fronts, spacing=0.01):
    """Moving particles in sections across y, section k reaching x = fronts[k] (a row of
    particles l0 apart behind each front), plus one spray particle far ahead."""
    from snowmps.state import Kind, ParticleState

    pts = [[x, (k + 0.5) * spacing, 0.005] for k, f in enumerate(fronts)
           for x in np.arange(f, f - 5 * spacing, -spacing)]
    pts.append([1.0, 0.5 * spacing, 0.05])
    pos = np.array(pts)
    state = ParticleState.from_positions(pos, np.full(len(pos), Kind.MOVING, np.int8))
    body = np.ones(len(pos), bool)
    body[-1] = False  # the spray particle is not body
    return state, body


def test_plane_front_is_the_mean_of_the_sections_leading_edges():
    from snowmps.diagnostics import front_position, plane_front, section_fronts

    x, y = np.array([1.0, 0, 0]), np.array([0, 1.0, 0])
    fronts = [0.30, 0.33, 0.31, 0.36, 0.32]
    state, body = _sheet(fronts)
    assert section_fronts(state, x, y, 0.01, 0.1, body) == pytest.approx(np.array(fronts) - 0.1)
    assert plane_front(state, x, y, 0.01, 0.0, body) == pytest.approx(np.mean(fronts))
    # the leading particle of the width is the largest section's, and spray is left out
    assert front_position(state, x, 0.0, body) == pytest.approx(0.36)
    assert front_position(state, x, 0.0) == pytest.approx(1.0)
    # 2D: one section, where both measures agree
    state.position[:, 1] = 0.0
    assert plane_front(state, x, y, 0.01, 0.0, body) == pytest.approx(0.36)
    assert np.isnan(plane_front(state, x, y, 0.01, 0.0, np.zeros(len(body), bool)))
