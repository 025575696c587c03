"""Scenario files: schema errors, built-in scenarios, particle placement."""

import copy
import json
import tomllib

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

from snowmps.cli import _scenario_case, main
from snowmps.scenario import ScenarioError, load_scenario, scenario_path
from snowmps.scenario.build import build_case, summary
from snowmps.scenario.load import builtin_names, parse_scenario
from snowmps.simulation import Simulation
from snowmps.state import Kind

BASE = tomllib.loads(scenario_path("lab-stakes-0.04").read_text())


def test_builtin_scenarios_exist_and_are_valid():
    names = builtin_names()
    assert {"lab-slope-only", "lab-stakes-0.02", "lab-stakes-0.04",
            "lab-notched-board"} <= set(names)
    for name in names:
        sc = load_scenario(name)
        s = sc.snow
        if name.startswith("lab-"):  # the paper's chute experiments
            assert (s.density_kg_m3, s.plastic_viscosity_pa_s) == (200.0, 0.012)
            assert (s.adhesive_force_pa, s.friction_angle_deg, sc.spacing_m) == (0.0, 24.0, 0.01)
        elif name.startswith("water-"):  # the engine's water validation cases
            assert (s.density_kg_m3, s.plastic_viscosity_pa_s, s.rheology) == (
                1000.0, 0.001, "newtonian")
            assert not sc.erosion.enabled
        else:  # the paper's field parameter set
            assert (s.density_kg_m3, s.plastic_viscosity_pa_s) == (320.0, 0.01)
            assert (s.adhesive_force_pa, s.friction_angle_deg) == (100.0, 24.0)
        assert sc.numerics.max_dt_s == 0.01


@pytest.mark.parametrize("name", ["lab-slope-only", "lab-stakes-0.02", "lab-stakes-0.04",
                                  "lab-notched-board"])
def test_builtin_scenarios_run_a_few_steps_at_coarse_spacing(name):
    case = _scenario_case(name, spacing=0.04, end_time=0.01)
    s = summary(case)
    assert s["counts"]["moving"] > 0
    if name != "lab-slope-only":
        assert list(s["obstacles"].values())[0] > 0
    out = Simulation(case, None, progress=False).run()
    assert out["steps"] >= 2
    # released from rest: faster than nothing, not faster than free fall (g t = 0.098 m/s)
    assert 0.2 * 9.81 * 0.01 < out["final"]["max_speed_m_s"] <= 1.05 * 9.81 * 0.01
    assert np.isfinite(case.state.position).all()
    assert case.state.count(Kind.MOVING) + case.state.count(Kind.ERODIBLE) == s["counts"][
        "moving"] + s["counts"]["erodible"]


def test_placement_of_release_cover_and_obstacles():
    data = copy.deepcopy(BASE)
    data["spacing_m"] = 0.02
    data["cover"] = {"thickness_m": 0.04, "from_x_m": 4.5}
    case = build_case(parse_scenario(data))
    s, l0 = case.state, 0.02
    t = load_scenario("lab-stakes-0.04").terrain
    a = np.radians(t.slope_deg)
    snow = s.position[s.kind == Kind.MOVING]
    # height above the slope plane z = (L cos a - x) tan a, measured normal to it
    n = np.array([np.sin(a), 0.0, np.cos(a)])
    plane_point = np.array([t.slope_length_m * np.cos(a), 0.0, 0.0])
    h = (snow - plane_point) @ n
    assert h.min() == pytest.approx(0.5 * l0, abs=1e-9)
    assert h.max() == pytest.approx(0.1 - 0.5 * l0, abs=1e-9)  # thickness 0.1 m within l0
    assert (snow[:, 1] > 0).all() and (snow[:, 1] < 0.3).all()
    along = (snow - np.array([0, 0, t.slope_length_m * np.sin(a)])) @ np.array(
        [np.cos(a), 0, -np.sin(a)])
    assert along.min() >= 0.0 and along.max() <= 0.3 + l0
    cover = s.position[s.kind == Kind.ERODIBLE]
    assert cover[:, 0].min() >= 4.5 and np.allclose(np.unique(cover[cover[:, 0] > 4.6, 2]
                                                              .round(6)), [0.01, 0.03])
    stakes = s.position[s.tag == 0]
    assert len(stakes) > 0 and (s.kind[s.tag == 0] != Kind.MOVING).all()
    assert np.abs(stakes[:, 0] - 4.62).max() <= 0.01 + 1e-9
    # no two particles of any kinds closer than half a spacing
    assert len(cKDTree(s.position).query_pairs(0.5 * l0)) == 0
    # walls: documented thickness (layers of inner and dummy walls below the bed)
    bed = s.position[(s.kind != Kind.MOVING) & (s.kind != Kind.ERODIBLE) & (s.tag < 0)
                     & (s.position[:, 0] > 4.6) & (s.position[:, 0] < 5.3)
                     & (s.position[:, 1] > 0) & (s.position[:, 1] < 0.3)]
    assert np.allclose(np.unique(bed[:, 2].round(6)), np.sort(-(np.arange(4) + 0.5) * l0))


