"""Walls and dams, STL meshes, and obstacles on DEM terrain (scenario/wall.py, mesh.py,
ground.py, obstacles.py)."""

import copy
import json
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree

from snowmps.cli import main
from snowmps.scenario import ScenarioError, scenario_path
from snowmps.scenario import terrain as tr
from snowmps.scenario.build import build_case, summary
from snowmps.scenario.load import load_scenario, parse_scenario
from snowmps.scenario.mesh import closed_corners, inside_mesh, read_stl
from snowmps.state import Kind

from conftest import terrain_file
CHUTE = tomllib.loads(scenario_path("lab-slope-only").read_text())
LAYERS, INNER = 4, 2  # wall layers and inner-wall layers at the default radii


# --- test inputs, generated here rather than committed ------------------------------------

def cube(lo, hi, rotate_deg=0.0):
    """Triangle corners (12, 3, 3) of a box, optionally turned about its vertical axis."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    unit = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    v = lo + unit * (hi - lo)  # corner 4x + 2y + z
    if rotate_deg:
        a = np.radians(rotate_deg)
        c = 0.5 * (lo + hi)
        r = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
        v = c + (v - c) @ r.T
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    return v[np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))])]


def write_stl(path, corners, binary=False):
    import meshio

    points, inverse = np.unique(corners.reshape(-1, 3), axis=0, return_inverse=True)
    meshio.write_points_cells(str(path), points, [("triangle", inverse.reshape(-1, 3))],
                              file_format="stl", binary=binary)
    return path


def write_slope_dem(path, slope_deg=30.0, kink_x=40.0, nx=80, ny=40):
    """1 m grid: a plane falling in +x at slope_deg down to x = kink_x, flat beyond."""
    x = np.arange(nx) + 0.5
    z = np.tile(np.maximum(kink_x - x, 0.0) * np.tan(np.radians(slope_deg)), (ny, 1))
    head = f"ncols {nx}\nnrows {ny}\nxllcorner 0\nyllcorner 0\ncellsize 1\nNODATA_value -9999\n"
    path.write_text(head + "\n".join(" ".join(f"{v:.6f}" for v in row) for row in z) + "\n")
    return path


def dem_scenario(dem, obstacles, spacing=0.5, release=None, extent=(2.0, 70.0, 2.0, 38.0),
                 thickness=1.0):
    rel = release or [[5, 15], [10, 15], [10, 25], [5, 25]]
    return {"name": "t", "spacing_m": spacing, "end_time_s": 0.02,
            "terrain": {"type": "dem", "path": str(dem), "extent_m": list(extent)},
            "release": [{"type": "polygon", "coordinates_m": rel, "thickness_m": thickness}],
            "obstacles": obstacles}


def chute_scenario(obstacles, spacing=0.02, cover=None):
    data = copy.deepcopy(CHUTE)
    data["spacing_m"] = spacing
    data["obstacles"] = obstacles
    if cover:
        data["cover"] = cover
    return data


def plan_distance(xy, line):
    """Distance in plan from points to a polyline."""
    best = np.full(len(xy), np.inf)
    for a, b in zip(line[:-1], line[1:]):
        t = np.clip((xy - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
        best = np.minimum(best, np.linalg.norm(xy - a - t[:, None] * (b - a), axis=1))
    return best


def no_close_pairs(state, l0, fraction=0.5):
    return len(cKDTree(state.position).query_pairs(fraction * l0)) == 0


# --- walls and dams -------------------------------------------------------------------------

def test_wall_on_the_chute_lies_along_its_line_and_is_clipped_to_the_channel():
    l0, height, crest = 0.02, 0.08, 0.04
    line = np.array([[4.6, -0.05], [4.75, 0.35]])  # oblique, beyond both side walls
    wall = {"type": "wall", "name": "deflector", "points_m": line.tolist(), "height_m": height,
            "crest_thickness_m": crest}
    case = build_case(parse_scenario(chute_scenario([wall], cover={"thickness_m": 0.04,
                                                                     "from_x_m": 4.5})))
    s = case.state
    w = s.tag == 0
    p = s.position[w]
    assert summary(case)["obstacles"] == {"deflector": int(w.sum())} and w.sum() > 100
    assert list(case.obstacles) == ["deflector"]
    # vertical faces: every particle within crest/2 + l0/2 of the line, on the runout, in the
    # channel, from the bed up to the crest
    assert plan_distance(p[:, :2], line).max() <= 0.5 * crest + 0.5 * l0 + 1e-9
    assert (p[:, 1] > 0).all() and (p[:, 1] < 0.3).all() and p[:, 2].min() == pytest.approx(0.01)
    assert abs(p[:, 2].max() + 0.5 * l0 - height) <= l0
    assert set(np.unique(s.kind[w])) <= {Kind.INNER_WALL, Kind.DUMMY_WALL}
    assert (s.wall_depth[w] >= 0.5 * l0 - 1e-12).all()
    # the cover under the wall is gone, the rest remains; nothing closer than l0/2
    cover = s.position[s.kind == Kind.ERODIBLE]
    assert len(cover) and cKDTree(p).query(cover)[0].min() >= 0.5 * l0
    assert no_close_pairs(s, l0)


def test_dam_faces_and_depths_follow_the_cross_section():
    """A straight dam across the chute, a 45 deg upstream face (left of the line, up the
    chute) and a vertical downstream face: the foot upstream lies H / tan 45 from the crest,
    and each particle's depth is the distance to the nearest face."""
    l0, h, crest, x0 = 0.02, 0.1, 0.04, 4.8
    dam = {"type": "wall", "name": "dam", "points_m": [[x0, 0.0], [x0, 0.3]], "height_m": h,
           "crest_thickness_m": crest, "upstream_slope_deg": 45.0}
    s = build_case(parse_scenario(chute_scenario([dam]))).state
    w = s.tag == 0
    x, z = s.position[w, 0], s.position[w, 2]
    c = 0.5 * crest
    assert x.max() < x0 + c and x.max() > x0 + c - l0  # vertical downstream face
    assert x.min() == pytest.approx(x0 - c - h, abs=l0)  # upstream foot
    # inside the trapezoid: under the crest and under the 45 deg face
    assert (z <= h - np.maximum(x0 - c - x, 0) + 1e-9).all()
    exact = np.min([h - z, (x0 + c) - x, ((h - z) - (x0 - c - x)) / np.sqrt(2)], axis=0)
    assert np.allclose(s.wall_depth[w], np.maximum(exact, 0.5 * l0))
    inner = s.kind[w] == Kind.INNER_WALL
    assert (inner == (exact < INNER * l0)).all()
    assert exact.max() < LAYERS * l0  # deeper particles left out


