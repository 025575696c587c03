"""Results people look at (issue 6): front curve, deposit volume, retained snow, compare,
animation, and the HTML report checked in a real headless browser."""

import json
import re

import numpy as np
import pytest

from snowmps.cli import main
from snowmps.output.timeseries import read_timeseries
from snowmps.scenario.terrain import read_dem


@pytest.fixture(scope="module")
def stopping_run(tmp_path_factory):
    """The improved model on the 2D slope with runout (l0 = 2 cm, 2.2 s): it deposits
    (measured: 47 of its 50 particles, the kinetic energy 2e-6 of its peak at 2.2 s). The
    deposition's last particles are chaotic in the round-off: with the bits of 2026-12-24
    (thread-count-independent dot products) a 1.8 s run still had 9 particles moving at
    1.4 % of the peak's kinetic energy, a 2.0 s run 6.8e-5, where the earlier bits had it
    at rest by 1.7 s; 2.2 s leaves a margin."""
    out = tmp_path_factory.mktemp("results") / "slope"
    assert main(["run", "slope-runout", "--spacing", "0.02", "--end-time", "2.2", "--quiet",
                 "--out", str(out)]) == 0
    return out


def test_front_is_monotone_while_the_snow_advances(stopping_run):
    ts = read_timeseries(stopping_run / "timeseries.csv")
    front = ts["front_m"]
    k = int(np.nanargmax(front))
    assert front[k] > front[0] + 0.5  # it did advance
    # up to the runout the front never falls back by more than one particle spacing
    assert (front[:k + 1] >= np.maximum.accumulate(front[:k + 1]) - 0.02).all()
    summary = json.loads((stopping_run / "summary.json").read_text())
    assert summary["results"]["runout_m"] == pytest.approx(front[k], rel=1e-9)
    assert summary["results"]["peak_speed_m_s"] == pytest.approx(ts["max_speed_m_s"].max())


def test_improved_model_deposits_and_conserves_snow(stopping_run):
    """The improved model leaves a deposit at rest, the mass balance closes in every row of
    timeseries.csv, and the summary has the totals."""
    ts = read_timeseries(stopping_run / "timeseries.csv")
    snow0 = ts["moving"][0] + ts["erodible"][0]
    total = ts["moving"] + ts["erodible"]
    assert snow0 == 50 and (total == snow0).all() and (ts["snow_total"] == snow0).all()
    assert (ts["moving"] == snow0 - ts["deposited_total"] + ts["eroded_total"]).all()
    assert (np.diff(ts["deposited_total"]) == ts["deposited"][1:]).all()
    mb = json.loads((stopping_run / "summary.json").read_text())["mass_balance"]
    assert mb["deposited_particles"] == ts["deposited_total"][-1] > 0
    assert ts["erodible"][-1] > 0.5 * total[0]  # most of the snow has come to rest
    assert ts["kinetic_energy_J"][-1] < 0.01 * ts["kinetic_energy_J"].max()


def test_deposit_volume_from_the_raster_matches_the_deposited_particles(stopping_run):
    summary = json.loads((stopping_run / "summary.json").read_text())
    l0 = summary["model"]["spacing"]
    final = np.load(stopping_run / "final_state.npz")
    deposited = (final["kind"] == 3) & final["mobilised"]
    assert deposited.sum() > 20
    volume = deposited.sum() * l0 ** 2  # 2D: m^3 per metre of width
    assert summary["rasters"]["deposit_volume_m3"] == pytest.approx(volume, rel=0.05)
    # the written raster itself, on the flat runout (cos = 1): depth x cell area
    raster = read_dem(stopping_run / "rasters" / "slope-runout_deposit.asc")
    toe = 1.0 * np.cos(np.radians(35.0))  # slope 1 m long at 35 degrees
    on_runout = raster.x > toe + raster.cellsize
    from_raster = np.nansum(raster.z[:, on_runout]) * raster.cellsize  # 1 m wide row
    x = final["position"][deposited, 0]
    assert from_raster == pytest.approx((x > toe + 1.5 * raster.cellsize).sum() * l0 ** 2,
                                        rel=0.05)


