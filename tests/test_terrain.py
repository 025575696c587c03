"""DEM terrain and polygon releases: the package's AvaFrame track (snowmps/data/terrain) and the
cropped ISeeSnow tracks of tests/data/terrain (read-only inputs, tests/data/README.md)."""

import copy
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial import cKDTree
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from snowmps.cli import _scenario_case
from snowmps.scenario import ScenarioError
from snowmps.scenario import terrain as tr
from snowmps.scenario.build import build_case
from snowmps.scenario.load import parse_scenario
from snowmps.simulation import Simulation
from snowmps.state import Kind

from conftest import terrain_file

DEMS = {"avaframe-testCom1DFA/DEM_PF_Topo.asc": (339, 119),
        "iseesnow/IdealizedTopo/DEM_IdealizedTopo_crop.asc": (80, 49),
        "iseesnow/RealTopo/DEM_RealTopo_crop.asc": (135, 107)}
RELEASES = {"avaframe-testCom1DFA/REL/relParabola.shp": "avaframe-testCom1DFA/DEM_PF_Topo.asc",
            "iseesnow/IdealizedTopo/release1HS.shp":
                "iseesnow/IdealizedTopo/DEM_IdealizedTopo_crop.asc",
            "iseesnow/RealTopo/relWog.shp": "iseesnow/RealTopo/DEM_RealTopo_crop.asc"}


@pytest.mark.parametrize("name, shape", DEMS.items())
def test_every_dem_reads(name, shape):
    dem = tr.read_dem(terrain_file(name))
    assert dem.z.shape == (shape[1], shape[0]) and dem.cellsize == 5.0
    assert np.isfinite(dem.z).mean() > 0.5
    # the header's lower-left corner is the grid's
    header = dict(line.split()[:2] for line in open(terrain_file(name)).readlines()[:6])
    assert dem.bounds[0] == pytest.approx(float(header.get("xllcorner", header.get(
        "xllcenter", 0))), abs=2.5)


def _scenario(dem, release, extent, spacing, thickness=None):
    # coarse spacings keep these tests fast: one layer, heavier than a thinner release
    rel = {"type": "polygon", "path": str(terrain_file(release)), "below_one_layer": "one-layer"}
    if thickness is not None:
        rel["thickness_m"] = thickness
    return {"name": "t", "spacing_m": spacing, "end_time_s": 0.02,
            "terrain": {"type": "dem", "path": str(terrain_file(dem)), "extent_m": extent},
            "release": [rel]}


@pytest.mark.parametrize("release, dem", RELEASES.items())
def test_release_polygons_are_placed_on_the_terrain(release, dem):
    polys = tr.read_polygons(terrain_file(release))
    poly, thickness = polys[0]
    lo, hi = poly.min(axis=0), poly.max(axis=0)
    extent = [lo[0] - 20, hi[0] + 20, lo[1] - 20, hi[1] + 20]
    l0 = 1.0
    case = build_case(parse_scenario(_scenario(dem, release, extent, l0)))
    s = case.state
    snow = s.position[s.kind == Kind.MOVING]
    surface = tr.Surface(tr.read_dem(terrain_file(dem)))
    # every release particle above a lattice point inside the polygon ...
    base = snow.copy()
    for _ in range(4):  # the foot point b with snow = b + h n(b), by fixed-point iteration
        n = surface.normal(base[:, 0], base[:, 1], 0.5 * l0)
        b = np.column_stack([base[:, :2], surface.elevation(base[:, 0], base[:, 1])])
        height = np.einsum("ij,ij->i", snow - b, n)
        base = snow - height[:, None] * n
    assert tr.inside(poly, base[:, 0], base[:, 1]).mean() > 0.97
    # ... on the surface, with the slope-normal thickness within l0
    assert height.min() > 0.0
    assert abs(height.max() + 0.5 * l0 - (thickness or 1.5)) <= l0
    # walls: 4 layers, the first at l0/2 under the surface; no overlap of kinds
    walls = s.position[s.kind == Kind.INNER_WALL]
    assert len(walls) > 0 and np.allclose(np.unique(s.wall_depth[s.kind != Kind.MOVING]),
                                          (np.arange(4) + 0.5) * l0)
    assert len(cKDTree(s.position).query_pairs(0.45 * l0)) == 0


