"""Blow-up detection and particles leaving the domain."""

import json

import numpy as np
import pytest

from snowmps.cases.tanks import hydrostatic
from snowmps.output.timeseries import read_timeseries
from snowmps.simulation import Simulation, SimulationError
from snowmps.state import Kind


def _tank(**kw):
    return hydrostatic(**{"dim": 2, "spacing": 0.05, "height": 0.5, "width": 0.5,
                          "end_time": 0.05, **kw})


def test_particle_leaving_the_domain_is_removed_and_counted(tmp_path):
    case = _tank()
    fluid = np.flatnonzero(case.state.kind == Kind.MOVING)
    case.state.position[fluid[0], 0] = 5.0  # far beside the tank
    n = len(fluid)
    summary = Simulation(case, tmp_path, progress=False, write_snapshots=False).run()
    ts = read_timeseries(tmp_path / "timeseries.csv")
    assert ts["removed"][0] == 1 and ts["removed_total"][-1] == 1
    assert (ts["moving"] + ts["erodible"] + ts["removed_total"] == n).all()
    assert summary["mass_balance"]["removed_particles"] == {"moving": 1}


def test_unconverged_solve_stops_the_run_unless_allowed(tmp_path):
    case = _tank(solver="jacobi-cg", solver_rtol=1e-14, solver_maxiter=1)
    with pytest.raises(SimulationError, match="pressure solve did not converge at step 1"):
        Simulation(case, tmp_path / "a", progress=False).run()
    status = json.loads((tmp_path / "a" / "summary.json").read_text())["status"]
    assert status.startswith("failed")
    case = _tank(solver="jacobi-cg", solver_rtol=1e-14, solver_maxiter=1)
    s = Simulation(case, tmp_path / "b", progress=False, allow_unconverged=True).run()
    assert s["mass_balance"]["unconverged_solves"] == s["steps"] > 0


def test_runaway_particles_stop_the_run_with_a_message(tmp_path):
    case = _tank()
    case.state.velocity[case.state.kind == Kind.MOVING, 0] = 50.0  # 50 m/s in a 0.5 m tank
    sim = Simulation(case, tmp_path, progress=False, max_step_fraction=0.3)
    with pytest.raises(SimulationError, match=r"moved .* l0 in one step at step 1"):
        sim.run()


