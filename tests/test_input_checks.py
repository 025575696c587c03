"""Bad input is an error naming the field and what would be valid (never a traceback, never a
silently different case); what cannot be measured is null in the JSON line."""

import json

import numpy as np
import pytest

from snowmps.cases.tanks import dam_break, hydrostatic
from snowmps.cli import main
from snowmps.model import DEFAULT_RELAXATION, MPSModel


@pytest.mark.parametrize("field, value, valid", [
    ("courant", -1.0, "courant must be in (0, 1]"),
    ("courant", float("nan"), "courant must be in (0, 1]"),
    ("max_dt", 0.0, "max_dt must be in (0, inf) s"),
    ("max_dt", float("inf"), "max_dt must be in (0, inf) s"),
    ("surface_beta", 1.2, "surface_beta must be in (0, 1)"),
    ("source_relaxation", -0.1, "source_relaxation must be in [0, 1]"),
    ("solver_rtol", 0.0, "solver_rtol must be in (0, 1)"),
    ("restitution", 1.5, "restitution must be in [0, 1]"),
    ("collision_distance", 1.0, "collision_distance must be in [0, 1) l0"),
    ("skin", -0.1, "skin must be in [0, 2] l0"),
    ("density", 0.0, "density must be in (0, inf) kg/m^3"),
    ("solver_maxiter", 0, "solver_maxiter must be in [1, inf) iterations"),
    ("gravity", (0.0, -9.81), "gravity must be 3 finite numbers"),
    ("gravity", "down", "gravity must be 3 numbers"),
    ("spacing", float("inf"), "spacing must be a finite number > 0"),
    ("kinematic_viscosity", float("nan"), "kinematic_viscosity must be in [0, inf) m^2/s"),
])
def test_model_rejects_out_of_range_numbers_naming_the_field(field, value, valid):
    with pytest.raises(ValueError) as info:
        MPSModel(**{"dim": 2, "spacing": 0.01, field: value})
    assert valid in str(info.value) and repr(value) in str(info.value)


def test_relaxation_defaults_to_the_measured_value_of_the_chosen_source_term():
    assert MPSModel(dim=2, spacing=0.01).pressure.source_relaxation == 0.01
    assert MPSModel(dim=2, spacing=0.01,
                    source_term="koshizuka-oka").pressure.source_relaxation == 0.2
    assert MPSModel(dim=2, spacing=0.01, source_term="koshizuka-oka",
                    source_relaxation=0.05).pressure.source_relaxation == 0.05
    assert DEFAULT_RELAXATION == {"tanaka-masunaga": 0.01, "koshizuka-oka": 0.2}
    # the resolved value is a plain field: copies (checkpoints, option overrides) keep it
    import dataclasses

    m = MPSModel(dim=2, spacing=0.01, source_term="koshizuka-oka")
    assert dataclasses.replace(m, courant=0.1).pressure.source_relaxation == 0.2
    assert m.with_options(source_term="tanaka-masunaga").pressure.source_relaxation == 0.2


def test_a_spacing_too_coarse_for_the_tank_is_an_error_not_a_bigger_tank():
    with pytest.raises(ValueError, match=r"height = 0.5 m is 0.5 particle spacings at spacing "
                                         r"= 1 m; it needs at least 4: use a spacing of at most"):
        hydrostatic(dim=2, spacing=1.0)
    with pytest.raises(ValueError, match="a = 0.2 m is 2 particle spacings"):
        dam_break(dim=2, spacing=0.1)
    assert dam_break(dim=2, spacing=0.05).parameters["a"] == pytest.approx(0.2)  # 4 layers


def test_a_tank_too_large_for_the_memory_names_a_spacing_that_fits(monkeypatch):
    monkeypatch.setenv("SNOWMPS_MEMORY_LIMIT_MIB", "200")
    with pytest.raises(ValueError) as info:
        dam_break(dim=3, spacing=0.005)
    text = str(info.value)
    assert "spacing = 0.005 m needs about" in text and "0.2 GiB is available" in text
    fits = float(text.rsplit("at least ", 1)[1].split(" m")[0])
    case = dam_break(dim=3, spacing=fits)  # the suggestion is built, and fits 80 % of 200 MiB
    from snowmps.scenario.resources import BYTES_PER_PARTICLE

    assert case.state.size * BYTES_PER_PARTICLE < 0.8 * 200 * 2**20
    assert case.state.size * BYTES_PER_PARTICLE > 0.5 * 200 * 2**20  # and is not far too coarse


