"""The lab-obstacles validation's measurements (validate/lab_obstacles.py): what it reads back
from a run folder agrees with what the run counted itself, and its statements are the
paper's as numbers."""

import json
import tomllib

import numpy as np
import pytest

from snowmps.cli import main
from snowmps.output.vtu import read_surface, write_surface
from snowmps.scenario import scenario_path
from snowmps.scenario.build import build_case
from snowmps.scenario.load import load_scenario, parse_scenario
from snowmps.simulation import Simulation
from snowmps.validate import lab_obstacles as lab


def _short_stakes_run(folder, walls):
    """lab-stakes-0.02 on a 0.6 m slope at l0 = 4 cm: the snow is at the stakes within 0.5 s."""
    d = tomllib.loads(scenario_path("lab-stakes-0.02").read_text())
    d.update(spacing_m=0.04, end_time_s=0.8)
    d["terrain"].update(slope_length_m=0.6, runout_length_m=0.5)
    d["obstacles"][0]["position_x_m"] = 0.74
    d["numerics"]["walls"] = walls
    case = build_case(parse_scenario(d), scenario_path("lab-stakes-0.02").parent)
    Simulation(case, folder, progress=False).run()
    return json.loads((folder / "summary.json").read_text())


@pytest.mark.parametrize("walls", ["particles", "surface"])
def test_retention_read_from_the_snapshots_is_the_runs_own_count(tmp_path, walls):
    summary = _short_stakes_run(tmp_path, walls)
    o = lab.analyse(tmp_path)
    own = summary["obstacles"]["stakes"]
    b = o["obstacles"]["stakes"]
    assert b["face_m"] == pytest.approx(own["face_m"], abs=1e-9)
    times, retained = o["retention"]
    assert times[-1] == pytest.approx(0.8, abs=1e-6)
    assert retained[-1, 0] == pytest.approx(own["retained_mass_kg"], rel=1e-12)
    assert own["retained_mass_kg"] > 0.1 * o["release_kg"]  # the snow reached the stakes
    assert b["peak_force_N"] == pytest.approx(own["peak_force_N"], rel=1e-9)
    assert b["peak_force_N"] > 0
    # the run ended at 0.8 s, not at rest: the 1-5 s values are unmeasured, not zero
    assert np.isnan(b["at"][1.0]["retained_kg"])
    assert o["rest_time_s"] is None
    assert o["release_kg"] == pytest.approx(summary["mass_balance"]["initial_moving"]
                                            * summary["mass_balance"]["particle_mass_kg"])
    # a run on a shortened chute is not the shipped scenario: never reused for it
    assert not lab.finished(tmp_path, 0.04, 0.8, None)


def test_a_finished_run_is_reused_only_as_shipped(tmp_path):
    sc = lab._scenario("lab-stakes-0.04", 0.04, 5.0, None).model_dump(mode="json")
    (tmp_path / "summary.json").write_text(json.dumps(
        {"status": "finished", "parameters": {"scenario": sc}}))
    assert lab.finished(tmp_path, 0.04, 5.0, None)
    assert lab.finished(tmp_path, 0.04, 5.0, "particles")
    assert not lab.finished(tmp_path, 0.04, 5.0, "surface")
    assert not lab.finished(tmp_path, 0.02, 5.0, None)
    sc["snow"]["bed_friction"] = "coulomb"
    (tmp_path / "summary.json").write_text(json.dumps(
        {"status": "finished", "parameters": {"scenario": sc}}))
    assert not lab.finished(tmp_path, 0.04, 5.0, None)


def test_rest_time_is_where_the_energy_stays_below_the_fraction():
    t = np.arange(10.0)
    ke = np.array([0, 5, 10, 4, 0.001, 0.02, 0.005, 0.001, 0.0, 0.0])
    assert lab.at_rest_from(t, ke, 1e-3) == 6.0  # 0.02 at t = 5 is above 0.1 % of 10
    assert lab.at_rest_from(t, ke, 1e-2) == 3.0 + 1.0
    assert lab.at_rest_from(t, np.r_[ke[:-1], 1.0], 1e-3) is None


def _outcome(name, held, runout=5.0, face=4.6, on_slope_5s=0.0):
    at = {t: dict(held_kg=h, held_fraction=h / 2.0) for t, h in zip(lab.TIMES, held)}
    obstacle = "board" if "board" in name else "stakes"
    return dict(runout_m=runout, rest_time_s=None, obstacle_names=[obstacle],
                on_slope_fraction={5.0: on_slope_5s},
                obstacles={obstacle: dict(at=at, face_m=face, held_peak_kg=max(held),
                                          held_peak_time_s=2.0)})