def test_avaframe_dam_shapefile_on_the_dem():
    """DAM/dam.shp: PolyLineZ, z = crest elevation (AvaFrame: terrain + dam height), slope 60.
    Under its first vertex the terrain is at 238 m, the crest at 147.5 m: that part of the
    line is under the ground and has no dam; at its end the crest stands ~10 m above it."""
    import shapefile

    l0 = 2.0
    shp = terrain_file("avaframe-testCom1DFA/DAM/dam.shp")
    line = shapefile.Reader(str(shp)).shapes()[0]
    xy, zc = np.asarray(line.points), np.asarray(line.z)
    data = {"name": "t", "spacing_m": l0, "end_time_s": 0.02,
            "terrain": {"type": "dem",
                        "path": str(terrain_file("avaframe-testCom1DFA/DEM_PF_Topo.asc")),
                        "extent_m": [2880, 3520, -4110, -3940]},
            "release": [{"type": "polygon",
                         "path": str(terrain_file("avaframe-testCom1DFA/REL/relParabola.shp")),
                         "below_one_layer": "one-layer"}],
            "cover": {"thickness_m": 2.0},
            "obstacles": [{"type": "wall", "name": "dam", "path": str(shp),
                           "crest_thickness_m": 4.0}]}
    case = build_case(parse_scenario(data))
    s = case.state
    w = s.tag == 0
    p = s.position[w]
    surface = tr.Surface(tr.read_dem(terrain_file("avaframe-testCom1DFA/DEM_PF_Topo.asc")))
    assert list(case.obstacles) == ["dam"] and w.sum() > 1000
    # along the line, within its foot: crest 2 m + 60 deg faces of at most ~11 m height
    d = plan_distance(p[:, :2], xy)
    assert d.max() <= 2.0 + 11.0 / np.tan(np.radians(60)) + l0
    # only where the crest is above the ground (x > ~3357 m); at the end of the line the top
    # particle under the crest is within l0 of the file's crest elevation, 138.0 m
    assert p[:, 0].min() > 3340
    end = (np.hypot(*(p[:, :2] - xy[-1]).T) < 3.0) & (d < 2.0)
    assert abs(p[end, 2].max() + 0.5 * l0 - zc[-1]) <= l0
    # in every column within the crest the top particle is within l0 of the file's crest
    # elevation (interpolated along the line), and never above it
    columns, which = np.unique(p[:, :2], axis=0, return_inverse=True)
    which = which.reshape(-1)
    top, low = np.full(len(columns), -np.inf), np.full(len(columns), np.inf)
    np.maximum.at(top, which, p[:, 2])
    np.minimum.at(low, which, p[:, 2])
    arclength = np.concatenate([[0], np.cumsum(np.hypot(*np.diff(xy, axis=0).T))])
    crest = np.interp(_arclength_on(columns, xy), arclength, zc)
    on_crest = plan_distance(columns, xy) < 2.0
    assert on_crest.sum() > 50
    assert (np.abs(top + 0.5 * l0 - crest)[on_crest] <= l0).all()
    assert (top <= crest + 1e-9)[on_crest].all()
    # every column reaches the wall-layer depth under the terrain: no gap under the dam
    g = surface.elevation(columns[:, 0], columns[:, 1])
    nz = surface.normal(columns[:, 0], columns[:, 1], 0.5 * l0)[:, 2]
    depth_of_base = (g - low) * nz
    assert (depth_of_base >= (LAYERS - 1) * l0).all() and (depth_of_base < LAYERS * l0).all()
    # nothing overlaps: terrain walls and cover under the dam are gone, the snow is far
    assert no_close_pairs(s, l0)
    others = s.position[~w]
    assert cKDTree(p).query(others)[0].min() >= 0.5 * l0
    assert (s.kind == Kind.ERODIBLE).sum() > 0


def _arclength_on(xy, line):
    seg = np.diff(line, axis=0)
    length = np.hypot(seg[:, 0], seg[:, 1])
    best, s = np.full(len(xy), np.inf), np.zeros(len(xy))
    for a, t, l, s0 in zip(line[:-1], seg / length[:, None], length,
                           np.concatenate([[0], np.cumsum(length)])):
        u = np.clip((xy - a) @ t, 0, l)
        d = np.linalg.norm(xy - a - u[:, None] * t, axis=1)
        better = d < best
        best[better], s[better] = d[better], s0 + u[better]
    return s


