"""The reproducibility record: run.json and the resolved scenario.toml repeat a run."""

import json

import numpy as np

from snowmps.cli import main
from snowmps.scenario import load_scenario


def test_resolved_scenario_repeats_the_run_bitwise(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    assert main(["run", "lab-slope-only", "--dim", "2", "--spacing", "0.03", "--end-time",
                 "0.05", "--quiet", "--no-figures", "--out", str(a)]) == 0
    record = json.loads((a / "run.json").read_text())
    for dep in ("snowmps", "python", "numpy", "scipy", "numba", "pyamg", "pydantic",
                "rasterio", "tomli-w"):
        assert record["versions"][dep], dep
    assert record["command"][-1] == str(a) and record["numba_threads"] >= 1
    sc = load_scenario(str(a / "scenario.toml"))  # valid, every default written out
    assert sc.dim == 2 and sc.spacing_m == 0.03 and sc.end_time_s == 0.05
    text = (a / "scenario.toml").read_text()
    assert "stress_growth_s = 1000.0" in text and "pressure_rtol" in text
    assert main(["run", str(a / "scenario.toml"), "--quiet", "--no-figures",
                 "--out", str(b)]) == 0
    fa, fb = np.load(a / "final_state.npz"), np.load(b / "final_state.npz")
    for k in fa.files:
        assert np.array_equal(fa[k], fb[k]), k


def test_record_of_a_dem_scenario_has_absolute_data_paths(tmp_path):
    from pathlib import Path

    out = tmp_path / "f"
    assert main(["run", "field-parabola", "--end-time", "0.02", "--quiet",
                 "--no-figures", "--out", str(out)]) == 0
    sc = load_scenario(str(out / "scenario.toml"))
    assert Path(sc.terrain.path).is_absolute() and Path(sc.terrain.path).exists()
    assert Path(sc.release[0].path).is_absolute() and Path(sc.release[0].path).exists()