@pytest.mark.parametrize("change, field", [
    ({"spacing_m": -0.01}, "spacing_m"),
    ({"snow": {"friction_angle_deg": 95}}, "snow.friction_angle_deg"),
    ({"snow": {"frictionangle_deg": 20}}, "snow.frictionangle_deg"),
    ({"snow": {"rheology": "herschel"}}, "snow.rheology"),
    ({"terrain": {"type": "chute", "slope_deg": "steep"}}, "terrain.slope_deg"),
    ({"release": []}, "release"),
    ({"unknown_section": {}}, "unknown_section"),
    ({"obstacles": [{"type": "stakes", "name": "s", "position_x_m": 4.6, "diameter_m": 0.02,
                     "gap_m": 0.02}]}, "obstacles.0.height_m"),
])
def test_errors_name_the_field(change, field):
    data = copy.deepcopy(BASE)
    for k, v in change.items():
        if isinstance(v, dict) and isinstance(data.get(k), dict) and "type" not in v:
            data[k] = {**data[k], **v}
        else:
            data[k] = v
    with pytest.raises(ScenarioError) as e:
        parse_scenario(data, "f.toml")
    assert field in str(e.value) and "\n" not in str(e.value)


def test_build_errors_name_the_problem():
    data = copy.deepcopy(BASE)
    data["release"] = [{"type": "box", "distance_from_top_m": 5.3, "length_m": 0.3,
                        "thickness_m": 0.1}]
    with pytest.raises(ScenarioError, match="beyond the slope"):
        build_case(parse_scenario(data))
    data = copy.deepcopy(BASE)
    data["obstacles"][0]["position_x_m"] = 1.0
    with pytest.raises(ScenarioError, match="must be on the runout"):
        build_case(parse_scenario(data))


def test_cli_check_schema_and_bad_files(tmp_path, capsys):
    assert main(["check", "lab-slope-only", "--spacing", "0.04"]) == 0
    assert "valid" in capsys.readouterr().out
    assert main(["schema"]) == 0
    assert '"spacing_m"' in capsys.readouterr().out
    bad = tmp_path / "bad.toml"
    bad.write_text("name = 'x'\nspacing_m = [\n")
    assert main(["check", str(bad)]) == 2
    assert "not valid TOML" in capsys.readouterr().err
    assert main(["check", str(tmp_path / "missing.toml")]) == 2
    assert "file not found" in capsys.readouterr().err
    typo = tmp_path / "typo.toml"
    typo.write_text(scenario_path("lab-slope-only").read_text().replace("width_m", "widht_m"))
    assert main(["run", str(typo), "--quiet"]) == 2
    err = capsys.readouterr().err
    assert "terrain.widht_m" in err and "Traceback" not in err