def test_statements_hold_and_fail_at_their_bounds():
    good = {"lab-slope-only": dict(_outcome("s", [0] * 5, on_slope_5s=0.1), obstacle_names=[],
                                   obstacles={}),
            "lab-stakes-0.02": _outcome("s2", [0.5, 0.9, 1.0, 1.0, 1.0]),
            "lab-stakes-0.04": _outcome("s4", [0.1, 0.3, 0.2, 0.19, 0.19]),
            "lab-notched-board": _outcome("board", [0.5, 1.0, 0.9, 0.85, 0.9])}
    errors, _, passed = lab.statements(good)
    assert errors["stakes_held_ratio_2s"] == pytest.approx(3.0)
    assert errors["stakes_0_04_held_fraction_5s"] == pytest.approx(0.095)
    assert errors["board_held_5s_over_peak"] == pytest.approx(0.9)
    assert passed
    for name, held, kw in [("lab-stakes-0.04", [0.1, 0.31, 0.2, 0.19, 0.19], {}),  # ratio
                           ("lab-stakes-0.04", [0.1, 0.3, 0.2, 0.2, 0.21], {}),  # > 10 %
                           ("lab-stakes-0.04", [0, 0.3, 0.2, 0.19, 0.19],
                            dict(runout=4.5)),  # never reached the stakes
                           ("lab-notched-board", [0.5, 1.0, 0.9, 0.9, 0.91], {})]:
        bad = dict(good, **{name: _outcome(name, held, **kw)})
        assert not lab.statements(bad)[2], (name, held, kw)
    # a slow avalanche, 11 % of it still on the slope at 5 s without obstacles: not judged
    slow = dict(good, **{"lab-slope-only": dict(good["lab-slope-only"],
                                                on_slope_fraction={5.0: 0.11})})
    assert not lab.statements(slow)[0]["stakes_0_04_few_holds"]
    # the 0.04 m stakes holding nothing at 2 s: the ratio is infinite, the statement holds
    none = dict(good, **{"lab-stakes-0.04": _outcome("s4", [0, 0, 0.1, 0.1, 0.1])})
    assert lab.statements(none)[0]["stakes_held_ratio_2s"] == np.inf
    assert lab.statements(none)[2]
    # a missing run: unmeasured, and the validation does not pass
    errors, _, passed = lab.statements({k: v for k, v in good.items() if "board" not in k})
    assert np.isnan(errors["board_held_5s_over_peak"]) and not passed


def _frames(snow_x, times, at_rest_end=True, names=(), face=1.0):
    return dict(snow_x=[np.asarray(x, float) for x in snow_x],
                retention=(np.asarray(times, float), None), at_rest_end=at_rest_end,
                particle_mass=0.5, release_kg=2.0, obstacle_names=list(names),
                obstacles={n: dict(face_m=face, at={t: {} for t in lab.TIMES})
                           for n in names})


def test_held_snow_is_counted_against_the_run_without_obstacles():
    # 4 particles; without the obstacle they all pass x = 1 by 2 s; with it two stay at
    # x = 0.9 and one is held back up the slope (x = 0.2), which "retained" would miss
    base = _frames([[0.1, 0.1, 0.1, 0.1], [1.5, 1.6, 1.7, 1.8]], [1.0, 2.0])
    run = _frames([[0.1, 0.1, 0.1, 0.1], [0.2, 0.9, 0.9, 1.8]], [1.0, 2.0],
                  names=["stakes"])
    outcomes = {"lab-slope-only": base, "lab-stakes-0.02": run}
    lab.add_held(outcomes)
    b = run["obstacles"]["stakes"]
    assert b["held"].tolist() == [0.0, 1.5]  # kg: none at 1 s (nothing has arrived), 3 x 0.5
    assert b["at"][2.0]["held_fraction"] == pytest.approx(0.75)
    # both ended at rest at 2 s: the later times are the final state
    assert b["at"][5.0]["held_kg"] == pytest.approx(1.5)
    assert b["held_peak_kg"] == 1.5 and b["held_peak_time_s"] == 2.0
    # the obstacle-free run stopped early but not at rest: the later times are unmeasured
    base["at_rest_end"] = False
    lab.add_held(outcomes)
    assert np.isnan(b["at"][5.0]["held_kg"]) and b["at"][2.0]["held_kg"] == 1.5
    del outcomes["lab-slope-only"]
    lab.add_held(outcomes)
    assert np.isnan(b["held"]).all() and np.isnan(b["held_peak_kg"])


def test_surface_file_reads_back(tmp_path):
    triangles = np.random.default_rng(1).random((5, 3, 3))
    tags = np.array([-1, 0, 0, 2, -1])
    write_surface(tmp_path / "w.vtp", triangles, tags)
    back, back_tags = read_surface(tmp_path / "w.vtp")
    assert np.allclose(back, triangles, rtol=1e-8) and (back_tags == tags).all()


def test_only_is_checked(capsys, tmp_path):
    out = ["--out", str(tmp_path), "--quiet"]
    assert main(["validate", "stopping", "--only", "lab-stakes-0.02", *out]) == 2
    assert "--only applies to lab-obstacles" in capsys.readouterr().err
    assert main(["validate", "lab-obstacles", "--only", "lab-stakes", *out]) == 2
    assert "unknown scenario 'lab-stakes'" in capsys.readouterr().err


@pytest.mark.parametrize("spacing, expected", [(0.04, 0.0), (0.02, 8 / 15), (0.01, 16 / 30)])
def test_open_part_of_the_stake_row_as_the_lattice_makes_it(spacing, expected):
    """0.02 m stakes 0.02 m apart (7 of them across 0.3 m, 0.53 open): at l0 = 4 cm every
    column of the lattice holds a stake particle, a solid wall; from 2 cm on the gaps open."""
    sc = load_scenario("lab-stakes-0.02")
    case = build_case(parse_scenario({**sc.model_dump(mode="json", exclude_none=True),
                                      "spacing_m": spacing}),
                      scenario_path("lab-stakes-0.02").parent)
    frame = dict(points=case.state.position, tag=case.state.tag)
    stakes = sc.obstacles[0].model_dump()
    assert lab.open_fraction_defined(stakes, 0.3) == pytest.approx(1 - 7 * 0.02 / 0.3)
    assert lab.open_fraction_of_particles(frame, 0, spacing, 0.3, 0.1) == pytest.approx(expected)
