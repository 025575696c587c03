"""The dense wall face of Saito et al. (2012), Fig. 3 (``wall_refinement = 2``): guards at l0/2
along the wall face that stop snow getting close to the face, and that change no MPS sum."""

import copy
import tomllib

import numpy as np
import pytest

from snowmps.cases.tanks import hydrostatic
from snowmps.neighbors import build_neighbor_csr
from snowmps.operators import as_period, as_volume, number_density
from snowmps.physics.pressure import assemble_ppe
from snowmps.physics.surface import detect_free_surface
from snowmps.scenario import ScenarioError
from snowmps.scenario.build import build_case
from snowmps.scenario.load import parse_scenario, scenario_path
from snowmps.scenario.resources import estimate_particles
from snowmps.simulation import Simulation
from snowmps.state import Kind
from snowmps.validate.wall_leak import impact


def _guards(state):
    return state.relative_volume == 0.0


def test_the_face_becomes_the_half_spacing_lattice():
    l0, w = 0.02, 0.2
    n = int(round(w / l0))
    case = hydrostatic(dim=3, spacing=l0, height=0.1, width=w, wall_refinement=2)
    s = case.state
    g = _guards(s)
    assert (s.kind[g] == Kind.DUMMY_WALL).all() and (s.pressure[g] == 0).all()
    face = (s.kind == Kind.INNER_WALL) & (s.wall_depth < l0)
    pts = s.position[face | g]
    q = 0.25 * l0  # strictly inside the container's plan, beyond rounding
    floor = (np.isclose(pts[:, 2], -0.5 * l0) & (pts[:, 0] > q) & (pts[:, 0] < w - q)
             & (pts[:, 1] > q) & (pts[:, 1] < w - q))
    xy = np.round(pts[floor, :2] / (0.5 * l0) - 1.0).astype(int)  # 0 .. 2n - 2
    assert len(xy) == (2 * n - 1) ** 2  # every point of the l0/2 lattice on the floor, once
    assert len(np.unique(xy, axis=0)) == len(xy) and xy.min() == 0 and xy.max() == 2 * n - 2
    # no guard inside the container (where the water is) or inside an inside corner
    gp = s.position[g]
    inside = ((gp[:, 0] > 0) & (gp[:, 0] < w) & (gp[:, 1] > 0) & (gp[:, 1] < w)
              & (gp[:, 2] > 0))
    assert not inside.any()
    # 2D: one guard between every two neighbours of the open face chain
    s2 = hydrostatic(dim=2, spacing=l0, height=0.1, width=w, wall_refinement=2).state
    face2 = (s2.kind == Kind.INNER_WALL) & (s2.wall_depth < l0)
    assert _guards(s2).sum() == face2.sum() - 1


def test_guards_change_no_mps_sum():
    plain = hydrostatic(dim=3, spacing=0.025, height=0.2, width=0.2).state
    dense = hydrostatic(dim=3, spacing=0.025, height=0.2, width=0.2, wall_refinement=2)
    m, s = dense.model, dense.state
    assert s.size > plain.size and np.array_equal(s.position[:plain.size], plain.position)
    for st in (plain, s):
        ip, ix = build_neighbor_csr(st.position, m.re_laplacian)
        every = np.ones(st.size, bool)
        st.number_density, count = number_density(st.position, ip, ix, every, every,
                                                  m.re_density, as_period(None), st.volumes)
        st.count = count
    k = plain.size
    assert np.array_equal(s.number_density[:k][plain.kind == Kind.MOVING],
                          plain.number_density[plain.kind == Kind.MOVING])
    assert np.array_equal(s.count[:k], plain.count)


def test_ppe_with_particle_volumes_stays_symmetric():
    case = hydrostatic(dim=2, spacing=0.05, height=0.5, width=0.5)
    m, s = case.model, case.state
    rng = np.random.default_rng(3)
    vol = np.where(s.kind == Kind.MOVING, 1.0, rng.uniform(0.25, 1.0, s.size))
    ip, ix = build_neighbor_csr(s.position, m.re_laplacian)
    has_p = s.kind != Kind.DUMMY_WALL
    nd, cnt = number_density(s.position, ip, ix, has_p, np.ones(s.size, bool), m.re_density,
                             as_period(None), as_volume(vol))
    ld, ll = m.lattice_density, m.lattice_laplacian
    surf = detect_free_surface(nd, cnt, has_p, ld.n0, ld.count, 0.97, 0.85)
    src = np.where(has_p, -1e5, 0.0)
    a, b, rows, _ = assemble_ppe(s.position, ip, ix, has_p, surf, nd, src, re_lap=m.re_laplacian,
                                 n0_lap=ll.n0, lam=ll.lam, dim=2, volume=vol)
    assert abs(a - a.T).max() < 1e-12 * abs(a).max()
    a1, b1, _, _ = assemble_ppe(s.position, ip, ix, has_p, surf, nd, src, re_lap=m.re_laplacian,
                                n0_lap=ll.n0, lam=ll.lam, dim=2)
    assert abs(a1 - a1.T).max() < 1e-12 * abs(a1).max()
    assert not np.allclose(a.toarray(), a1.toarray())  # the volumes do enter
    np.testing.assert_allclose(b, b1 * vol[rows])


