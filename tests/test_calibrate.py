"""snowmps calibrate: a synthetic observation made by a run with known parameters is fitted
back (ensemble/calibrate.py)."""

import csv
import json

import numpy as np
import pytest

from snowmps.cli import main
from snowmps.ensemble.calibrate import Axis, misfit, parse_vary, read_observed
from snowmps.output.record import scenario_toml
from snowmps.scenario import load_scenario


def test_vary_and_observed_parsing(tmp_path):
    assert parse_vary("friction_angle_deg=20:28:5") == Axis("snow.friction_angle_deg", 20.0,
                                                            28.0, 5)
    assert parse_vary("snow.adhesive_force_pa=0:100").num == 3
    assert parse_vary("friction_angle_deg=20:28:5").step == 2.0
    for bad, why in [("phi", "expected NAME=LO:HI"), ("phi=3:1", "LO < HI"),
                     ("phi=1:2:1", "at least 2"), ("phi=a:2", "must be numbers")]:
        with pytest.raises(ValueError, match=why):
            parse_vary(bad)
    f = tmp_path / "o.csv"
    f.write_text("time_s,front_m\n0.1,0.0\n0.05,0.2\n")
    with pytest.raises(ValueError, match="increasing"):
        read_observed(f)
    f.write_text("t,x\n0.1,0.0\n")
    with pytest.raises(ValueError, match="time_s and front_m"):
        read_observed(f)
    # the misfit: RMS at the observed times; a run that stops short does not fit
    t = np.array([0.0, 1.0, 2.0])
    assert misfit(t, 2 * t, np.array([0.5, 1.5]), np.array([1.0, 4.0])) == pytest.approx(
        np.sqrt(0.5))
    assert misfit(t, t, np.array([2.5]), np.array([1.0])) == np.inf


def test_a_synthetic_observation_is_fitted_back(tmp_path, capsys):
    sc = load_scenario("lab-slope-only").model_dump(mode="json", exclude_none=True)
    sc.update(dim=2, spacing_m=0.05, end_time_s=0.5)
    path = tmp_path / "tiny.toml"
    path.write_text(scenario_toml(sc))
    # the "observation": a run at phi = 24 deg, its front every 0.1 s
    assert main(["run", str(path), "--out", str(tmp_path / "truth"), "--quiet",
                 "--no-figures"]) == 0
    with open(tmp_path / "truth" / "timeseries.csv", newline="") as f:
        rows = [(float(r["time_s"]), float(r["front_m"])) for r in csv.DictReader(f)]
    t, x = np.array(rows).T
    times = np.arange(1, 6) * 0.1
    observed = tmp_path / "front.csv"
    observed.write_text("time_s,front_m\n" + "".join(
        f"{a:.6g},{b:.9g}\n" for a, b in zip(times, np.interp(times, t, x))))
    assert np.ptp(np.interp(times, t, x)) > 0.1  # the snow moved: the fit has something to see
    out = tmp_path / "cal"
    assert main(["calibrate", str(path), "--observed", str(observed), "--vary",
                 "friction_angle_deg=16:32:3", "--workers", "1", "--threads", "1",
                 "--out", str(out), "--quiet"]) == 0
    result = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert result["best"] == {"snow.friction_angle_deg": 24.0}
    assert result["grid_step"] == {"snow.friction_angle_deg": 8.0}
    assert result["members"] == result["fitted"] == 3
    assert result["misfit_m"] < 1e-3  # the same scenario, up to the thread count
    with open(out / "calibration.csv", newline="") as f:
        table = {float(r["snow.friction_angle_deg"]): float(r["misfit_m"])
                 for r in csv.DictReader(f)}
    # measured: 0.0227 m at 16 deg and 0.0053 m at 32 deg (at 2D, l0 = 5 cm, 0.5 s the front
    # of this thin block feels little of phi: the thin-layer friction of issue 22)
    assert table[16.0] > 0.01 and table[32.0] > 0.002
    assert (out / "calibration.png").stat().st_size > 10_000
