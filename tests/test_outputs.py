"""A short run writes readable VTU/PVD snapshots, timeseries.csv and summary.json."""

import json
import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest

from snowmps.cases.tanks import dam_break
from snowmps.cli import main
from snowmps.output.timeseries import COLUMNS, read_timeseries
from snowmps.simulation import Simulation
from snowmps.state import Kind


def test_run_outputs(tmp_path):
    case = dam_break(dim=2, spacing=0.04, end_time=0.05)
    n_fluid = case.state.count(Kind.MOVING)
    summary = Simulation(case, tmp_path, output_interval=0.02, progress=False).run()
    assert summary["status"] == "finished"
    assert summary["time_s"] == np.float64(0.05) or abs(summary["time_s"] - 0.05) < 1e-12
    pvd = ET.parse(tmp_path / "particles.pvd").getroot()
    files = [d.get("file") for d in pvd.iter("DataSet")]
    times = [float(d.get("timestep")) for d in pvd.iter("DataSet")]
    assert len(files) >= 3 and times[0] == 0.0 and times == sorted(times)
    # 0, 0.02, 0.04 on the schedule, and the end state at 0.05 off it
    assert times[-1] == pytest.approx(0.05, abs=1e-12) and len(files) == 4
    mesh = meshio.read(tmp_path / files[-1])
    assert mesh.points.shape == (case.state.size, 3)
    for field in ("velocity", "pressure", "number_density", "kind", "particle_id"):
        assert field in mesh.point_data
    assert (mesh.point_data["kind"] == Kind.MOVING).sum() == n_fluid
    ts = read_timeseries(tmp_path / "timeseries.csv")
    assert set(COLUMNS) == set(ts)
    assert ts["step"][-1] == summary["steps"]
    assert np.all(ts["moving"] == n_fluid)
    assert np.all(np.diff(ts["time_s"]) > 0)
    assert abs(ts["time_s"][-1] - 0.05) < 1e-12
    stored = json.loads((tmp_path / "summary.json").read_text())
    assert stored["steps"] == summary["steps"] and "versions" in stored


def test_cli_run_and_bad_input(tmp_path, capsys):
    assert main(["run", "hydrostatic", "--dim", "2", "--spacing", "0.05", "--end-time", "0.02",
                 "--out", str(tmp_path / "h"), "--quiet"]) == 0
    assert (tmp_path / "h" / "summary.json").exists()
    with pytest.raises(SystemExit) as exit_info:
        main(["run", "hydrostatic", "--spacing", "-1"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "--spacing must be a finite number > 0" in err
    assert "Traceback" not in err


def test_cli_validate_prints_one_json_line(tmp_path, capsys):
    rc = main(["validate", "dam-break-2d", "--spacing", "0.04", "--out", str(tmp_path),
               "--quiet"])
    line = capsys.readouterr().out.strip().splitlines()[-1]
    result = json.loads(line)
    assert rc == (0 if result["passed"] else 1)
    assert result["name"] == "dam-break-2d"
    assert isinstance(result["errors"]["max_front_rel_error"], float)
    assert (tmp_path / "dam-break-2d.png").exists()


def test_atomic_write_replaces_whole_file_with_normal_permissions(tmp_path):
    import os

    from snowmps.output.atomic import atomic_path, write_text

    target = tmp_path / "a.txt"
    write_text(target, "first")
    try:
        with atomic_path(target) as tmp:
            tmp.write_text("partial")
            raise RuntimeError("crash while writing")
    except RuntimeError:
        pass
    assert target.read_text() == "first"
    assert [p.name for p in tmp_path.iterdir()] == ["a.txt"]  # no temporary left behind
    mask = os.umask(0)
    os.umask(mask)
    assert (target.stat().st_mode & 0o777) == (0o666 & ~mask)


def test_timeseries_rows_reach_the_file_at_each_step_and_a_cut_row_is_skipped(tmp_path):
    from snowmps.output.timeseries import TimeseriesWriter

    w = TimeseriesWriter(tmp_path / "t.csv", columns=("step", "a", "b"))
    for k in range(1, 4):
        w.write(dict(step=k, a=0.5 * k, b=2.0))
        # line-buffered: a reader of the running case sees the step without a flush
        assert (tmp_path / "t.csv").read_text().splitlines()[-1] == f"{k},{0.5 * k:.10g},2"
    w._file.write("4,2.0,")  # a crash in the middle of a row
    w._file.flush()
    ts = read_timeseries(tmp_path / "t.csv")
    np.testing.assert_array_equal(ts["step"], [1, 2, 3])
    np.testing.assert_array_equal(ts["a"], [0.5, 1.0, 1.5])
    w.close()