def test_bad_terrain_inputs_name_the_problem(tmp_path):
    dem = "avaframe-testCom1DFA/DEM_PF_Topo.asc"
    rel = "avaframe-testCom1DFA/REL/relParabola.shp"
    good = _scenario(dem, rel, [2880, 3000, -4060, -3940], 2.0)
    with pytest.raises(ScenarioError, match="not inside the DEM"):
        build_case(parse_scenario({**good, "terrain": {**good["terrain"],
                                                       "extent_m": [0, 10, 0, 10]}}))
    missing = copy.deepcopy(good)
    missing["terrain"]["path"] = str(tmp_path / "none.asc")
    with pytest.raises(ScenarioError, match="not found"):
        build_case(parse_scenario(missing))
    off = copy.deepcopy(good)
    off["release"] = [{"type": "polygon", "coordinates_m": [[0, 0], [1, 0], [1, 1]],
                       "thickness_m": 1.0}]
    with pytest.raises(ScenarioError, match="off the terrain"):
        build_case(parse_scenario(off))
    # a DEM with a nodata hole inside the extent
    lines = open(terrain_file(dem)).read().splitlines()
    header, rows = lines[:6], [r.split() for r in lines[6:]]
    rows[60][30] = "-9999"
    holed = tmp_path / "holed.asc"
    holed.write_text("\n".join(header + [" ".join(r) for r in rows]) + "\n")
    h = copy.deepcopy(good)
    h["terrain"]["path"] = str(holed)
    h["terrain"]["extent_m"] = [2900, 3000, -4040, -3950]
    with pytest.raises(ScenarioError, match="nodata"):
        build_case(parse_scenario(h))


def test_geotiff_reads_like_the_ascii_grid(tmp_path):
    import rasterio
    from rasterio.transform import Affine

    dem = tr.read_dem(terrain_file("avaframe-testCom1DFA/DEM_PF_Topo.asc"))
    x0, _, _, y1 = dem.bounds
    path = tmp_path / "dem.tif"
    with rasterio.open(path, "w", driver="GTiff", height=dem.z.shape[0], width=dem.z.shape[1],
                       count=1, dtype="float64",
                       transform=Affine(dem.cellsize, 0, x0, 0, -dem.cellsize, y1)) as dst:
        dst.write(dem.z[::-1], 1)
    back = tr.read_dem(path)
    assert np.allclose(back.x, dem.x) and np.allclose(back.y, dem.y)
    assert np.allclose(back.z, dem.z, equal_nan=True)


def test_field_scenario_runs_a_few_steps(monkeypatch, tmp_path):
    monkeypatch.chdir(tmp_path)  # the shipped data is found from any folder
    case = _scenario_case("field-parabola", end_time=0.05)
    n = case.state.count(Kind.MOVING)
    out = Simulation(case, None, progress=False).run()
    assert out["steps"] == 5 and case.state.count(Kind.MOVING) == n
    # accelerating down the track from rest: measured 0.21 m/s, free fall would give 0.49
    assert 0.1 * 9.81 * 0.05 < out["final"]["max_speed_m_s"] <= 1.05 * 9.81 * 0.05
    assert np.isfinite(case.state.position).all()


def test_paper_field_scenario_passes_check(monkeypatch, capsys, tmp_path):
    from snowmps.cli import main

    monkeypatch.chdir(tmp_path)  # the shipped data is found from any folder
    assert main(["check", "field-parabola-paper"]) == 0
    out = capsys.readouterr().out
    assert "1,118,832 particles" in out and "erodible 108,000" in out


def test_field_run_writes_rasters_aligned_with_the_dem(tmp_path, monkeypatch):
    from snowmps.cli import main

    monkeypatch.chdir(tmp_path)  # the shipped data is found from any folder
    out = tmp_path / "field"
    assert main(["run", "field-parabola", "--end-time", "0.3", "--quiet", "--no-figures",
                 "--out", str(out)]) == 0
    pft = tr.read_dem(out / "rasters" / "field-parabola_pft.asc")
    dem = tr.read_dem(terrain_file("avaframe-testCom1DFA/DEM_PF_Topo.asc"))
    assert pft.cellsize == dem.cellsize
    # cell centres on the DEM's cell centres
    assert np.allclose((pft.x - dem.x[0]) / dem.cellsize, np.round((pft.x - dem.x[0])
                                                                   / dem.cellsize))
    assert np.nanmax(pft.z) > 0.5  # the 1.5 m release
    tif = tr.read_dem(out / "rasters" / "field-parabola_pfv.tif")
    asc = tr.read_dem(out / "rasters" / "field-parabola_pfv.asc")
    assert np.allclose(tif.z, asc.z, rtol=1e-5, atol=1e-6) and np.nanmax(asc.z) > 0


def _tif(path, dem, crs):
    import rasterio
    from rasterio.transform import Affine

    x0, _, _, y1 = dem.bounds
    with rasterio.open(path, "w", driver="GTiff", height=dem.z.shape[0], width=dem.z.shape[1],
                       count=1, dtype="float64", crs=crs,
                       transform=Affine(dem.cellsize, 0, x0, 0, -dem.cellsize, y1)) as dst:
        dst.write(dem.z[::-1], 1)
    return path