def test_wall_on_a_dem_stands_on_the_terrain(tmp_path):
    dem = write_slope_dem(tmp_path / "slope.asc")
    l0, h = 0.5, 2.0
    wall = {"type": "wall", "name": "w", "points_m": [[45, 10], [45, 30]], "height_m": h,
            "crest_thickness_m": 1.0}
    case = build_case(parse_scenario(dem_scenario(dem, [wall])))
    s = case.state
    p = s.position[s.tag == 0]
    assert (np.abs(p[:, 0] - 45) <= 0.5 + 0.5 * l0).all()
    assert p[:, 1].min() > 10 and p[:, 1].max() < 30
    assert abs(p[:, 2].max() + 0.5 * l0 - h) <= l0  # flat ground there: z = 0
    assert p[:, 2].min() == pytest.approx(-(LAYERS - 0.5) * l0)
    assert no_close_pairs(s, l0)


def test_dam_file_on_a_dem_reads_the_dem_once(tmp_path, monkeypatch):
    """A PolyLineZ dam line, crest 2 m above the flat foot of the slope: the same wall as
    points_m with height_m = 2; the estimate and the build share one read of the DEM."""
    import shapefile

    dem = write_slope_dem(tmp_path / "slope.asc")
    with shapefile.Writer(str(tmp_path / "dam"), shapeType=shapefile.POLYLINEZ) as wr:
        wr.field("id", "N")
        wr.linez([[[45.0, 10.0, 2.0], [45.0, 30.0, 2.0]]])
        wr.record(1)
    reads = []
    read_dem = tr.read_dem
    monkeypatch.setattr(tr, "read_dem", lambda path: reads.append(path) or read_dem(path))
    dam = {"type": "wall", "name": "w", "path": str(tmp_path / "dam.shp"),
           "crest_thickness_m": 1.0}
    a = build_case(parse_scenario(dem_scenario(dem, [dam]))).state
    assert len(reads) == 1
    wall = {**dam, "path": None, "points_m": [[45, 10], [45, 30]], "height_m": 2.0}
    b = build_case(parse_scenario(dem_scenario(dem, [wall]))).state
    # 2 columns within the 1 m crest by 40 along the line, 8 levels from -2 m to the crest
    assert (a.tag == 0).sum() == 2 * 40 * 8
    assert np.array_equal(a.position[a.tag == 0], b.position[b.tag == 0])


def test_wall_errors_name_the_field(tmp_path):
    base = chute_scenario([])
    for obstacle, field in [
        ({"type": "wall", "name": "w", "points_m": [[4.6, 0]], "height_m": 0.1,
          "crest_thickness_m": 0.02}, "points_m"),
        ({"type": "wall", "name": "w", "points_m": [[4.6, 0], [4.6, 0.3]],
          "crest_thickness_m": 0.02}, "height_m"),
        ({"type": "wall", "name": "w", "points_m": [[4.6, 0], [4.6, 0.3]], "path": "a.shp",
          "height_m": 0.1, "crest_thickness_m": 0.02}, "path and points_m"),
        ({"type": "wall", "name": "w", "points_m": [[4.6, 0], [4.6, 0.3]], "height_m": 0.1},
         "obstacles.0.crest_thickness_m"),
        ({"type": "wall", "name": "w", "points_m": [[4.6, 0], [4.6, 0.3]], "height_m": 0.1,
          "crest_thickness_m": 0.02, "upstream_slope_deg": 95}, "obstacles.0.upstream_slope_deg"),
        ({"type": "mesh", "name": "m", "path": "a.stl", "scale": -1}, "obstacles.0.scale"),
        ({"type": "mesh", "name": "m", "path": "a.stl", "offset_m": [0, 0]},
         "obstacles.0.offset_m"),
    ]:
        with pytest.raises(ScenarioError, match=field) as e:
            parse_scenario({**base, "obstacles": [obstacle]}, "f.toml")
        assert "\n" not in str(e.value)
    # build errors: off the runout, 2D, a line file without z and without height_m
    off = {"type": "wall", "name": "w", "points_m": [[3.0, 0], [3.0, 0.3]], "height_m": 0.1,
           "crest_thickness_m": 0.02}
    with pytest.raises(ScenarioError, match=r"obstacles.0 \(w\).*must stand on the runout"):
        build_case(parse_scenario(chute_scenario([off])))
    with pytest.raises(ScenarioError, match="need dim = 3"):
        build_case(parse_scenario({**chute_scenario([{**off, "points_m": [[4.6, 0], [4.6, 1]]}]),
                                   "dim": 2}))
    import shapefile

    with shapefile.Writer(str(tmp_path / "flat"), shapeType=shapefile.POLYLINE) as wr:
        wr.field("id", "N")
        wr.line([[[4.6, 0.0], [4.6, 0.3]]])
        wr.record(1)
    nz = {"type": "wall", "name": "w", "path": str(tmp_path / "flat.shp"),
          "crest_thickness_m": 0.02}
    with pytest.raises(ScenarioError, match=r"obstacles.0.height_m: required.*no z"):
        build_case(parse_scenario(chute_scenario([nz])))
    # with height_m the same file builds the wall its points give, particle for particle
    s = build_case(parse_scenario(chute_scenario([{**nz, "height_m": 0.06}]))).state
    same = {**off, "points_m": [[4.6, 0.0], [4.6, 0.3]], "height_m": 0.06}
    t = build_case(parse_scenario(chute_scenario([same]))).state
    assert (s.tag == 0).sum() == 15 * 3  # across the channel, up to 0.06 m, one column
    assert np.array_equal(s.position[s.tag == 0], t.position[t.tag == 0])
    assert np.array_equal(s.wall_depth[s.tag == 0], t.wall_depth[t.tag == 0])


# --- STL meshes -------------------------------------------------------------------------

