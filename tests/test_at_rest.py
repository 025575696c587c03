"""Runs that end at rest ([output] stop_at_rest_s; checks.AtRest)."""

import json
import tomllib
from types import SimpleNamespace

import numpy as np
import pytest

from snowmps.cases.slope import snow_block
from snowmps.checks import AtRest
from snowmps.physics.rheology import Rheology
from snowmps.progress import RunProgress, RunSettings
from snowmps.scenario import ScenarioError, load_scenario, scenario_path
from snowmps.scenario.load import parse_scenario
from snowmps.simulation import Simulation
from snowmps.state import Kind, ParticleState


def _fake(stop_at_rest, rest_fraction=1e-3):
    state = ParticleState.from_positions(np.zeros((1, 3)), np.array([Kind.MOVING], np.int8),
                                         np.zeros(1))
    return SimpleNamespace(state=state, model=SimpleNamespace(particle_mass=2.0),
                           settings=RunSettings(1.0, 0.1, 1.0, stop_at_rest=stop_at_rest,
                                                rest_fraction=rest_fraction),
                           progress=RunProgress(), time=0.0)


def test_the_bar_must_hold_for_the_whole_time_and_a_rise_resets_it():
    sim, check = _fake(0.3), AtRest()
    # (time, speed): E_k = 0.5 * 2 * u^2 = u^2; peak 1 J
    for t, u, stopped in [(0.1, 1.0, None), (0.2, 0.01, None), (0.4, 0.01, None),
                          (0.45, 0.1, None),  # 0.01 J > 0.001 J: the clock starts again
                          (0.5, 0.03, None), (0.7, 0.03, None), (0.8, 0.03, "at rest")]:
        sim.time = t
        sim.state.velocity[0] = (u, 0.0, 0.0)
        sim.progress.peak_kinetic = max(sim.progress.peak_kinetic, u * u)
        check(sim, None)
        assert sim.progress.stopped == stopped, t
    assert sim.progress.at_rest_since == pytest.approx(0.5)


def test_a_release_that_never_moved_does_not_count_as_at_rest():
    sim, check = _fake(0.1), AtRest()
    for t in (0.1, 0.5, 0.9):
        sim.time = t
        check(sim, None)
    assert sim.progress.stopped is None and sim.progress.at_rest_since is None


def test_snow_that_left_the_domain_is_not_at_rest():
    """No moving particle left because they were removed beyond the domain: the run ends
    with "left the domain", not "at rest" (a frictionless sheet ran off the field track)."""
    sim, check = _fake(0.3), AtRest()
    sim.progress.peak_kinetic = 1.0
    sim.state.kind[0] = Kind.ERODIBLE  # a deposit stays; the moving snow is gone
    check(sim, None)
    assert sim.progress.stopped is None  # nothing was removed: a deposit at rest
    sim.progress.removed_total["moving"] = 3
    check(sim, None)
    assert sim.progress.stopped == "left the domain"


def test_a_cohesive_block_stops_the_run_with_its_final_snapshot(tmp_path):
    # measured: at rest from about 0.41 s, the run ends at 0.61 s of 3 s (451 steps)
    law = Rheology("bingham", adhesive_force=20.0, friction_angle_deg=24.0)
    case = snow_block(dim=2, spacing=0.02, slope_deg=10.0, block_length=0.2,
                      block_height=0.08, chute_length=0.6, end_time=3.0, rheology=law)
    sim = Simulation(case, tmp_path, progress=False, output_interval=0.5, stop_at_rest=0.2)
    summary = sim.run()
    assert summary["stopped"] == "at rest"
    assert 0.2 <= summary["stopped_at_s"] == summary["time_s"] < 1.0
    assert summary["final"]["kinetic_energy_J"] <= 1e-3 * sim.progress.peak_kinetic
    assert sim.progress.snapshot_entries[-1][0] == pytest.approx(summary["time_s"])
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["stopped"] == "at rest" and on_disk["status"] == "finished"


def test_the_lab_scenarios_stop_at_rest_and_bad_values_are_one_line_errors():
    for name in ("lab-slope-only", "lab-stakes-0.02", "lab-stakes-0.04", "lab-notched-board"):
        assert load_scenario(name).output.stop_at_rest_s == 0.5
    data = tomllib.loads(scenario_path("lab-slope-only").read_text())
    data["output"]["stop_at_rest_s"] = 0.0
    with pytest.raises(ScenarioError, match=r"^s\.toml: output\.stop_at_rest_s") as e:
        parse_scenario(data, "s.toml")
    assert "\n" not in str(e.value)


def test_the_figures_read_a_snapshot_that_holds_no_particle(tmp_path):
    """Once all snow has left the domain the snapshot has no points; meshio cannot read such
    a file, so read_frame answers empty arrays (and the run's figures are drawn)."""
    from snowmps.output.vtu import SnapshotSeries
    from snowmps.plots.common import read_frame

    series = SnapshotSeries(tmp_path)
    full = ParticleState.from_positions(np.ones((2, 3)), np.array([Kind.MOVING, Kind.ERODIBLE],
                                                                  np.int8), np.zeros(2))
    a = read_frame(series.write(0.0, full))
    b = read_frame(series.write(1.0, ParticleState.from_positions(
        np.zeros((0, 3)), np.zeros(0, np.int8), np.zeros(0))))
    assert a["points"].shape == (2, 3) and a["snow"].all()
    assert b["points"].shape == (0, 3) and len(b["kind"]) == len(b["snow"]) == 0