def test_release_in_another_crs_than_the_dem_is_an_error(tmp_path):
    dem = tr.read_dem(terrain_file("avaframe-testCom1DFA/DEM_PF_Topo.asc"))
    # .prj: MGI Austria Lambert
    rel = str(terrain_file("avaframe-testCom1DFA/REL/relParabola.shp"))
    same = _tif(tmp_path / "same.tif", dem, "EPSG:31287")
    other = _tif(tmp_path / "other.tif", dem, "EPSG:32633")
    ok = _scenario(str(same), rel, [2880, 3000, -4060, -3940], 3.0)
    assert build_case(parse_scenario(ok)).state.count(Kind.MOVING) > 0
    bad = _scenario(str(other), rel, [2880, 3000, -4060, -3940], 3.0)
    with pytest.raises(ScenarioError, match=r"release.0.path: relParabola.shp is in "
                                            r"EPSG:31287 but the DEM is in EPSG:32633"):
        build_case(parse_scenario(bad))


_FILES = ["avaframe-testCom1DFA/DEM_PF_Topo.asc", "avaframe-testCom1DFA/REL/relParabola.shp",
          "tif", "geojson"]


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                                  HealthCheck.function_scoped_fixture])
@given(which=st.sampled_from(_FILES), cut=st.floats(0.0, 1.0),
       flips=st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(0, 255)), max_size=6))
def test_corrupted_dem_and_polygon_files_give_one_clean_error(tmp_path_factory, which, cut,
                                                              flips):
    """Truncated or bit-flipped DEMs (ASCII grid, GeoTIFF) and release files (shapefile,
    GeoJSON): they read, or fail with one TerrainError line naming the file; never a
    traceback of another kind."""
    import json
    import shutil

    tmp = tmp_path_factory.mktemp("corrupt")
    if which == "tif":
        src = _tif(tmp / "dem.tif", tr.read_dem(terrain_file(_FILES[0])), "EPSG:31287")
    elif which == "geojson":
        src = tmp / "rel.geojson"
        src.write_text(json.dumps({"type": "FeatureCollection", "features": [
            {"type": "Feature", "properties": {"thickness": 1.0}, "geometry": {
                "type": "Polygon", "coordinates": [[[2900, -4000], [2950, -4000],
                                                    [2950, -3990], [2900, -4000]]]}}]}))
    else:
        src = tmp / Path(which).name
        for f in terrain_file(which).parent.glob(Path(which).stem + ".*"):
            shutil.copy(f, tmp / f.name)
    data = bytearray(src.read_bytes())
    data = data[:max(0, int(len(data) * cut))] if cut < 0.98 else data
    for pos, byte in flips:
        if data:
            data[min(int(pos * len(data)), len(data) - 1)] = byte
    src.write_bytes(bytes(data))
    try:
        if src.suffix in (".asc", ".tif"):
            tr.read_dem(src)
        else:
            tr.read_polygons(src)
    except tr.TerrainError as e:
        assert "\n" not in str(e) and src.name in str(e)


def test_cover_inside_an_entrainment_polygon(tmp_path):
    """AvaFrame's ENT shapefile as the erodible cover's area: every cover particle stands over
    the polygon, on the terrain, and the cover fills the polygon's part of the extent."""
    ent = terrain_file("avaframe-testCom1DFA/ENT/entParabola.shp")
    data = _scenario("avaframe-testCom1DFA/DEM_PF_Topo.asc",
                     "avaframe-testCom1DFA/REL/relParabola.shp", [2880, 3300, -4060, -3940], 2.0)
    data["cover"] = {"thickness_m": 2.0, "path": str(ent)}
    case = build_case(parse_scenario(data))
    cover = case.state.position[case.state.kind == Kind.ERODIBLE]
    (poly, _), = tr.read_polygons(ent)
    assert len(cover) > 100 and tr.inside(poly, cover[:, 0], cover[:, 1]).all()
    area = 0.5 * abs(np.dot(poly[:, 0], np.roll(poly[:, 1], -1))
                     - np.dot(poly[:, 1], np.roll(poly[:, 0], -1)))
    assert len(cover) == pytest.approx(area / 2.0 ** 2, rel=0.1)  # one layer of 2 m
    with pytest.raises(ScenarioError, match="cover: .*at most one of path and coordinates_m"):
        parse_scenario({**data, "cover": {"thickness_m": 2.0, "path": str(ent),
                                          "coordinates_m": [[0, 0], [1, 0], [1, 1]]}})