def test_inside_test_of_a_turned_cube_matches_the_exact_cube(tmp_path, rng):
    corners = read_stl(write_stl(tmp_path / "c.stl", cube([0, 0, 0], [1, 1, 1], 30.0),
                                 binary=True), "obstacles.0.path")
    pts = rng.uniform(-0.5, 1.5, (20000, 3))
    a = np.radians(30.0)
    local = (pts - 0.5) @ np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0],
                                    [0, 0, 1]])
    exact = (np.abs(local) <= 0.5).all(axis=1)
    assert (inside_mesh(corners, pts, 0.1) == exact).all()
    # lattice columns through the cube's face diagonals (x = y) count each crossing once
    axis = (np.arange(10) + 0.5) / 10
    grid = np.array(np.meshgrid(axis, axis, axis, indexing="ij")).reshape(3, -1).T
    straight = read_stl(write_stl(tmp_path / "s.stl", cube([0, 0, 0], [1, 1, 1])), "p")
    assert inside_mesh(straight, grid, 0.1).all()


def test_stl_cube_is_filled_by_the_layer_rule(tmp_path):
    """A 0.2 m cube on the runout at l0 = 0.02: 1000 lattice cells; particles at least
    LAYERS l0 from the five exposed faces are left out (the bottom stands on the bed)."""
    l0, side, lo = 0.02, 0.2, np.array([4.6, 0.04, 0.0])
    stl = write_stl(tmp_path / "cube.stl", cube([0, 0, 0], [side] * 3))
    mesh = {"type": "mesh", "name": "cube", "path": str(stl), "offset_m": lo.tolist()}
    s = build_case(parse_scenario(chute_scenario([mesh]))).state
    m = s.tag == 0
    p = s.position[m]
    n = round(side / l0)
    axis = (np.arange(n) + 0.5) * l0
    cells = np.array(np.meshgrid(axis, axis, axis, indexing="ij")).reshape(3, -1).T + lo
    hi = lo + side

    def depth(q):
        return np.min([q[:, 0] - lo[0], hi[0] - q[:, 0], q[:, 1] - lo[1], hi[1] - q[:, 1],
                       hi[2] - q[:, 2]], axis=0)

    expected = cells[depth(cells) < LAYERS * l0]
    assert len(cells) == pytest.approx(side**3 / l0**3) and len(cells) == 1000
    assert m.sum() == len(expected) == 976  # volume / l0^3 less the 2 x 2 x 6 core
    assert cKDTree(p).query(expected)[0].max() < 1e-9
    exact = depth(p)
    assert np.abs(s.wall_depth[m] - exact).max() < 0.05 * l0  # samples every l0/4
    assert ((s.kind[m] == Kind.INNER_WALL) == (exact < INNER * l0)).all()
    assert (s.kind[m] == Kind.DUMMY_WALL).sum() > 0
    assert no_close_pairs(s, l0)


def test_turned_cube_particle_count_is_its_volume(tmp_path):
    """Turned by 30 deg its side faces cut the lattice anywhere: the particles are exactly
    the lattice points inside the exact cube (8 l0 wide, so no core is left out), their
    number about its volume / l0^3."""
    l0, side = 0.02, 0.16
    c = np.array([4.8, 0.15, 0.5 * side])
    stl = write_stl(tmp_path / "t.stl", cube(c - 0.5 * side, c + 0.5 * side, 30.0))
    s = build_case(parse_scenario(chute_scenario([{"type": "mesh", "name": "t",
                                                   "path": str(stl)}]))).state
    p = s.position[s.tag == 0]
    a = np.radians(30.0)
    turn = np.array([[np.cos(a), -np.sin(a), 0], [np.sin(a), np.cos(a), 0], [0, 0, 1]])
    axis = (np.arange(-10, 10) + 0.5) * l0
    lattice = np.array(np.meshgrid(4.8 + axis, 0.15 + axis - 0.01, axis + 0.08,
                                   indexing="ij")).reshape(3, -1).T
    lattice = lattice[lattice[:, 2] > 0]
    inside = (np.abs((lattice - c) @ turn) <= 0.5 * side).all(axis=1)
    assert len(p) == inside.sum() and cKDTree(p).query(lattice[inside])[0].max() < 1e-9
    assert len(p) == pytest.approx((side / l0) ** 3, rel=0.05)
    local = (p - c) @ turn
    exact = np.min(np.concatenate([0.5 * side - np.abs(local[:, :2]),
                                   0.5 * side - local[:, 2:]], axis=1), axis=1)
    assert np.abs(s.wall_depth[s.tag == 0] - np.maximum(exact, 0.5 * l0)).max() < 0.05 * l0


def test_open_or_unreadable_mesh_is_a_clear_error(tmp_path):
    corners = cube([0, 0, 0], [0.1, 0.1, 0.1])
    stl = write_stl(tmp_path / "open.stl", corners[:-1])  # one triangle missing: a hole
    mesh = {"type": "mesh", "name": "m", "path": str(stl), "offset_m": [4.6, 0.1, 0.0]}
    with pytest.raises(ScenarioError, match=r"obstacles.0.path: open.stl: the mesh is not "
                                            r"closed \(watertight\): 3 edge"):
        build_case(parse_scenario(chute_scenario([mesh])))
    (tmp_path / "junk.stl").write_bytes(b"\x00\x01 not an stl")
    with pytest.raises(ScenarioError, match="obstacles.0.path: junk.stl"):
        build_case(parse_scenario(chute_scenario([{**mesh, "path": str(tmp_path / "junk.stl")}])))
    with pytest.raises(ScenarioError, match="obstacles.0.path.*not found"):
        build_case(parse_scenario(chute_scenario([{**mesh, "path": str(tmp_path / "no.stl")}])))
    # two cubes sharing an edge still close the surface (every edge in an even number)
    two = np.vstack([corners, cube([0.1, 0.1, 0], [0.2, 0.2, 0.1])])
    points, inv = np.unique(two.reshape(-1, 3), axis=0, return_inverse=True)
    assert closed_corners(points, inv.reshape(-1, 3), "x").shape == (24, 3, 3)


