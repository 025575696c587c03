"""Where a scenario's data files are found (scenario/paths.py): the scenario's folder, then the
package's data, then $SNOWMPS_DATA; a missing file names every place searched."""

import shutil
from pathlib import Path

import pytest

from snowmps.scenario import ScenarioError, scenario_path
from snowmps.scenario.build import build_case
from snowmps.scenario.load import load_scenario, parse_scenario
from snowmps.scenario.paths import package_data, resolve_path, search_roots

DEM = "terrain/avaframe-testCom1DFA/DEM_PF_Topo.asc"


def test_shipped_field_scenarios_find_their_data_in_the_package(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("SNOWMPS_DATA", raising=False)
    for name in ("field-parabola", "field-parabola-dam", "field-parabola-paper"):
        sc = load_scenario(name)
        found = resolve_path(sc.terrain.path, scenario_path(name).parent, "terrain.path")
        assert found == package_data() / DEM and found.is_file()
        for r in sc.release + sc.obstacles:
            if getattr(r, "path", None):
                assert str(resolve_path(r.path, scenario_path(name).parent)).startswith(
                    str(package_data()))


def test_the_scenario_folder_comes_first_then_the_package_then_snowmps_data(monkeypatch,
                                                                           tmp_path):
    user, extra = tmp_path / "user", tmp_path / "extra"
    (user / "terrain/avaframe-testCom1DFA").mkdir(parents=True)
    (extra / "mine").mkdir(parents=True)
    own = user / DEM
    shutil.copy(package_data() / DEM, own)
    (extra / "mine/dem.asc").write_text("x")
    monkeypatch.setenv("SNOWMPS_DATA", str(extra))
    assert search_roots(user) == [user, package_data(), extra]
    assert resolve_path(DEM, user) == own  # the user's copy beside the scenario wins
    assert resolve_path(DEM, tmp_path) == package_data() / DEM  # else the package's
    assert resolve_path("mine/dem.asc", user) == extra / "mine/dem.asc"  # else $SNOWMPS_DATA
    # a scenario given as data (no file) looks in the working folder first
    monkeypatch.chdir(user)
    assert search_roots(None)[0] == user and resolve_path(DEM, None) == own


def test_a_missing_file_is_one_line_naming_every_place_searched(monkeypatch, tmp_path):
    monkeypatch.setenv("SNOWMPS_DATA", str(tmp_path / "extra"))
    with pytest.raises(ScenarioError) as e:
        resolve_path("terrain/none.asc", tmp_path, "terrain.path")
    msg = str(e.value)
    assert "\n" not in msg and msg.startswith("terrain.path: terrain/none.asc not found")
    for place in (tmp_path, package_data(), tmp_path / "extra"):
        assert str(place) in msg
    data = {"name": "t", "spacing_m": 2.0, "end_time_s": 0.02,
            "terrain": {"type": "dem", "path": "none.asc", "extent_m": [0, 10, 0, 10]},
            "release": [{"type": "polygon", "coordinates_m": [[1, 1], [2, 1], [2, 2]],
                         "thickness_m": 1.0}]}
    with pytest.raises(ScenarioError, match=r"^terrain.path: none.asc not found; looked in "):
        build_case(parse_scenario(data), tmp_path)
    with pytest.raises(ScenarioError, match=r"^release.0.path: \S*gone.shp not found$"):
        resolve_path(str(tmp_path / "gone.shp"), None, "release.0.path")


def test_nothing_in_the_project_reads_the_shared_folder():
    """The data the project uses ships with it: no source, test, validation or benchmark file
    names the developers' shared folder beside the checkout, which users never have."""
    root = Path(__file__).resolve().parents[1]
    shared = "shared"  # the needles are spelt apart so that this file does not match them
    needles = ("../" + shared, shared + "/data", '"' + shared + '" / "data"')
    offenders = [str(f.relative_to(root)) for folder in ("src", "tests", "validation",
                                                          "benchmarks")
                 for f in (root / folder).rglob("*") if f.suffix in (".py", ".toml", ".sh")
                 and any(n in f.read_text() for n in needles)]
    assert offenders == []