_KEYS = [("spacing_m",), ("end_time_s",), ("dim",), ("snow", "density_kg_m3"),
         ("snow", "rheology"), ("snow", "friction_angle_deg"), ("snow", "stress_growth_s"),
         ("numerics", "courant"), ("numerics", "max_dt_s"), ("terrain", "slope_deg"),
         ("terrain", "width_m"), ("erosion", "deposition_speed_m_s"), ("output", "interval_s"),
         ("release",), ("terrain", "type"), ("name",)]
_BAD = st.one_of(st.text(max_size=5), st.floats(allow_nan=True), st.integers(-10**6, -1),
                 st.none(), st.lists(st.integers(), max_size=2), st.booleans(),
                 st.dictionaries(st.text(max_size=3), st.integers(), max_size=2))


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(key=st.sampled_from(_KEYS), value=_BAD, extra=st.text(min_size=1, max_size=8))
def test_random_invalid_files_give_one_line_errors_never_tracebacks(key, value, extra):
    data = copy.deepcopy(BASE)
    target = data
    for k in key[:-1]:
        target = target[k]
    target[key[-1]] = value
    if extra.isidentifier():
        data["snow"][extra + "_x"] = 1.0  # an unknown key too
    try:
        sc = parse_scenario(data, "random.toml")
    except ScenarioError as e:
        msg = str(e)
        assert msg.startswith("random.toml: ") and "\n" not in msg
        assert ".".join(key) in msg or key[-1] in msg or (extra + "_x") in msg
        return
    if sc.spacing_m >= 0.04:  # accepted values build, or fail with one clear line
        try:
            build_case(sc)
        except ScenarioError as e:
            assert "\n" not in str(e)


def test_cover_polygon_on_the_chute():
    data = copy.deepcopy(BASE)
    data["spacing_m"] = 0.02
    data["cover"] = {"thickness_m": 0.04, "coordinates_m": [[1.0, 0.0], [2.0, 0.0],
                                                            [2.0, 0.16], [1.0, 0.16]]}
    s = build_case(parse_scenario(data)).state
    cover = s.position[s.kind == Kind.ERODIBLE]
    assert len(cover) > 50
    assert (cover[:, 0] > 1.0).all() and (cover[:, 0] < 2.0).all()
    assert (cover[:, 1] < 0.16).all()
    # 1 m of bed along x is 1 / cos(35 deg) m of slope, 0.16 m wide, 2 layers
    expected = 2 * (1.0 / np.cos(np.radians(35.0)) / 0.02) * (0.16 / 0.02)
    assert len(cover) == pytest.approx(expected, rel=0.1)
    data["dim"] = 2
    data["obstacles"] = []  # (refused in 2D before the cover is looked at)
    with pytest.raises(ScenarioError, match="cover: polygons need dim = 3"):
        build_case(parse_scenario(data))


@pytest.mark.parametrize("name,case_name,spacing", [("water-dam-break", "dam-break", 0.02),
                                                    ("water-hydrostatic", "hydrostatic", 0.02)])
def test_water_scenarios_are_the_builtin_water_cases(name, case_name, spacing):
    """The scenario files of the water cases build the same particles and model as the Python
    builders behind `snowmps run dam-break|hydrostatic`, and run to the same bits."""
    from snowmps.cases import build
    from snowmps.simulation import Simulation

    for dim in (2, 3):
        a = build(case_name, dim=dim, spacing=spacing, end_time=0.02)
        b = _scenario_case(name, spacing=spacing, end_time=0.02, dim=dim)
        assert a.model.as_dict() == b.model.as_dict()
        for k in ("position", "kind", "wall_depth"):
            assert np.array_equal(getattr(a.state, k), getattr(b.state, k)), k
        if dim == 2:
            Simulation(a, None, progress=False).run()
            Simulation(b, None, progress=False).run()
            assert np.array_equal(a.state.position, b.state.position)
            assert np.array_equal(a.state.pressure, b.state.pressure)