def test_mesh_dropped_onto_a_slope_matches_a_box(tmp_path):
    """A cube mesh with on_terrain and a box of the same plan on a 30 deg DEM slope: both
    rest on the highest ground under them, reach down to the wall-layer depth, and give the
    same particles; their depths agree within the mesh's sampling."""
    dem = write_slope_dem(tmp_path / "slope.asc")
    write_stl(tmp_path / "cube.stl", cube([0, 0, 0], [3, 3, 3]))
    l0 = 0.5
    mesh = {"type": "mesh", "name": "m", "path": "cube.stl", "offset_m": [30.0, 18.0, -50.0],
            "on_terrain": True}
    box = {"type": "box", "name": "b", "lo_m": [30, 18, 0], "hi_m": [33, 21, 3]}
    toml = tmp_path / "m.toml"  # the mesh's path relative to the scenario file
    scenario = dem_scenario(dem, [mesh])
    import tomli_w

    toml.write_text(tomli_w.dumps(scenario))
    a = build_case(load_scenario(str(toml)), tmp_path).state
    b = build_case(parse_scenario(dem_scenario(dem, [box]))).state
    pa, pb = a.position[a.tag == 0], b.position[b.tag == 0]
    oa, ob = np.lexsort(pa.T[::-1]), np.lexsort(pb.T[::-1])
    assert np.array_equal(pa[oa], pb[ob])
    assert np.abs(a.wall_depth[a.tag == 0][oa] - b.wall_depth[b.tag == 0][ob]).max() < 0.1 * l0
    surface = tr.Surface(tr.read_dem(dem))
    z_high = surface.elevation(np.array([30.25]), np.array([19.0]))[0]  # uphill edge
    assert abs(pa[:, 2].max() + 0.5 * l0 - (z_high + 3.0)) <= l0
    under = (surface.elevation(pa[:, 0], pa[:, 1]) - pa[:, 2]) * np.cos(np.radians(30))
    assert under.max() == pytest.approx((LAYERS - 0.5) * l0, abs=0.5 * l0)
    assert no_close_pairs(a, l0, 0.45)
    # as surfaces: the box is one body, its top 3 m over the highest ground under it
    # (lattice columns); the mesh dropped onto the terrain is refused in one line
    surf = {"walls": "surface"}
    case = build_case(parse_scenario({**dem_scenario(dem, [box]), "numerics": surf}))
    assert [b.tag for b in case.walls.bodies] == [-1, 0] and case.walls.thinnest == 3.0
    planes = case.walls.bodies[1].planes
    top = planes[np.argmax(planes[:, 2]), 3]
    assert top == pytest.approx(pb[:, 2].max() + 0.5 * l0, abs=l0)  # the particles' top
    ground = surface.elevation(np.array([29.9, 33.1, 31.5]), np.array([19.5, 19.5, 19.5]))
    probes = np.array([[31.5, 19.5, top + 0.1], [29.9, 19.5, ground[0] + 0.5],
                       [33.1, 19.5, ground[1] + 0.5], [31.5, 19.5, ground[2] - 0.2]])
    phi = _union_distance(case.walls, probes)
    assert phi[:3] == pytest.approx(0.1, abs=0.02) and phi[3] < 0
    assert case.walls.extent(0, [1.0, 0.0, 0.0]) == pytest.approx((pb[:, 0].min(),
                                                                   pb[:, 0].max()))
    toml.write_text(tomli_w.dumps({**scenario, "numerics": surf}))
    with pytest.raises(ScenarioError, match=r"obstacles.0 \(m\): on_terrain meshes are not "
                                            "yet surfaces"):
        build_case(load_scenario(str(toml)), tmp_path)


# --- obstacles on DEM terrain ----------------------------------------------------------------

def test_dem_obstacle_errors(tmp_path):
    dem = write_slope_dem(tmp_path / "slope.asc")
    box = {"type": "box", "name": "b", "lo_m": [6, 18, 0], "hi_m": [8, 21, 2]}
    with pytest.raises(ScenarioError, match=r"release overlaps an obstacle \(obstacles.0, b\)"):
        build_case(parse_scenario(dem_scenario(dem, [box])))
    stakes = {"type": "stakes", "name": "s", "position_x_m": 30, "diameter_m": 0.5,
              "gap_m": 0.5, "height_m": 1}
    with pytest.raises(ScenarioError, match="stakes obstacles stand across the lab chute"):
        build_case(parse_scenario(dem_scenario(dem, [stakes])))
    far = {**box, "lo_m": [60, 18, 0], "hi_m": [75, 21, 2]}
    with pytest.raises(ScenarioError, match="outside terrain.extent_m"):
        build_case(parse_scenario(dem_scenario(dem, [far])))
    wall = {"type": "wall", "name": "w", "points_m": [[31, 10], [31, 30]], "height_m": 2.0,
            "crest_thickness_m": 1.0}
    with pytest.raises(ScenarioError, match=r"obstacles.0 \(b\) and obstacles.1 \(w\) overlap"):
        build_case(parse_scenario(dem_scenario(dem, [{**box, "lo_m": [30, 18, 0],
                                                      "hi_m": [33, 21, 3]}, wall])))
    with pytest.raises(ScenarioError, match=r"lo_m\[2\]"):
        build_case(parse_scenario(dem_scenario(dem, [{**box, "lo_m": [30, 18, -1],
                                                           "hi_m": [32, 20, 2]}])))