def test_snow_retained_upstream_of_an_obstacle(tmp_path):
    out = tmp_path / "stakes"
    assert main(["run", "lab-stakes-0.04", "--spacing", "0.02", "--end-time",
                 "0.05", "--quiet", "--no-figures", "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    o = summary["obstacles"]["stakes"]
    assert set(o) >= {"peak_force_N", "peak_pressure_Pa", "retained_mass_kg",
                      "passed_mass_kg", "face_m"}
    # after 0.05 s the snow is ~0.3 m down the 4.4 m slope: the stakes (upstream face at
    # x = 4.61 m) have felt no force and hold or let past nothing yet
    assert o["face_m"] == pytest.approx(4.61)
    assert o["peak_force_N"] == o["retained_mass_kg"] == o["passed_mass_kg"] == 0.0
    # put snow by hand on both sides of the stakes and recount (diagnostics.py)
    from snowmps.diagnostics import obstacle_retention
    from snowmps.state import Kind, ParticleState

    pos = np.array([[4.0, 0, 0], [4.5, 0, 0], [4.6, 0, 0], [4.7, 0, 0], [5.0, 0, 0]])
    kind = np.array([Kind.MOVING, Kind.MOVING, Kind.INNER_WALL, Kind.MOVING, Kind.MOVING],
                    np.int8)
    st = ParticleState.from_positions(pos, kind, np.zeros(5))
    st.tag = np.array([-1, -1, 0, -1, -1], np.int16)
    r = obstacle_retention(st, 1, [1.0, 0, 0], 2.0, toe=4.2)[0]
    assert r == {"face_m": 4.6, "retained_mass_kg": 2.0, "passed_mass_kg": 4.0}


def test_compare_overlays_runs_and_animation_is_a_gif(stopping_run, tmp_path):
    other = tmp_path / "short"
    assert main(["run", "slope-runout", "--spacing", "0.04", "--end-time", "0.5", "--quiet",
                 "--no-figures", "--out", str(other)]) == 0
    assert main(["compare", str(stopping_run), str(other), "--out", str(tmp_path / "c")]) == 0
    rows = (tmp_path / "c" / "compare_propagation.csv").read_text().splitlines()
    assert rows[0] == "run,time_s,front_m"
    assert {r.split(",")[0] for r in rows[1:]} == {"slope", "short"}
    assert (tmp_path / "c" / "compare_propagation.png").stat().st_size > 10_000
    assert main(["compare", str(tmp_path)]) == 2  # not a run folder
    gif = stopping_run / "figures" / "animation.gif"
    head = gif.read_bytes()[:6]
    assert head in (b"GIF87a", b"GIF89a")
    from PIL import Image

    with Image.open(gif) as im:
        # one per snapshot (every 0.1 s of 2.2 s: 23)
        assert im.n_frames == len(list(stopping_run.glob("particles_*.vtu"))) == 23


def test_report_loads_in_a_headless_browser_with_every_image(stopping_run, render):
    page = stopping_run / "report.html"  # written by snowmps run
    assert main(["report", str(stopping_run)]) == 0
    text = page.read_text()
    for heading in ("Scenario", "Main numbers", "Mass balance", "Figures", "Repeat this run"):
        assert f"<h2>{heading}</h2>" in text
    assert "Moving + erodible + removed = initial snow: <b>yes</b>" in text
    ok, total, sections = render(page)
    assert total >= 3 and ok == total and sections >= 5  # propagation, snapshots, animation
    # control: a broken image is seen as broken by the same check
    broken = page.with_name("broken.html")
    broken.write_text(re.sub(r'src="data:image/png;base64,[^"]{40}', 'src="data:image/png;base64,AAAA',
                             text, count=1))
    ok, total2, _ = render(broken)
    assert total2 == total and ok == total - 1


def test_runout_and_peaks_are_tracked_without_an_output_folder():
    from snowmps.cli import _scenario_case
    from snowmps.diagnostics import max_speed
    from snowmps.simulation import Simulation

    seen = []
    case = _scenario_case("lab-stakes-0.04", spacing=0.04, end_time=0.05)
    s = Simulation(case, None, progress=False,
                   callbacks=[lambda sim, info: seen.append((sim.propagation(),
                                                             max_speed(sim.state)))]).run()
    assert s["results"]["peak_speed_m_s"] >= s["final"]["max_speed_m_s"] > 0
    # no particle leaves this run, so the tracked peaks are the maxima over the steps
    front, speed = np.array(seen).T
    assert s["results"]["runout_m"] == np.nanmax(front) > 0.2
    assert s["results"]["peak_speed_m_s"] == speed.max()