def test_block_releases_must_fit_the_tank():
    data = tomllib.loads(scenario_path("water-dam-break").read_text())
    data["release"][0]["hi_m"] = [0.2, 0.2, 0.9]
    with pytest.raises(ScenarioError, match="release.0: the block .* is not inside the tank"):
        build_case(parse_scenario(data))
    data = tomllib.loads(scenario_path("lab-slope-only").read_text())
    data["release"] = [{"type": "block", "lo_m": [0, 0, 0], "hi_m": [0.1, 0.1, 0.1]}]
    with pytest.raises(ScenarioError, match="block release belongs in a tank"):
        build_case(parse_scenario(data))


def test_the_snow_as_defined_beside_the_particles_laid_for_it(capsys):
    # the paper's field set: a 0.25 m cover at l0 = 0.5 m is one sparse layer holding half of
    # its sites (it was one full layer, 1.81 x the cover's mass); what is left is the DEM
    # lattice's horizontal spacing: a site per l0^2 of map area, 0.906 of the slope's area
    from snowmps.cli import main

    assert main(["check", "field-parabola-paper"]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    m = json.loads(out[-1])["masses"]
    assert m["cover_particles_kg"] == 108_000 * 320.0 * 0.5 ** 3
    assert m["cover_particles_kg"] / m["cover_defined_kg"] == pytest.approx(0.906, abs=0.001)
    assert m["release_particles_kg"] / m["release_defined_kg"] == pytest.approx(0.997,
                                                                                abs=0.001)
    assert [line for line in out if "warning" in line] == []
    # the lab chute's box release is laid exactly: 9,000 particles of 200 kg/m^3 x (1 cm)^3
    from snowmps.case import snow_masses

    case = build_case(load_scenario("lab-slope-only"))
    lab = snow_masses(case, 9000, 0)
    assert lab["release_defined_kg"] == pytest.approx(1.8, rel=1e-12)
    assert lab["release_particles_kg"] == pytest.approx(1.8, rel=1e-12)
    assert lab["cover_defined_kg"] == lab["cover_particles_kg"] == 0.0


def test_obstacles_in_2d_are_refused_in_one_line():
    # the 2D strip is one particle wide: 0.02 m and 0.04 m stakes were the same solid wall
    for name in ("lab-stakes-0.02", "lab-notched-board"):
        sc = load_scenario(name).model_copy(update={"dim": 2})
        with pytest.raises(ScenarioError, match=r"obstacles\.0 \(.*\): \w+ obstacles need "
                                                r"dim = 3 \(in 2D the strip") as e:
            build_case(sc)
        assert "\n" not in str(e.value)


def test_settings_outside_what_was_validated_are_named():
    from snowmps.validity import outside_validated

    # the quick start: a 0.1 m block at l0 = 2 cm is 5 layers; at 1 cm (the paper's) 10
    quick = build_case(load_scenario("lab-slope-only").model_copy(update={"spacing_m": 0.02}))
    (line,) = outside_validated(quick)
    assert line.startswith("the thinnest release is 5 particle layers thick (l0 = 0.02 m)")
    paper = build_case(load_scenario("lab-slope-only"))
    assert outside_validated(paper) == []
    # the water surge runs at its validated Courant 0.025, but at a/20 (validated: a/40); at
    # the engine's 0.2 that is named too; still water (a full tank) is not a surge
    water = load_scenario("water-dam-break")
    (line,) = outside_validated(build_case(water))
    assert line.startswith("the water column is 20 particles wide (a = 0.2 m, l0 = 0.01 m)")
    fine = water.model_copy(update={"spacing_m": 0.005})
    assert outside_validated(build_case(fine)) == []
    fast = water.model_copy(update={"numerics": water.numerics.model_copy(
        update={"courant": 0.2})})
    assert [line.split(":")[0] for line in outside_validated(build_case(fast))] == [
        "courant = 0.2", "the water column is 20 particles wide (a = 0.2 m, l0 = 0.01 m)"]
    assert outside_validated(build_case(load_scenario("water-hydrostatic"))) == []
    from snowmps.cases import build

    assert len(outside_validated(build("dam-break", dim=2, spacing=0.01))) == 1
    assert outside_validated(build("dam-break", dim=2, spacing=0.005)) == []