def test_obstacles_on_a_dem_run_and_report_their_forces(tmp_path):
    """A 2 m block of snow against a wall on the flat foot of a DEM slope, a mesh up the
    slope: a few steps through 'snowmps run'. The force on the wall points down the x axis,
    away from the snow, and is below the hydrostatic force of the block at rest (its
    collapse has begun; 4 layers resolve it coarsely)."""
    import csv

    import tomli_w

    write_slope_dem(tmp_path / "slope.asc")
    write_stl(tmp_path / "cube.stl", cube([0, 0, 0], [2, 2, 2]))
    wall = {"type": "wall", "name": "wall", "points_m": [[50, 12], [50, 22]], "height_m": 3.0,
            "crest_thickness_m": 1.0}
    mesh = {"type": "mesh", "name": "cube", "path": "cube.stl", "offset_m": [33, 16, 0],
            "on_terrain": True}
    # the block ends l0/2 before the wall's face at x = 49.5: the lattice continues into it
    block = [[45, 13], [49.3, 13], [49.3, 21], [45, 21]]
    data = dem_scenario("slope.asc", [wall, mesh], release=block, thickness=2.0,
                        extent=(30.0, 60.0, 10.0, 24.0))
    (tmp_path / "s.toml").write_text(tomli_w.dumps(data))
    out = tmp_path / "run"
    assert main(["run", str(tmp_path / "s.toml"), "--end-time", "0.03", "--out", str(out),
                 "--quiet", "--no-figures"]) == 0
    result = json.loads((out / "summary.json").read_text())["obstacles"]
    assert set(result) == {"wall", "cube"}
    assert result["wall"]["peak_force_N"] > 0 and result["cube"]["peak_force_N"] == 0
    rows = list(csv.DictReader(open(out / "obstacle_forces.csv")))
    assert {r["obstacle"] for r in rows} == {"wall", "cube"}
    last = [r for r in rows if r["obstacle"] == "wall"][-1]
    fx, fy, fz = (float(last[k]) for k in ("Fx_N", "Fy_N", "Fz_N"))
    hydrostatic = 0.5 * 200.0 * 9.81 * 2.0**2 * 8.0  # rho g H^2 / 2 over the block's width
    assert 0.1 * hydrostatic < fx < hydrostatic and abs(fy) < 1e-3 * fx and abs(fz) < fx


def test_builtin_dam_scenario_builds(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)  # the shipped data is found from any folder
    sc = load_scenario("field-parabola-dam")
    case = build_case(sc, scenario_path("field-parabola-dam").parent)
    s = summary(case)
    assert s["obstacles"]["dam"] > 1000 and s["counts"]["moving"] > 0
    recorded = case.parameters["scenario"]["obstacles"][0]["path"]
    assert Path(recorded).is_absolute() and Path(recorded).is_file()


def _union_distance(geometry, points):
    """The signed distance of the union of the geometry's bodies at ``points``."""
    from snowmps.walls.geometry import body_distance

    arrays = geometry.arrays()[:7]
    phi = np.full(len(points), np.inf)
    for b in range(len(geometry.bodies)):
        phi = np.minimum(phi, [body_distance(b, *x, *arrays)[0] for x in points])
    return phi


def _surface_dam(data):
    data = copy.deepcopy(data)
    data["numerics"] = {"walls": "surface"}
    return build_case(parse_scenario(data))


@pytest.mark.parametrize("bend", [False, True])
def test_a_wall_as_surface_bodies_is_the_solid_of_its_particles(tmp_path, bend):
    """A wall at height_m above a DEM, 45 deg faces, as surface bodies: the same solid as
    the particle model's (WallShape.inside) wherever a point is more than 0.3 l0 from its
    surface. Straight, across the foot of a 30 deg slope (the crest follows the terrain:
    pieces straight to l0/4); bent by 30 deg on the flat, where the mitred outer corner adds
    solid that the round join has not, and only near the vertex. The state holds the snow
    only; the bodies carry the wall's tag."""
    dem = write_slope_dem(tmp_path / "slope.asc")
    l0, h, c = 0.5, 2.0, 1.0
    # straight: across the slope's foot at x = 40 (the crest bends there); bent: on the flat
    line = [[30, 10], [50, 30]] if not bend else [[45, 8], [45, 20], [45 + 12 * np.sin(
        np.radians(30)), 20 + 12 * np.cos(np.radians(30))]]
    wall = {"type": "wall", "name": "w", "points_m": line, "height_m": h,
            "crest_thickness_m": 2 * c, "upstream_slope_deg": 45.0,
            "downstream_slope_deg": 45.0}
    case = _surface_dam(dem_scenario(dem, [wall]))
    s = case.state
    assert set(np.unique(s.kind)) <= {Kind.MOVING, Kind.ERODIBLE}
    walls = case.walls
    tags = [b.tag for b in walls.bodies]
    assert tags[0] == -1 and set(tags[1:]) == {0}
    assert len(tags) >= 3 if not bend else len(tags) == 4  # pieces (the crest bends), joint
    assert walls.thinnest == 2 * c
    # the particle model's solid, sampled around the wall above the ground
    from snowmps.scenario.ground import DemGround
    from snowmps.scenario.wall import Line, WallShape

    surface = tr.Surface(tr.read_dem(dem))
    ground = DemGround(surface, [2.0, 70.0, 2.0, 38.0], l0, LAYERS)
    shape = WallShape(Line(np.asarray(line, float), None, None), h, 2 * c, 45.0, 45.0, ground,
                      "w")
    rng = np.random.default_rng(1)
    lo = np.maximum(np.min(line, axis=0) - 8, 1.0)
    hi = np.minimum(np.max(line, axis=0) + 8, [79.0, 39.0])  # inside the 80 x 40 m DEM
    xy = rng.uniform(lo, hi, (6000, 2))
    zg = surface.elevation(xy[:, 0], xy[:, 1])
    pts = np.column_stack([xy, zg + rng.uniform(0.05, h + 1.0, len(xy))])
    phi = _union_distance(walls, pts)
    inside = shape.inside(pts)
    clear = np.abs(phi) > 0.3 * l0
    wrong = clear & ((phi < 0) != inside)
    assert inside.sum() > 300
    if not bend:
        assert not wrong.any()
    else:  # only solid added at the outer corner, within the mitre's reach of the vertex
        assert not (wrong & inside).any()
        vertex = np.asarray(line[1])
        assert wrong.sum() < 0.01 * inside.sum()
        foot = c + h  # the wall's half-width at its foot on the flat (45 deg faces)
        tip = foot / np.cos(np.radians(15))  # the mitre's tip: half the 30 deg bend
        assert (np.hypot(*(xy[wrong] - vertex).T) <= tip + 1e-9).all()
        # on the outer bisector, beyond both pieces' ends: solid in both (the joint's body)
        ta, tb = np.diff(np.asarray(line, float), axis=0) / 12.0
        out = np.array([-ta[1] - tb[1], ta[0] + tb[0]])  # turns right: the outer side is left
        q = vertex + 0.9 * foot * out / np.linalg.norm(out)
        probe = np.array([[*q, 0.2]])
        assert shape.inside(probe)[0] and _union_distance(walls, probe)[0] < 0