def test_cli_reports_a_failed_run_in_one_line(tmp_path, capsys, monkeypatch):
    from snowmps import checks
    from snowmps.cli import main

    def fail(self, sim, info):
        raise SimulationError("non-finite velocity at step 1, t = 0.001 s")

    monkeypatch.setattr(checks.FiniteCheck, "__call__", fail)
    rc = main(["run", "dam-break", "--spacing", "0.05", "--end-time", "0.01", "--quiet",
               "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 3 and "run failed: non-finite velocity at step 1" in err
    assert "Traceback" not in err


def test_energy_growth_without_a_source_stops_the_run(tmp_path):
    from snowmps.cases import build

    case = build("dam-break", dim=2, spacing=0.02, end_time=0.3, courant=0.2)

    def kick(sim, info):  # an energy source the physics does not have
        if sim.steps == 30:
            sim.state.velocity[sim.state.kind == Kind.MOVING] *= 1.5

    sim = Simulation(case, tmp_path, progress=False, callbacks=[kick])
    with pytest.raises(SimulationError, match="energy grew without a source at step 31"):
        sim.run()
    # the same run without the kick: E_k - W_g only falls (the check's premise)
    case = build("dam-break", dim=2, spacing=0.02, end_time=0.3, courant=0.2)
    sim = Simulation(case, tmp_path / "ok", progress=False, write_snapshots=False)
    sim.run()
    ts = read_timeseries(tmp_path / "ok" / "timeseries.csv")
    assert ts["energy_growth_J"].max() < 0.01 * sim.energy_scale()
    assert ts["gravity_work_J"][-1] > 0.5 * ts["kinetic_energy_J"].max()


def test_memory_estimate_matches_built_cases_and_rejects_too_fine_spacing(monkeypatch, capsys):
    from snowmps.cli import main
    from snowmps.scenario import load_scenario, scenario_path
    from snowmps.scenario.build import build_case
    from snowmps.scenario.load import parse_scenario
    from snowmps.scenario.resources import estimate_particles

    for name, change in (("lab-slope-only", {"spacing_m": 0.03}),
                         ("lab-slope-only", {"spacing_m": 0.03, "dim": 2}),
                         ("field-parabola", {}),
                         ("lab-stakes-0.02", {"spacing_m": 0.02})):
        sc = parse_scenario({**load_scenario(name).model_dump(mode="json", exclude_none=True),
                             **change}, name)
        est = estimate_particles(sc, scenario_path(name).parent)
        built = build_case(sc, scenario_path(name).parent).state.size
        assert abs(est["total"] - built) < 0.2 * built, (name, change, est, built)
    monkeypatch.setenv("SNOWMPS_MEMORY_LIMIT_MIB", "100")
    rc = main(["check", "lab-slope-only"])
    err = capsys.readouterr().err
    assert rc == 2 and "spacing_m = 0.01 m needs about" in err and "GiB is available" in err
    suggested = float(err.split("use spacing_m >= ")[1].split(" m")[0])
    capsys.readouterr()
    assert main(["check", "lab-slope-only", "--spacing", f"{suggested * 1.05:.4f}"]) == 0


def test_full_disk_is_an_error_before_the_run(tmp_path, monkeypatch, capsys):
    import shutil

    from snowmps.cli import main
    from snowmps.output import disk

    monkeypatch.setattr(disk.shutil, "disk_usage",
                        lambda p: shutil._ntuple_diskusage(10**9, 10**9 - 10**5, 10**5))
    rc = main(["run", "dam-break", "--spacing", "0.05", "--end-time", "0.05", "--quiet",
               "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 2 and "MiB is free" in err and "Traceback" not in err
    assert not (tmp_path / "timeseries.csv").exists()


def test_disk_full_during_the_run_keeps_the_checkpoint_and_resumes_bitwise(tmp_path,
                                                                           monkeypatch):
    import errno

    from snowmps.output import vtu

    def run(out):
        case = _tank(end_time=0.3)
        sim = Simulation(case, out, progress=False, output_interval=0.02,
                         checkpoint_interval=0.1)
        return sim.run()

    run(tmp_path / "a")
    write = vtu.SnapshotSeries.write
    calls = {"n": 0}

    def full(self, t, state):
        calls["n"] += 1
        if calls["n"] == 9:  # t = 0.16 s, after the checkpoint at 0.1 s
            raise OSError(errno.ENOSPC, "No space left on device", "particles_00008.vtu")
        return write(self, t, state)

    monkeypatch.setattr(vtu.SnapshotSeries, "write", full)
    with pytest.raises(SimulationError, match="writing the output failed .*No space left"):
        run(tmp_path / "b")
    monkeypatch.setattr(vtu.SnapshotSeries, "write", write)
    assert json.loads((tmp_path / "b" / "summary.json").read_text())["status"].startswith(
        "failed")
    sim = Simulation.resume(tmp_path / "b", progress=False)
    assert sim.steps > 0
    sim.run()
    fa, fb = np.load(tmp_path / "a" / "final_state.npz"), np.load(tmp_path / "b" /
                                                                 "final_state.npz")
    for k in fa.files:
        assert np.array_equal(fa[k], fb[k]), k
    rows = [(tmp_path / d / "timeseries.csv").read_text().splitlines() for d in "ab"]
    assert [r.rsplit(",", 1)[0] for r in rows[0]] == [r.rsplit(",", 1)[0] for r in rows[1]]


def test_a_row_cut_short_is_dropped_on_resume(tmp_path):
    from snowmps.output.timeseries import TimeseriesWriter

    w = TimeseriesWriter(tmp_path / "t.csv", columns=("step", "a", "b"))
    for k in range(1, 4):
        w.write(dict(step=k, a=1.0, b=2.0))
    w.close()
    with open(tmp_path / "t.csv", "a") as f:
        f.write("1")  # step 12.. cut short by a full disk: reads as step 1
    w = TimeseriesWriter(tmp_path / "t.csv", resume_after_step=3, columns=("step", "a", "b"))
    w.write(dict(step=4, a=1.0, b=2.0))
    w.close()
    lines = (tmp_path / "t.csv").read_text().splitlines()
    assert [ln.split(",")[0] for ln in lines] == ["step", "1", "2", "3", "4"]


def test_injected_nan_stops_the_run_naming_step_time_and_field(tmp_path):
    case = _tank(end_time=0.05)

    def poison(sim, info):
        if sim.steps == 5:
            sim.state.velocity[np.flatnonzero(sim.state.kind == Kind.MOVING)[3], 2] = np.nan

    sim = Simulation(case, tmp_path, progress=False, callbacks=[poison],
                     checkpoint_interval=0.002)
    with pytest.raises(SimulationError, match=r"non-finite .*velocity.* at step 6, t = "):
        sim.run()
    assert json.loads((tmp_path / "summary.json").read_text())["status"].startswith(
        "failed: non-finite")
    # the last good checkpoint is kept and resumes (to the same failure: it is in the data)
    ckpts = sorted((tmp_path / "checkpoints").glob("checkpoint_*.pkl"))
    assert ckpts and int(ckpts[-1].stem.split("_")[1]) <= 5


def test_no_leak_through_the_floor_at_a_20_m_s_impact():
    """A water slab thrown at the floor at 20 m/s (2D, l0 = 1 cm): no particle gets below the
    wall surface: the plain four-layer walls with collision handling do not leak (the dense
    face of the paper's Fig. 3, tests/test_dense_walls.py, is a margin beyond that)."""
    case = hydrostatic(dim=2, spacing=0.01, height=0.1, width=0.3, end_time=0.02,
                       freeboard=30)
    st = case.state
    fluid = st.kind == Kind.MOVING
    st.position[fluid, 2] += 0.05
    st.velocity[fluid, 2] = -20.0
    sim = Simulation(case, None, progress=False)
    sim.run()
    z = st.position[st.kind == Kind.MOVING, 2]
    assert len(z) == fluid.sum() and sim.removed_total["moving"] == 0
    assert z.min() > 0.0  # the floor's surface is z = 0
    assert sim.peak_speed >= 20.0
