"""Blow-up detection and particles leaving the domain."""

import json

import numpy as np
import pytest

from snowmps.cases.tanks import hydrostatic
from snowmps.output.timeseries import read_timeseries
from snowmps.simulation import Simulation, SimulationError
from snowmps.state import Kind


def _tank(**kw):
    return hydrostatic(dim=2, spacing=0.05, height=0.5, width=0.5, end_time=0.05, **kw)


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
    from snowmps import simulation
    from snowmps.cli import main

    def fail(self, info, speed):
        raise SimulationError("non-finite velocity at step 1, t = 0.001 s")

    monkeypatch.setattr(simulation.Simulation, "_check_step", fail)
    rc = main(["run", "dam-break", "--spacing", "0.05", "--end-time", "0.01", "--quiet",
               "--out", str(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 3 and "run failed: non-finite velocity at step 1" in err
    assert "Traceback" not in err