def test_avaframe_dam_as_surface_follows_its_crest_elevations():
    """DAM/dam.shp (PolyLineZ): one polytope per segment and one at the bend; on the line,
    where the crest is above the ground, the surface is at the file's crest elevation
    (interpolated)."""
    import shapefile

    shp = terrain_file("avaframe-testCom1DFA/DAM/dam.shp")
    line = shapefile.Reader(str(shp)).shapes()[0]
    xy, zc = np.asarray(line.points), np.asarray(line.z)
    data = {"name": "t", "spacing_m": 1.5, "end_time_s": 0.02,
            "terrain": {"type": "dem",
                        "path": str(terrain_file("avaframe-testCom1DFA/DEM_PF_Topo.asc")),
                        "extent_m": [2880, 3520, -4110, -3940]},
            "release": [{"type": "polygon",
                         "path": str(terrain_file("avaframe-testCom1DFA/REL/relParabola.shp"))}],
            "obstacles": [{"type": "wall", "name": "dam", "path": str(shp),
                           "crest_thickness_m": 4.0}]}
    case = _surface_dam(data)
    assert [b.tag for b in case.walls.bodies] == [-1, 0, 0, 0]  # 2 segments, 1 joint
    surface = tr.Surface(tr.read_dem(terrain_file("avaframe-testCom1DFA/DEM_PF_Topo.asc")))
    f = np.linspace(0.02, 0.98, 25)
    on = np.vstack([a + f[:, None] * (b - a) for a, b in zip(xy[:-1], xy[1:])])
    crest = np.concatenate([za + f * (zb - za) for za, zb in zip(zc[:-1], zc[1:])])
    up = crest > surface.elevation(on[:, 0], on[:, 1]) + 0.5
    assert up.sum() > 10
    for dz, sign in ((0.2, 1), (-0.2, -1)):  # just above the crest outside, just below inside
        phi = _union_distance(case.walls, np.column_stack([on[up], crest[up] + dz]))
        assert (np.sign(phi) == sign).all()
        assert np.allclose(np.abs(phi), 0.2, atol=0.05)
    assert case.obstacles == ("dam",)
    # the dam's extent along the flow is its particle shape's (the bodies reach far below the
    # ground, where the 60 deg faces would widen it)
    particles = build_case(parse_scenario(data)).state
    along = particles.position[particles.tag == 0] @ case.flow_direction
    assert case.walls.extent(0, case.flow_direction) == pytest.approx((along.min(),
                                                                       along.max()))


def test_a_surface_dam_on_a_dem_holds_a_water_surge_and_takes_its_force(tmp_path):
    """A 2 m water column released 1.5 m before a vertical 5 m dam on the DEM's flat part, l0
    = 0.5 m, surface walls, 1 s: the surge runs up the dam and is held (no particle beyond
    its upstream face), and the dam's reported peak force points downstream."""
    from snowmps.simulation import Simulation

    dem = write_slope_dem(tmp_path / "slope.asc")
    wall = {"type": "wall", "name": "dam", "points_m": [[50, 5], [50, 35]], "height_m": 5.0,
            "crest_thickness_m": 1.0}
    data = dem_scenario(dem, [wall], release=[[44, 17], [48, 17], [48, 23], [44, 23]],
                        thickness=2.0)
    data.update(end_time_s=1.0, numerics={"walls": "surface"}, erosion={"enabled": False},
                snow={"rheology": "newtonian", "density_kg_m3": 1000.0,
                      "plastic_viscosity_pa_s": 0.001, "friction_angle_deg": 0.0})
    case = build_case(parse_scenario(data))
    reach, force = [], []

    def record(sim, info):
        reach.append(sim.state.position[:, 0].max())
        f, _ = sim.work.walls.obstacle_forces(sim.state, sim.work.neighbors, sim.model,
                                              sim.work.period, 1)
        force.append(f[0].copy())

    out = Simulation(case, None, progress=False, callbacks=[record]).run()
    assert max(reach) > 49.0  # the surge reached the dam's face (x = 49.5)
    assert max(reach) < 49.5 and out["mass_balance"]["removed_particles"]["moving"] == 0
    force = np.array(force)
    peak = force[np.argmax(np.linalg.norm(force, axis=1))]
    # downstream, and of the order of the column's hydrostatic thrust on its 6 m width
    hydrostatic = 0.5 * 1000.0 * 9.81 * 2.0 ** 2 * 6.0
    assert peak[0] > 0.2 * hydrostatic and abs(peak[1]) < 0.2 * peak[0]
    assert out["obstacles"]["dam"]["peak_force_N"] == pytest.approx(np.linalg.norm(peak))