def test_dense_face_keeps_an_oblique_impact_off_the_wall():
    """Measured: the plain face lets particles down to 0.23 l0 above it (between its
    particles), the dense one to 0.43 l0; neither leaks (docs/numerics.md)."""
    plain, dense = impact(3, 1, 50.0, 45.0), impact(3, 2, 50.0, 45.0)
    assert plain["beyond"] == dense["beyond"] == plain["removed"] == dense["removed"] == 0
    assert plain["lowest_l0"] < 0.3 and dense["lowest_l0"] > 0.4


def test_still_tank_with_dense_walls_is_the_plain_run_and_resumes(tmp_path):
    """Nothing comes within the collision or stabilisation distance of a guard in a still
    tank, and the guards count in no MPS sum: the run is the plain layout's, bit for bit."""
    runs = {}
    for ref in (1, 2):
        case = hydrostatic(dim=2, spacing=0.02, height=0.2, width=0.2, end_time=0.4,
                           wall_refinement=ref)
        sim = Simulation(case, tmp_path / str(ref), progress=False, checkpoint_interval=0.2)
        sim.run()
        runs[ref] = (case, sim)
    plain, dense = runs[1][1].state, runs[2][1].state
    k = plain.size
    assert dense.size == k + _guards(runs[2][0].state).sum() and _guards(dense).sum() > 0
    a, b = np.argsort(plain.particle_id), np.argsort(dense.particle_id)[:k]  # same ids first
    for name in ("position", "velocity", "pressure"):
        assert np.array_equal(getattr(dense, name)[b], getattr(plain, name)[a]), name
    resumed = Simulation.resume(tmp_path / "2", progress=False)
    assert resumed.state.size == dense.size  # the checkpoint's guards are not added again


def test_scenario_option_and_its_errors():
    data = tomllib.loads(scenario_path("lab-slope-only").read_text())
    data["spacing_m"] = 0.04
    dense = copy.deepcopy(data)
    dense.setdefault("numerics", {})["wall_refinement"] = 2
    sc = parse_scenario(dense)
    case = build_case(sc, scenario_path("lab-slope-only").parent)
    plain = build_case(parse_scenario(data), scenario_path("lab-slope-only").parent)
    guards = _guards(case.state).sum()
    face = ((plain.state.kind == Kind.INNER_WALL) & (plain.state.wall_depth < 0.04)).sum()
    assert 2.5 * face < guards < 3 * face  # 3D: 3 guards per face particle on a flat face
    est = estimate_particles(sc, scenario_path("lab-slope-only").parent)["walls"]
    walls = np.isin(case.state.kind, (Kind.INNER_WALL, Kind.DUMMY_WALL)).sum()
    assert est == pytest.approx(walls, rel=0.15)
    bad = copy.deepcopy(data)
    bad.setdefault("numerics", {})["wall_refinement"] = 3
    with pytest.raises(ScenarioError, match="numerics.wall_refinement"):
        parse_scenario(bad)


def test_dense_face_on_dem_terrain():
    """On AvaFrame's parabolic track the face gets close to 3 guards per face particle (fewer
    where the slope shears the face squares), none near the snow or on another particle."""
    from scipy.spatial import cKDTree

    path = scenario_path("field-parabola")
    data = tomllib.loads(path.read_text())
    data["spacing_m"] = 1.0
    data.setdefault("numerics", {})["wall_refinement"] = 2
    case = build_case(parse_scenario(data), path.parent)
    s, l0 = case.state, 1.0
    g = _guards(s)
    face = (s.kind == Kind.INNER_WALL) & (s.wall_depth < l0)
    assert 2.4 * face.sum() < g.sum() < 3.0 * face.sum()
    snow = np.isin(s.kind, (Kind.MOVING, Kind.ERODIBLE))
    assert cKDTree(s.position[snow]).query(s.position[g])[0].min() > 0.9 * l0
    others = cKDTree(s.position[~g]).query(s.position[g])[0]
    assert others.min() > 0.25 * l0 and np.median(others) == pytest.approx(0.5 * l0, rel=0.2)


def test_snapshots_mark_the_guards(tmp_path):
    import meshio

    from snowmps.output.vtu import write_vtu

    dense = hydrostatic(dim=2, spacing=0.05, wall_refinement=2).state
    write_vtu(tmp_path / "dense.vtu", dense)
    write_vtu(tmp_path / "plain.vtu", hydrostatic(dim=2, spacing=0.05).state)
    volume = meshio.read(tmp_path / "dense.vtu").point_data["relative_volume"]
    assert (volume == 0).sum() == _guards(dense).sum() > 0
    assert "relative_volume" not in meshio.read(tmp_path / "plain.vtu").point_data


def test_dense_face_closes_across_a_periodic_boundary():
    from snowmps.cases.periodic import bingham_poiseuille

    case = bingham_poiseuille(dim=2, spacing=0.005, half_width=0.05, end_time=0.1,
                              wall_refinement=2)
    s, length = case.state, case.model.periodic_length[0]
    g = _guards(s)
    face = (s.kind == Kind.INNER_WALL) & (s.wall_depth < 0.005)
    assert g.sum() == face.sum()  # a closed ring: as many gaps as face particles
    x = s.position[g, 0]
    assert (x >= 0).all() and (x < length).all() and np.isclose(x, 0.0, atol=1e-12).sum() == 2
