"""Ensembles: the file's schema and expansion, members run as Dask tasks on a local cluster
and on a scheduler started as separate processes, the skip rule, and the aggregation."""

import contextlib
import csv
import io
import json
import os
import socket
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest

from snowmps.cli import main
from snowmps.ensemble.aggregate import common_grid, exceedance_rasters, read_raster, resample
from snowmps.ensemble.expand import expand, member_id
from snowmps.ensemble.run import cores
from snowmps.output.record import scenario_toml as dumps
from snowmps.output.rasters import Grid, write_asc, write_tif
from snowmps.scenario import ScenarioError, load_scenario

# a 2D lab chute at l0 = 0.05 m: 548 particles, 15 steps
TINY = """
[ensemble]
name = "tiny"
base = "lab-slope-only"
set = { dim = 2, spacing_m = 0.05, end_time_s = 0.03 }
"""
DISTANCES = """
[[ensemble.vary]]
field = "release.0.distance_from_top_m"
values = [{}]
"""
# 5.3 m + the 0.3 m block is beyond the 5.4 m slope: valid for the schema, fails at build
GOOD, FAILING = [0.0, 0.2], 5.3


def _file(folder: Path, text: str, name: str = "e.toml") -> Path:
    path = folder / name
    path.write_text(text)
    return path


def _vary(field, kind):
    return f'\n[[ensemble.vary]]\nfield = "{field}"\n{kind}\n'


@pytest.mark.parametrize("extra, where", [
    (_vary("snow.friction_angle_deg", "values = [20.0]\nrange = {start = 1.0, stop = 2.0, "
           "num = 2}"), "ensemble.vary.0: Value error, give exactly one"),
    (_vary("snow.friction_angle_deg", "range = {start = 1.0, stop = 2.0, num = 0}"),
     "ensemble.vary.0.range.num"),
    (_vary("snow.friction angle", "values = [1.0]"), "ensemble.vary.0.field"),
    (_vary("snow.adhesive_force_pa", "sample = {low = 10.0, high = 0.0}"),
     "ensemble.vary.0.sample"),
    (_vary("snow.adhesive_force_pa", "sample = {low = 0.0, high = 10.0}"), "ensemble.sampling"),
    ("\n[ensemble.sampling]\nn = 2\nseed = 1\n", "ensemble.sampling"),
    (_vary("release.3.thickness_m", "values = [0.1]"), "ensemble.vary.0.field: release.3"),
    (_vary("snow.friction_angle_deg", "values = [20.0]")
     + _vary("snow.friction_angle_deg", "values = [24.0]"), "ensemble.vary.1.field"),
    (_vary("snow.friction_angle_deg", "values = [20.0, 95.0]"),
     "member 1 (snow.friction_angle_deg=95): snow.friction_angle_deg"),
    (_vary("snow.frictoin_angle_deg", "values = [20.0]"), "snow.frictoin_angle_deg: unknown"),
    ('\n[[ensemble.releases]]\nname = "a"\nrelease = [{type = "box", length_m = -1.0, '
     'thickness_m = 0.1}]\n', "ensemble.releases.0.release.0.length_m"),
    ("vray = 1\n", "ensemble.vray: unknown key"),
])
def test_errors_name_the_field(tmp_path, extra, where):
    path = _file(tmp_path, TINY + extra)
    with pytest.raises(ScenarioError) as e:
        expand(path)
    assert where in str(e.value) and "\n" not in str(e.value)