def test_a_wall_on_the_chute_as_surface_bodies():
    """The oblique deflector of the chute test above with surface walls: no wall particle in
    the state, the wall one polytope tagged 0 next to the chute's half-spaces, its extent
    along the chute that of its particle shape, its surface at the crest (0.08 m)."""
    line = [[4.6, -0.05], [4.75, 0.35]]
    wall = {"type": "wall", "name": "deflector", "points_m": line, "height_m": 0.08,
            "crest_thickness_m": 0.04}
    data = chute_scenario([wall])
    particles = build_case(parse_scenario(data)).state
    case = _surface_dam(data)
    assert set(np.unique(case.state.kind)) <= {Kind.MOVING}
    assert [b.tag for b in case.walls.bodies].count(0) == 1
    along = particles.position[particles.tag == 0, 0]
    assert case.walls.extent(0, [1.0, 0.0, 0.0]) == pytest.approx((along.min(), along.max()))
    mid = np.mean(line, axis=0)
    phi = _union_distance(case.walls, np.array([[*mid, 0.09], [*mid, 0.07]]))
    assert phi == pytest.approx([0.01, -0.01], abs=1e-9)


def test_a_mesh_as_a_surface_is_the_box_it_describes(tmp_path):
    """An STL cube on the chute's runout as a surface body (a distance grid every l0/2, the
    exact distance to its triangles, the parity sign) against the same cube as a box: the
    signed distance within 1e-9 where a face is nearest and within 0.1 l0 outside near its
    edges and corners (trilinear between grid points), and the wall sums of particles around it
    (number density within 2 % of its largest, gap exact) the box's where a face is nearest
    (measured: 1.03 %, the stamps near an edge); on_terrain meshes refused in one line."""
    from snowmps.walls.geometry import body_distance
    from snowmps.walls.stamps import COLUMNS
    from snowmps.walls.surface import SurfaceWalls

    l0, side = 0.02, 0.1
    lo = np.array([4.6, 0.1, 0.0])
    stl = write_stl(tmp_path / "cube.stl", cube([0, 0, 0], [side] * 3))
    surf = {"walls": "surface"}
    mesh = {"type": "mesh", "name": "cube", "path": str(stl), "offset_m": lo.tolist()}
    box = {"type": "box", "name": "cube", "lo_m": lo.tolist(), "hi_m": (lo + side).tolist()}
    cases = [build_case(parse_scenario({**chute_scenario([o], spacing=l0), "numerics": surf}))
             for o in (mesh, box)]
    grid = [b for b in cases[0].walls.bodies if b.tag == 0]
    assert len(grid) == 1 and grid[0].kind == 4 and grid[0].thickness == pytest.approx(side)
    assert cases[0].walls.thinnest == pytest.approx(side)
    # its extent along the flow (retained and passed snow) is the cube's, as the box's
    for c in cases:
        assert c.walls.extent(0, [1.0, 0.0, 0.0]) == pytest.approx((lo[0], lo[0] + side))
    arrays = cases[0].walls.arrays()[:7]
    b = cases[0].walls.bodies.index(grid[0])
    rng = np.random.default_rng(1)
    probes = lo + rng.uniform(-3 * l0, side + 3 * l0, (4000, 3))
    centre = lo + 0.5 * side
    q = np.abs(probes - centre) - 0.5 * side  # the box's exact signed distance
    exact = np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)
    phi = np.array([body_distance(b, *x, *arrays)[0] for x in probes])
    face = (q > 0).sum(axis=1) <= 1  # outside at most one face's plane: a face is nearest
    face &= (q.max(axis=1) > -0.5 * side + 0.5 * l0)  # (inside: not at the centre's ridges)
    inside_face = (q < 0).all(axis=1) & (np.sort(q, axis=1)[:, -1] - np.sort(q, axis=1)[:, -2]
                                         > l0)
    assert np.abs(phi - exact)[face & ((q > 0).any(axis=1) | inside_face)].max() < 1e-9
    # trilinear across the kinks of the distance at edges and corners (measured: 0.088 l0
    # outside, 0.130 l0 inside)
    assert np.abs(phi - exact)[exact > 0].max() < 0.1 * l0
    assert np.abs(phi - exact).max() < 0.15 * l0
    # the wall sums of particles around the cube: those of the box
    walls = [SurfaceWalls(c.model, c.walls) for c in cases]
    # (above the runout's floor, and where a face is nearest: beyond an edge a polytope's
    # distance is the largest of its planes', the mesh's the true one)
    around = probes[(exact > 0.3 * l0) & (exact < 2.5 * l0) & ((q > 0).sum(axis=1) == 1)
                    & (probes[:, 2] > lo[2] + 0.3 * l0)]
    rows = np.ones(len(around), bool)
    s_mesh, s_box = (w.sums(around, rows) for w in walls)
    n_mesh, n_box = s_mesh[:, COLUMNS["n"]], s_box[:, COLUMNS["n"]]
    near = n_box > 0.05 * n_box.max()
    assert np.abs(n_mesh - n_box)[near].max() < 0.02 * n_box.max()
    assert np.abs(s_mesh[:, COLUMNS["gap"]] - s_box[:, COLUMNS["gap"]])[near].max() < 1e-9
    on_terrain = {**chute_scenario([{**mesh, "on_terrain": True}], spacing=l0), "numerics": surf}
    with pytest.raises(ScenarioError, match=r"obstacles.0 \(cube\): on_terrain meshes are not "
                                            "yet surfaces"):
        build_case(parse_scenario(on_terrain))
