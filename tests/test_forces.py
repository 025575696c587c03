"""The force of still water on a tank wall against rho g H^2 / 2."""

import numpy as np
import pytest

from snowmps.cases.tanks import hydrostatic
from snowmps.operators import as_period, as_volume
from snowmps.physics.forces import obstacle_forces
from snowmps.simulation import Simulation
from snowmps.state import Kind


def test_hydrostatic_force_on_a_side_wall():
    l0, H, W = 0.02, 0.4, 0.4
    case = hydrostatic(dim=2, spacing=l0, height=H, width=W, end_time=1.0)
    s = case.state
    right = (s.kind != Kind.MOVING) & (s.position[:, 0] > W) & (s.position[:, 2] > 0)
    s.tag[right] = 0
    samples = []

    def record(sim, info):
        if sim.time > 0.5:
            st, m = sim.state, sim.model
            nb = sim.work.neighbors
            f, peak = obstacle_forces(st.position, st.pressure, st.kind == Kind.MOVING, st.tag,
                                      nb.indptr, nb.indices, 1, m.re_density,
                                      m.lattice_density.n0, 2, m.particle_volume,
                                      as_period(None), as_volume(None))
            samples.append((f[0].copy(), peak[0]))

    Simulation(case, None, progress=False, callbacks=[record]).run()
    fx = np.mean([f[0] for f, _ in samples])
    exact = 1000 * 9.81 * H**2 / 2  # N per metre of width
    assert fx == pytest.approx(exact, rel=0.05)
    assert abs(np.mean([f[2] for f, _ in samples])) < 0.05 * exact
    assert np.mean([p for _, p in samples]) == pytest.approx(1000 * 9.81 * H, rel=0.15)


def test_runs_with_obstacles_write_forces(tmp_path):
    import csv

    from snowmps.cli import main

    out = tmp_path / "run"
    assert main(["run", "lab-stakes-0.04", "--spacing", "0.04", "--end-time", "0.02", "--quiet",
                 "--out", str(out)]) == 0
    rows = list(csv.DictReader(open(out / "obstacle_forces.csv")))
    assert rows and {r["obstacle"] for r in rows} == {"stakes"}
    assert (out / "figures" / "obstacle_forces.png").stat().st_size > 5_000
    table = list(csv.DictReader(open(out / "figures" / "obstacles.csv")))
    assert [r["obstacle"] for r in table] == ["stakes"]
    peak = max(float(r["F_N"]) for r in rows)
    assert float(table[0]["peak_force_N"]) == pytest.approx(peak, rel=1e-5)
    assert (out / "figures" / "deposit.png").stat().st_size > 5_000
    before = (out / "figures" / "deposit.png").stat().st_size
    assert main(["plot", str(out), "deposit", "--times", "0.01", "0.02"]) == 0
    assert (out / "figures" / "deposit.png").stat().st_size > 1.3 * before  # two more panels
    for suffix in ("pft", "pfv", "ppr", "deposit"):
        assert (out / "rasters" / f"lab-stakes-0.04_{suffix}.asc").is_file()