def test_bad_ensembles_exit_2_with_one_line(tmp_path, capsys):
    bad = _file(tmp_path, TINY.replace('base = "lab-slope-only"', 'base = "no-such"'))
    assert main(["check", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "no-such" in err and "Traceback" not in err and err.count("\n") == 1
    failing = _file(tmp_path, TINY + DISTANCES.format(FAILING), "f.toml")
    assert main(["check", str(failing)]) == 2  # check builds every member
    assert "member 0" in capsys.readouterr().err
    assert main(["ensemble", str(bad), "--out", str(tmp_path / "o")]) == 2
    capsys.readouterr()
    assert main(["report", str(tmp_path)]) == 2  # neither a run nor an ensemble folder
    assert "not a run folder" in capsys.readouterr().err


def test_check_prints_members_and_cost(capsys):
    assert main(["check", "lab-friction-sweep"]) == 0  # the shipped example
    out = capsys.readouterr().out
    assert "valid ensemble 'lab-friction-sweep': 24 members (2 release options x 3 " \
           "factorial x 4 samples)" in out
    info = json.loads(out.strip().splitlines()[-1])
    rows = info["per_member"]
    assert len(rows) == 24 and all(r["particles"] > 10_000 and r["steps"] > 1000 for r in rows)
    assert info["particle_steps"] == sum(r["particles"] * r["steps"] for r in rows)


SWEEP = TINY + _vary("snow.friction_angle_deg", "values = [20.0, 24.0, 28.0]") + _vary(
    "release.0.thickness_m", "range = {start = 0.05, stop = 0.15, num = 2}") + _vary(
    "snow.adhesive_force_pa", "sample = {low = 0.0, high = 50.0}") + """
[ensemble.sampling]
method = "latin_hypercube"
n = 5
seed = 3

[[ensemble.releases]]
name = "top"
release = [{ type = "box", length_m = 0.3, thickness_m = 0.1 }]

[[ensemble.releases]]
name = "lower"
release = [{ type = "box", distance_from_top_m = 1.0, length_m = 0.4, thickness_m = 0.1 }]
"""


def test_expansion_is_a_factorial_product_crossed_with_seeded_samples(tmp_path):
    plan = expand(_file(tmp_path, SWEEP))
    assert plan.shape == dict(releases=2, factorial=3 * 2, samples=5)
    assert len(plan.members) == 60 and len({m.id for m in plan.members}) == 60
    assert plan.parameters == ["release", "snow.friction_angle_deg", "release.0.thickness_m",
                               "snow.adhesive_force_pa"]
    m = plan.members[0]
    assert m.parameters["release"] == "top" and m.parameters["snow.friction_angle_deg"] == 20.0
    assert m.scenario.release[0].thickness_m == 0.05 and m.scenario.dim == 2
    last = plan.members[-1]
    assert last.parameters["release"] == "lower" and last.scenario.release[0].length_m == 0.4
    assert last.scenario.release[0].thickness_m == 0.15  # varied in the release option too
    # the same 5 sample points for every combination; a Latin hypercube: one per fifth
    samples = [m.parameters["snow.adhesive_force_pa"] for m in plan.members]
    assert all(samples[k:k + 5] == samples[:5] for k in range(0, 60, 5))
    assert sorted(int(x / 10.0) for x in samples[:5]) == [0, 1, 2, 3, 4]
    assert [m.scenario.snow.adhesive_force_pa for m in plan.members] == samples
    # seeded: the same file gives the same members, another seed other samples
    again = expand(_file(tmp_path, SWEEP, "again.toml"))
    assert [m.id for m in again.members] == [m.id for m in plan.members]
    other = expand(_file(tmp_path, SWEEP.replace("seed = 3", "seed = 4"), "other.toml"))
    assert [m.parameters["snow.adhesive_force_pa"] for m in other.members[:5]] != samples[:5]
    mc = expand(_file(tmp_path, SWEEP.replace("latin_hypercube", "monte_carlo"), "mc.toml"))
    mc_samples = [m.parameters["snow.adhesive_force_pa"] for m in mc.members[:5]]
    assert all(0.0 <= x < 50.0 for x in mc_samples) and mc_samples != samples[:5]


def test_member_id_is_the_hash_of_the_resolved_scenario(tmp_path):
    fixed = expand(_file(tmp_path, TINY.replace(
        "end_time_s = 0.03", "end_time_s = 0.03, snow = { friction_angle_deg = 24 }"), "a.toml"))
    varied = expand(_file(tmp_path, TINY + _vary("snow.friction_angle_deg", "values = [20, 24]"),
                          "b.toml"))
    # the same physics, reached through set or through vary (24 or 24.0): the same id
    assert fixed.members[0].id == varied.members[1].id != varied.members[0].id
    # the member's scenario file reads back to the same scenario, hence the same id
    text = dumps(varied.members[1].scenario_data())
    sc = load_scenario(_file(tmp_path, text, "member.toml"))
    assert sc == varied.members[1].scenario and member_id(sc) == varied.members[1].id


def test_toml_writer_round_trips_scenario_values():
    data = {"name": "x", "dim": 3, "spacing_m": 0.1 + 0.2, "flag": True, "text": 'a "q" é\n',
            "terrain": {"type": "dem", "path": "/a b/dem.asc", "extent_m": [0.0, 1e-8, 2.5e16,
                                                                            -3.0]},
            "release": [{"type": "polygon", "coordinates_m": [[0.0, 1.0], [2.0, 3.0]]},
                        {"type": "box", "length_m": 1.0}], "obstacles": []}
    assert tomllib.loads(dumps(data, header="a\nb")) == data


def _run_cli(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        rc = main(argv)
    return rc, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    """Three members on a local cluster of two worker processes; member 2 fails."""
    folder = tmp_path_factory.mktemp("local")
    path = _file(folder, TINY + DISTANCES.format(", ".join(map(str, GOOD + [FAILING]))))
    out = folder / "out"
    rc, stdout, stderr = _run_cli(["ensemble", str(path), "--out", str(out), "--workers", "2",
                                   "--threads", "1"])
    return dict(path=path, out=out, rc=rc, stdout=stdout, stderr=stderr,
                record=json.loads((out / "ensemble.json").read_text()))


def _members(rec, status):
    return [m for m in rec["members"] if m["status"] == status]


def _timeseries_without_wall_clock(path):
    rows = list(csv.reader(open(path)))
    keep = [k for k, name in enumerate(rows[0]) if name != "wall_seconds"]
    return [[r[k] for k in keep] for r in rows]


def _assert_same_results(a: Path, b: Path):
    fa, fb = np.load(a / "final_state.npz"), np.load(b / "final_state.npz")
    assert fa.files == fb.files
    for k in fa.files:
        assert np.array_equal(fa[k], fb[k]), k
    assert _timeseries_without_wall_clock(a / "timeseries.csv") == \
        _timeseries_without_wall_clock(b / "timeseries.csv")
    for raster in sorted((a / "rasters").glob("*.asc")):
        assert raster.read_text() == (b / "rasters" / raster.name).read_text()


def test_local_cluster_members_equal_snowmps_run_and_a_failure_is_reported(local_run,
                                                                           tmp_path):
    import numba

    rec = local_run["record"]
    assert local_run["rc"] == 3  # a member failed
    assert rec["cluster"] == dict(scheduler="local", workers=2, threads=1)
    assert rec["counts"] == dict(finished=2, skipped=0, failed=1, pending=0)
    failed = _members(rec, "failed")
    assert failed[0]["parameters"] == {"release.0.distance_from_top_m": FAILING}
    assert "beyond the slope" in failed[0]["error"]
    assert "beyond the slope" in local_run["stderr"]  # reported as it happened
    assert "2/3 done (0 skipped), 0 running, 1 failed, 0 queued" in local_run["stderr"]
    workers = {m["worker"] for m in _members(rec, "finished")}
    assert all(w.startswith("tcp://127.0.0.1:") for w in workers)
    table = list(csv.DictReader(open(local_run["out"] / "members.csv")))
    assert [r["status"] for r in table] == ["finished", "finished", "failed"]
    assert "beyond the slope" in table[2]["error"] and table[2]["runout_m"] == ""
    assert all(float(r["runout_m"]) > 0 and float(r["peak_speed_m_s"]) > 0 for r in table[:2])
    for r in table[:2]:  # the table's outputs are the member's own summary.json numbers
        summary = json.loads((local_run["out"] / "members" / r["id"] / "summary.json")
                             .read_text())
        assert int(r["steps"]) == summary["steps"]
        for k in ("runout_m", "peak_speed_m_s"):
            assert float(r[k]) == pytest.approx(summary["results"][k], rel=1e-7), k
    for name in ("exceedance/pft_gt_0.1.asc", "figures/exceedance_pft.png",
                 "figures/sensitivity.png"):
        assert (local_run["out"] / name).is_file(), name
    # two finished members: each cell is exceeded by none, one or both of them
    _, p = read_raster(local_run["out"] / "exceedance" / "pft_gt_0.1.asc")
    assert set(np.unique(p)) <= {0.0, 0.5, 1.0} and p.max() > 0
    assert "failed members" in local_run["stdout"]
    # each finished member, run alone with `snowmps run` on its scenario file at the same
    # numba thread count, gives the same bits
    before = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        for m in _members(rec, "finished"):
            assert m["threads"] == 1
            solo = tmp_path / m["id"]
            rc, _, _ = _run_cli(["run", f"{m['folder']}/scenario.toml", "--out", str(solo),
                                 "--quiet", "--no-figures"])
            assert rc == 0
            _assert_same_results(Path(m["folder"]), solo)
    finally:
        numba.set_num_threads(before)


def test_rerun_recomputes_no_complete_member(local_run):
    out = local_run["out"]
    done = [Path(m["folder"]) for m in _members(local_run["record"], "finished")]
    stamps = {p: [(p / f).stat().st_mtime_ns for f in ("summary.json", "final_state.npz",
                                                       "timeseries.csv")] for p in done}
    rc, stdout, stderr = _run_cli(["ensemble", str(local_run["path"]), "--out", str(out),
                                   "--workers", "2", "--threads", "1"])
    assert rc == 3  # the failed member is retried, and fails again
    assert "3 members, 2 complete (skipped), 1 to run" in stderr
    rec = json.loads((out / "ensemble.json").read_text())
    assert rec["counts"] == dict(finished=0, skipped=2, failed=1, pending=0)
    assert all(m["threads"] == 1 for m in _members(rec, "skipped"))  # from member.json
    assert {p: [(p / f).stat().st_mtime_ns for f in ("summary.json", "final_state.npz",
                                                     "timeseries.csv")] for p in done} == stamps
    assert "2 finished (2 complete from an earlier run, skipped), 1 failed" in stdout
    rc, report, _ = _run_cli(["report", str(out)])
    assert rc == 0 and "skipped" in report and "beyond the slope" in report
    page = (out / "report.html").read_text()
    assert "<h2>Members</h2>" in page and "<h2>Failed members</h2>" in page
    assert "beyond the slope" in page and page.count("data:image/png;base64,") >= 3


def test_ensemble_report_renders_in_a_headless_browser(local_run, render):
    assert _run_cli(["report", str(local_run["out"])])[0] == 0
    ok, total, sections = render(local_run["out"] / "report.html")
    assert total >= 3 and ok == total and sections >= 4


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@contextlib.contextmanager
def _dask_processes(port):
    """`dask scheduler` and `dask worker` as separate processes on loopback."""
    from distributed import Client

    dask = str(Path(sys.executable).parent / "dask")
    env = {**os.environ, "NUMBA_NUM_THREADS": "1"}
    addr = f"tcp://127.0.0.1:{port}"
    procs = [subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], env=env, stderr=subprocess.DEVNULL)]
    try:
        procs.append(subprocess.Popen([dask, "worker", addr, "--nworkers", "1", "--nthreads",
                                       "1", "--no-dashboard", "--host", "127.0.0.1"], env=env,
                                      stderr=subprocess.DEVNULL))
        deadline = time.time() + 60
        while True:
            try:
                with Client(addr, timeout="5s") as c:
                    c.wait_for_workers(1, timeout=60)
                    worker = list(c.scheduler_info()["workers"])[0]
                break
            except OSError:
                if time.time() > deadline:
                    raise
                time.sleep(0.5)
        yield addr, worker
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in reversed(procs):
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def test_a_separate_scheduler_runs_the_same_code_path(local_run, tmp_path):
    path = _file(tmp_path, TINY + DISTANCES.format(", ".join(map(str, GOOD))))
    out = tmp_path / "out"
    with _dask_processes(_free_port()) as (addr, worker):
        rc, stdout, stderr = _run_cli(["ensemble", str(path), "--out", str(out),
                                       "--scheduler", addr])
        assert rc == 0, stderr
        rec = json.loads((out / "ensemble.json").read_text())
        assert rec["cluster"]["scheduler"] == addr and rec["counts"]["finished"] == 2
        assert {m["worker"] for m in rec["members"]} == {worker}  # the separate process
        # threads: the machine's cores over its one worker process, capped by the worker's
        # NUMBA_NUM_THREADS = 1 (as on the local cluster, for the same bits)
        assert rec["cluster"]["threads"] == {"127.0.0.1": cores()}
        assert [m["threads"] for m in rec["members"]] == [1, 1]
        # the same members as on the local cluster (same ids), bit for bit
        local = {m["id"]: Path(m["folder"]) for m in _members(local_run["record"], "finished")}
        assert {m["id"] for m in rec["members"]} == set(local)
        for m in rec["members"]:
            _assert_same_results(Path(m["folder"]), local[m["id"]])
        stamp = (out / "members" / rec["members"][0]["id"] / "summary.json").stat().st_mtime_ns
        rc, _, stderr = _run_cli(["ensemble", str(path), "--out", str(out), "--scheduler", addr])
        assert rc == 0 and "2 complete (skipped), 0 to run" in stderr
        assert (out / "members" / rec["members"][0]["id"] / "summary.json"
                ).stat().st_mtime_ns == stamp


def _synthetic_member(folder: Path, grid: Grid, values: dict, tif: bool) -> dict:
    for field, v in values.items():
        write_asc(folder / "rasters" / f"case_{field}.asc", grid, v)
        if tif:
            write_tif(folder / "rasters" / f"case_{field}.tif", grid, v)
    return dict(folder=str(folder))


def test_exceedance_is_the_fraction_of_finished_members_above_the_threshold(tmp_path, rng):
    import rasterio

    grid = Grid(2_600_000.0, 1_200_000.0, 5.0, 4, 3, "EPSG:2056")
    members, stacks = [], {"pft": [], "pfv": [], "ppr": []}
    for k in range(5):
        values = {f: rng.uniform(0, 2, (3, 4)).round(3) for f in stacks}
        status = "failed" if k == 4 else "finished" if k % 2 else "skipped"
        if status == "failed":  # a failed member's rasters (if any) must not count
            values = {f: np.full((3, 4), 9.0) for f in stacks}
        else:
            for f in stacks:
                stacks[f].append(values[f])
        m = _synthetic_member(tmp_path / f"m{k}", grid, values, tif=True)
        members.append(dict(m, status=status))
    rec = dict(members=members, thresholds=dict(pft_m=[0.5, 1.5], pfv_m_s=[1.0], ppr_kpa=[]))
    written = exceedance_rasters(rec, tmp_path / "ens")
    assert [(w["field"], w["threshold"]) for w in written] == [("pft", 0.5), ("pft", 1.5),
                                                               ("pfv", 1.0)]
    for w in written:
        g, p = read_raster(Path(w["asc"]))
        count = np.zeros((3, 4))
        for v in stacks[w["field"]]:  # the hand count
            for j in range(3):
                for i in range(4):
                    count[j, i] += v[j, i] > w["threshold"]
        assert w["members"] == 4 and ((p >= 0) & (p <= 1)).all()
        assert np.allclose(p, count / 4, atol=1e-6)
        assert (g.x0, g.y0, g.cellsize, g.nx, g.ny, g.crs) == (
            grid.x0, grid.y0, grid.cellsize, grid.nx, grid.ny, "EPSG:2056")
        with rasterio.open(w["tif"]) as src, rasterio.open(
                tmp_path / "m0" / "rasters" / "case_pft.tif") as ref:
            assert src.transform == ref.transform and src.crs == ref.crs
            assert np.array_equal(src.read(1)[::-1], count / 4)


def test_members_on_different_grids_are_sampled_onto_the_finest():
    fine = Grid(0.0, -0.5, 1.0, 4, 1)
    coarse = Grid(0.0, -1.0, 2.0, 3, 1)  # 2D profiles: one row, cells twice as long
    g = common_grid([fine, coarse])
    assert (g.x0, g.cellsize, g.nx, g.ny) == (0.0, 1.0, 6, 1)
    assert resample(coarse, np.array([[1.0, 2.0, 3.0]]), g).tolist() == [[1, 1, 2, 2, 3, 3]]
    assert resample(fine, np.array([[1.0, 2.0, 3.0, 4.0]]), g).tolist() == [[1, 2, 3, 4, 0, 0]]


def test_set_merges_tables_and_edits_list_items(tmp_path):
    text = TINY.replace('set = { dim = 2, spacing_m = 0.05, end_time_s = 0.03 }', "") + """
[ensemble.set]
dim = 2
spacing_m = 0.05
end_time_s = 0.03
snow.friction_angle_deg = 30.0
release.0.thickness_m = 0.2
"""
    sc = expand(_file(tmp_path, text)).members[0].scenario
    assert (sc.snow.friction_angle_deg, sc.snow.density_kg_m3) == (30.0, 200.0)  # merged
    assert (sc.release[0].thickness_m, sc.release[0].length_m) == (0.2, 0.3)
    with pytest.raises(ScenarioError, match=r"ensemble\.set\.release\.1: no item 1"):
        expand(_file(tmp_path, text.replace("release.0", "release.1"), "bad.toml"))


def test_huge_factorial_is_refused_quickly(tmp_path):
    """4 ranges of 65,536 values: 1.8e19 members (an int64 product would wrap to 0)."""
    text = TINY + "".join(_vary(f, "range = {start = 0.01, stop = 0.02, num = 65536}")
                          for f in ("snow.friction_angle_deg", "snow.adhesive_force_pa",
                                    "snow.density_kg_m3", "release.0.thickness_m"))
    with pytest.raises(ScenarioError, match="more than"):
        expand(_file(tmp_path, text))


def test_range_and_list_of_the_same_values_give_the_same_ids(tmp_path):
    a = expand(_file(tmp_path, TINY + _vary("snow.friction_angle_deg",
                                            "range = {start = 0.0, stop = 1.0, num = 11}"), "a.toml"))
    b = expand(_file(tmp_path, TINY + _vary("snow.friction_angle_deg", "values = [0.3]"),
                     "b.toml"))
    assert a.members[3].id == b.members[0].id