@pytest.mark.parametrize("args, message", [
    (["--end-time", "inf"], "--end-time must be a finite number > 0, got inf"),
    (["--spacing", "nan"], "--spacing must be a finite number > 0, got nan"),
])
def test_cli_rejects_non_finite_numbers(args, message, capsys):
    with pytest.raises(SystemExit) as info:
        main(["run", "hydrostatic", *args])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_cli_run_with_too_coarse_or_too_fine_spacing_is_one_line(tmp_path, capsys,
                                                                 monkeypatch):
    assert main(["run", "hydrostatic", "--spacing", "1", "--out", str(tmp_path / "a")]) == 2
    err = capsys.readouterr().err
    assert "snowmps: error: height = 0.5 m is 0.5 particle spacings" in err
    monkeypatch.setenv("SNOWMPS_MEMORY_LIMIT_MIB", "100")
    assert main(["run", "dam-break", "--dim", "3", "--spacing", "1e-4",
                 "--out", str(tmp_path / "b")]) == 2
    err = capsys.readouterr().err
    assert "snowmps: error: spacing = 0.0001 m needs about" in err and "Traceback" not in err


def test_validate_reports_a_failed_run_as_one_json_line(tmp_path, capsys, monkeypatch):
    from snowmps.simulation import SimulationError
    from snowmps.validate import dam_break as module

    def fail(*args, **kwargs):
        raise SimulationError("non-finite velocity at step 7, t = 0.01 s")

    monkeypatch.setattr(module, "run", fail)
    rc = main(["validate", "dam-break-2d", "--out", str(tmp_path), "--quiet"])
    captured = capsys.readouterr()
    result = json.loads(captured.out.strip().splitlines()[-1])
    assert rc == 1 and result["passed"] is False and result["name"] == "dam-break-2d"
    assert "non-finite velocity at step 7" in result["error"]
    assert "Traceback" not in captured.err


def test_json_line_is_strict_json_with_null_for_what_was_not_measured():
    from snowmps.validate.common import ValidationResult

    r = ValidationResult("x", False, dict(a=float("nan"), b=np.float64(0.5), c=np.int64(3),
                                          d=[np.inf, 1.0]), dict(a="<= 1"),
                         extra=dict(arr=np.array([1.0, np.nan])))
    line = r.json_line()
    assert "NaN" not in line and "Infinity" not in line
    data = json.loads(line)
    assert data["errors"] == dict(a=None, b=0.5, c=3, d=[None, 1.0])
    assert data["arr"] == [1.0, None]


@pytest.mark.parametrize("builder, kw", [("snow_block", dict(dim=3, spacing=0.004)),
                                         ("snow_block", dict(dim=2, spacing=0.0005)),
                                         ("slope_runout", dict(spacing=0.0005))])
def test_snow_cases_too_large_for_the_memory_are_refused_before_building(builder, kw,
                                                                         monkeypatch):
    from snowmps.cases import slope
    from snowmps.scenario.resources import BYTES_PER_PARTICLE

    monkeypatch.setenv("SNOWMPS_MEMORY_LIMIT_MIB", "100")
    with pytest.raises(ValueError, match=f"spacing = {kw['spacing']:g} m needs about") as info:
        getattr(slope, builder)(**kw)
    fits = float(str(info.value).rsplit("at least ", 1)[1].split(" m")[0])
    case = getattr(slope, builder)(**{**kw, "spacing": fits})
    # the estimate is from the dimensions alone: within 20 % of the 80 MiB it aimed at
    assert 0.6 * 100 * 2**20 < case.state.size * BYTES_PER_PARTICLE < 1.0 * 100 * 2**20


def test_cli_turns_an_unforeseen_memory_error_into_one_line(tmp_path, capsys, monkeypatch):
    from snowmps import cases

    def exhausted(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(cases, "build", exhausted)
    rc = main(["run", "snow-block", "--spacing", "0.001", "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 2 and "not enough memory to build or run snow-block at --spacing 0.001 m" in err
    assert "Traceback" not in err
