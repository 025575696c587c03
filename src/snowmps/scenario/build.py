"""Scenario -> runnable :class:`snowmps.cases.base.Case` (model + initial state).

Frames: x runs down the chute (horizontal), y across, z up; gravity is vertical. Releases are
blocks lying on the slope, covers lie on the bed normal to it, obstacles stand on the flat
runout or on the DEM's terrain, displacing its wall particles (docs/scenarios.md).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..case import Case, Grid, Raster, snow_masses
from ..geometry import (profile_cover_2d, profile_layer_2d, rotated_block, thin_out,
                        wall_layout)
from ..model import MPSModel
from ..params import declarations, scenario_key
from ..physics.erosion import ErosionDeposition
from ..physics.rheology import Rheology
from ..settings import numerics_options
from ..validity import outside_validated
from ..walls import geometry as wall_geometry, prepare_state
from ..state import Kind, ParticleState
from .chute import _across, chute_geometry, chute_profile, chute_walls
from .errors import ScenarioError
from .layering import check_release_thickness, cover_layers, evenly_spread
from .ground import ChuteGround, DemGround
from .obstacles import (BASE, BUILDERS, PLACED_ON_CHUTE, check_apart, chute_bodies, overlaps,
                        place, surface_bodies, thinnest)
from .paths import resolve_path
from .terrain import check_crs
from .resources import (BYTES_PER_PARTICLE, available_memory, check_memory, defined_snow,
                        read_terrain_dem)
from .schema import Scenario



def build_model(sc: Scenario) -> MPSModel:
    """The model of a scenario: the snow's material and law, Eq. 23's thresholds and every
    ``[numerics]`` option, each read under its declared scenario key (snowmps/settings.py)."""
    s = sc.snow
    return MPSModel(
        dim=sc.dim, spacing=sc.spacing_m, density=s.density_kg_m3,
        kinematic_viscosity=s.plastic_viscosity_pa_s / s.density_kg_m3,
        gravity=(0.0, 0.0, -9.81),
        rheology=Rheology(**_table(Rheology, s)),
        erosion=ErosionDeposition(**_table(ErosionDeposition, sc.erosion)),
        **{name: getattr(sc.numerics, scenario_key(name, p))
           for name, (p, _) in numerics_options().items()})


def _table(group, table) -> dict:
    """A settings group's parameters from the scenario table that declares them."""
    return {name: getattr(table, scenario_key(name, p))
            for name, (p, _) in declarations(group).items()}


def _release(r, t, slope_deg, width, l0, dim, lift, what="release"):
    a = np.radians(slope_deg)
    check_release_thickness(r.thickness_m, l0, what, r.below_one_layer)
    if r.distance_from_top_m + r.length_m > t.slope_length_m + 1e-9:
        raise ScenarioError(f"release: distance_from_top_m + length_m = "
                            f"{r.distance_from_top_m + r.length_m:g} m is beyond the slope "
                            f"({t.slope_length_m:g} m long)")
    w = width if r.width_m is None else r.width_m
    if w > width + 1e-9:
        raise ScenarioError(f"release: width_m = {w:g} m is wider than the chute "
                            f"({width:g} m)")
    z0 = t.slope_length_m * np.sin(a)
    d = max(r.distance_from_top_m, l0)  # clear of the back wall
    origin = [d * np.cos(a) + lift * np.sin(a), z0 - d * np.sin(a) + lift * np.cos(a)]
    block = rotated_block(origin, min(r.length_m, t.slope_length_m - d), r.thickness_m,
                          slope_deg, l0)
    pts = _across(block, width, l0, dim)
    if dim == 3 and w < width:
        pts = pts[np.abs(pts[:, 1] - 0.5 * width) < 0.5 * w]
    return pts


def resolved(sc: Scenario, base_dir: Path | None) -> dict:
    """The scenario as plain data with every default filled in and its data files as
    absolute paths: what the run's record keeps (output/record.py)."""
    data = sc.model_dump(mode="json")
    if data["terrain"].get("path"):
        data["terrain"]["path"] = str(resolve_path(data["terrain"]["path"], base_dir,
                                                   "terrain.path").resolve())
    for r in (data["release"] + data["obstacles"]
              + ([data["cover"]] if data.get("cover") else [])):
        if r.get("path"):
            r["path"] = str(resolve_path(r["path"], base_dir).resolve())
    return data


def build_case(sc: Scenario, base_dir: Path | None = None) -> Case:
    """The case of a scenario; first makes sure it fits in memory (scenario/resources.py).
    The case carries the snow as the scenario defines it (``Case.defined_snow``), so that a
    thickness the particles round to whole layers shows beside the particles' mass."""
    dem = read_terrain_dem(sc, base_dir) if sc.terrain.type == "dem" else None
    check_memory(sc, base_dir, dem)
    if dem is not None:
        case = _build_dem_case(sc, base_dir, dem)
    elif sc.terrain.type == "tank":
        case = _build_tank_case(sc)
    else:
        case = _build_chute_case(sc, base_dir)
    case.defined_snow = defined_snow(sc, base_dir, dem)
    return case


def _build_chute_case(sc: Scenario, base_dir: Path | None) -> Case:
    if any(r.type == "block" for r in sc.release):
        raise ScenarioError("release: a block release belongs in a tank (terrain.type = "
                            "\"tank\"); on a chute use type = \"box\"")
    model = build_model(sc)
    l0, dim, t = sc.spacing_m, sc.dim, sc.terrain
    inner, layers = wall_layout(model.discretisation)
    width = round(t.width_m / l0) * l0
    if width < l0:
        raise ScenarioError(f"terrain.width_m = {t.width_m} m is less than one particle "
                            f"spacing ({l0} m)")
    xs, zs = chute_profile(t.slope_deg, t.slope_length_m, t.runout_length_m,
                           t.side_wall_height_m)
    if model.walls.wall_model == "surface":  # the walls are geometry (chute_geometry)
        walls, wall_kind, wall_depth = np.zeros((0, 3)), np.zeros(0, np.int8), np.zeros(0)
    else:
        walls, wall_kind, wall_depth = chute_walls(xs, zs, width, l0, dim, layers, inner,
                                                   t.side_wall_height_m)
    x1, x_end = xs[2], xs[-1]

    parts = []  # (positions, kinds, depths, tags)
    names = []
    placed = []  # walls and meshes, with their bodies (obstacles.place)
    placed_at = {}  # obstacle index -> its entry in placed
    for k, o in enumerate(sc.obstacles):
        if dim == 2:  # the x-z strip is one particle wide: every obstacle would span it
            raise ScenarioError(f"obstacles.{k} ({o.name}): {o.type} obstacles need dim = 3 "
                                "(in 2D the strip is one particle wide, so stakes or a notched "
                                "board would be a solid wall across the flow)")
        if o.type in PLACED_ON_CHUTE:
            placed.append(place(o, k, ChuteGround(width, x1, x_end, l0), l0, inner, layers,
                                base_dir))
            placed_at[k] = placed[-1]
            p, kd, dp = placed[-1].points, placed[-1].kind, placed[-1].depth
        else:
            if hasattr(o, "position_x_m") and not (x1 <= o.position_x_m < x_end):
                raise ScenarioError(f"obstacles.{k} ({o.name}): position_x_m = "
                                    f"{o.position_x_m:g} m must be on the runout, in "
                                    f"[{x1:.4g}, {x_end:.4g}) m")
            p, kd, dp = BUILDERS[o.type](o, width, l0, dim, inner)
        if len(p) == 0 and model.walls.wall_model != "surface":  # a surface is exact
            raise ScenarioError(f"obstacles.{k} ({o.name}): smaller than one particle spacing "
                                f"({l0} m); make it larger or the spacing finer")
        parts.append((p, kd, dp, np.full(len(p), k, np.int16)))
        names.append(o.name)
    check_apart([p[0] for p in parts], names, l0)
    obstacle_pts = np.vstack([p[0] for p in parts]) if parts else np.zeros((0, 3))
    geometry = chute_geometry(xs, zs, width, dim, model.re_laplacian)
    if model.walls.wall_model == "surface":
        for k, o in enumerate(sc.obstacles):
            geometry.bodies += (surface_bodies(placed_at[k], k, o.name, BASE)
                                if k in placed_at else chute_bodies(o, k, width, dim))
        geometry.thinnest = thinnest(sc.obstacles, geometry.bodies)

    cover = np.zeros((0, 3))
    lift = 0.0
    if sc.cover is not None:
        c = sc.cover
        if dim == 2 and (c.path is not None or c.coordinates_m is not None):
            raise ScenarioError("cover: polygons need dim = 3 (in 2D use from_x_m, to_x_m)")
        cover, slots = _chute_cover(c, xs[1:-1], zs[1:-1], width, l0, dim, base_dir)
        if len(obstacle_pts):
            cover = cover[_far_from(cover, obstacle_pts, 0.5 * l0)
                          & ~overlaps(cover, placed, l0)]
        if c.from_x_m <= l0 < c.to_x_m:
            lift = slots * l0

    snow = np.vstack([_release(r, t, t.slope_deg, width, l0, dim, lift, f"release.{k}")
                      for k, r in enumerate(sc.release)])
    if len(obstacle_pts) and not (_far_from(snow, obstacle_pts, 0.5 * l0).all()
                                  and not overlaps(snow, placed, l0).any()):
        raise ScenarioError("release overlaps an obstacle; move the obstacle or the release")
    if len(snow) != thin_out(snow, 0.5 * l0).sum():
        raise ScenarioError("release areas overlap each other")

    pos = [snow, cover, walls] + [p[0] for p in parts]
    kind = [np.full(len(snow), Kind.MOVING, np.int8), np.full(len(cover), Kind.ERODIBLE, np.int8),
            wall_kind] + [p[1] for p in parts]
    depth = [np.zeros(len(snow) + len(cover)), wall_depth] + [p[2] for p in parts]
    tag = [np.full(len(snow) + len(cover) + len(walls), -1, np.int16)] + [p[3] for p in parts]
    state = ParticleState.from_positions(np.vstack(pos), np.concatenate(kind),
                                         np.concatenate(depth))
    state.tag = np.concatenate(tag)
    cs = 2 * l0
    nx = int(np.ceil(x_end / cs))
    grid = Grid(0.0, 0.0 if dim == 3 else -0.5 * cs, cs, nx,
                int(np.ceil(width / cs)) if dim == 3 else 1)
    xc = (np.arange(grid.nx) + 0.5) * cs
    cos = np.tile(np.where(xc < x1, np.cos(np.radians(t.slope_deg)), 1.0), grid.ny)
    return Case(name=sc.name, description=sc.description or sc.name, model=model,
                state=prepare_state(state, model),
                end_time=sc.end_time_s, output_interval=sc.output.interval_s,
                front_percentile=sc.output.front_percentile,
                stop_at_rest=sc.output.stop_at_rest_s, rest_fraction=sc.output.rest_fraction,
                flow_direction=np.array([1.0, 0.0, 0.0]), front_origin=0.0,
                raster=Raster(grid, cos), obstacles=tuple(names), runout_start_x=float(x1),
                walls=geometry,
                parameters=dict(scenario=resolved(sc, base_dir), wall_layers=layers,
                                runout_start_x_m=float(x1), chute_end_x_m=float(x_end)))


def _build_tank_case(sc: Scenario) -> Case:
    """Fluid blocks in a box tank (cases/tanks.py geometry): the water cases as scenarios."""
    from ..cases.tanks import snap
    from ..geometry import lattice_block, tank_walls

    if sc.obstacles or sc.cover is not None:
        raise ScenarioError("terrain: a tank takes release blocks only (no cover, obstacles)")
    model = build_model(sc)
    l0, dim, t = sc.spacing_m, sc.dim, sc.terrain
    inner, layers = wall_layout(model.discretisation)
    try:
        size = [snap(t.length_m, l0, "terrain.length_m"), snap(t.width_m, l0, "terrain.width_m"),
                snap(t.height_m, l0, "terrain.height_m")]
        blocks = []
        for k, r in enumerate(sc.release):
            if r.type != "block":
                raise ScenarioError(f"release.{k}: in a tank a release is a block")
            lo = [round(v / l0) * l0 for v in r.lo_m]
            hi = [lo[a] + snap(r.hi_m[a] - r.lo_m[a], l0, f"release.{k} size") for a in range(3)]
            if any(lo[a] < -1e-9 or hi[a] > size[a] + 1e-9 for a in (0, 2)) or (
                    dim == 3 and (lo[1] < -1e-9 or hi[1] > size[1] + 1e-9)):
                raise ScenarioError(f"release.{k}: the block {r.lo_m} .. {r.hi_m} m is not "
                                    f"inside the tank [0, 0, 0] .. {size} m")
            blocks.append(lattice_block(lo, hi, l0, dim))
    except ValueError as e:
        raise ScenarioError(str(e)) from None
    fluid = np.vstack(blocks)
    if len(fluid) != thin_out(fluid, 0.5 * l0).sum():
        raise ScenarioError("release blocks overlap each other")
    walls, wall_kind, wall_depth = tank_walls([0, 0, 0], size, l0, dim, layers, inner,
                                              with_depth=True)
    state = ParticleState.from_positions(
        np.vstack([fluid, walls]),
        np.concatenate([np.full(len(fluid), Kind.MOVING, np.int8), wall_kind]),
        np.concatenate([np.zeros(len(fluid)), wall_depth]))
    return Case(name=sc.name, description=sc.description or sc.name, model=model,
                state=prepare_state(state, model),
                end_time=sc.end_time_s, output_interval=sc.output.interval_s,
                front_percentile=sc.output.front_percentile,
                stop_at_rest=sc.output.stop_at_rest_s, rest_fraction=sc.output.rest_fraction,
                walls=wall_geometry.tank([0, 0, 0], size, dim, margin=model.re_laplacian),
                parameters=dict(scenario=resolved(sc, None), wall_layers=layers,
                                tank_m=size))


def _build_dem_case(sc: Scenario, base_dir: Path | None, dem) -> Case:
    from . import terrain as tr

    if sc.dim != 3:
        raise ScenarioError("dim: DEM terrain needs dim = 3")
    model = build_model(sc)
    l0, t = sc.spacing_m, sc.terrain
    inner, layers = wall_layout(model.discretisation)
    try:
        xmin, xmax, ymin, ymax = t.extent_m
        bx0, bx1, by0, by1 = dem.bounds
        if xmin < bx0 or xmax > bx1 or ymin < by0 or ymax > by1:
            raise ScenarioError(f"terrain.extent_m {t.extent_m} is not inside the DEM "
                                f"[{bx0:g}, {bx1:g}] x [{by0:g}, {by1:g}] m")
        surface = tr.Surface(dem)
        surfaces = model.walls.wall_model == "surface"
        if surfaces:  # the terrain as a height field: no wall particles at all
            walls, wall_kind, wall_depth = np.zeros((0, 3)), np.zeros(0, np.int8), np.zeros(0)
        else:
            walls, wall_kind, wall_depth = tr.terrain_walls(surface, t.extent_m, l0, layers,
                                                            inner)
        ground = DemGround(surface, t.extent_m, l0, layers, dem.crs)
        placed = [place(o, k, ground, l0, inner, layers, base_dir)
                  for k, o in enumerate(sc.obstacles)]
        check_apart([pl.points for pl in placed], [o.name for o in sc.obstacles], l0)
        gx, gy = tr.lattice_xy(t.extent_m, l0)
        cover = np.zeros((0, 3))
        slots = 0
        if sc.cover is not None:
            c = sc.cover
            sel = (gx >= c.from_x_m) & (gx < c.to_x_m)
            if c.path is not None or c.coordinates_m is not None:
                sel &= _in_cover_polygons(c, base_dir, gx, gy, dem)
            full, fraction = cover_layers(c.thickness_m, l0, c.partial_layer)
            slots = full + (fraction > 0)  # layer-major: the sparse top layer comes last
            cover = tr.layer_on_surface(surface, gx[sel], gy[sel], l0, slots * l0, "cover")
            if fraction:
                keep = np.ones(len(cover), bool)
                ix, iy = np.round((gx[sel] - gx.min()) / l0), np.round((gy[sel] - gy.min()) / l0)
                keep[full * int(sel.sum()):] = evenly_spread(fraction, ix, iy)
                cover = cover[keep]
        snow = []
        for k, r in enumerate(sc.release):
            if r.type != "polygon":
                raise ScenarioError(f"release.{k}: on DEM terrain a release is a polygon")
            if r.coordinates_m:
                polys = [(np.asarray(r.coordinates_m, float), None)]
            else:
                where = resolve_path(r.path, base_dir, f"release.{k}.path")
                polys = tr.read_polygons(where, f"release.{k}.path")
                check_crs(dem, tr.polygons_crs(where, f"release.{k}.path"), where,
                           f"release.{k}.path")
            for poly, attr in polys:
                thickness = r.thickness_m if r.thickness_m is not None else attr
                if thickness is None or not thickness > 0:
                    raise ScenarioError(f"release.{k}: no thickness_m and no positive "
                                        "'thickness' attribute in the file")
                sel = tr.inside(poly, gx, gy)
                if not sel.any():
                    raise ScenarioError(f"release.{k}: the polygon holds no lattice point of "
                                        f"the terrain extent (is it off the terrain, or "
                                        f"smaller than l0 = {l0} m?)")
                check_release_thickness(thickness, l0, f"release.{k}", r.below_one_layer)
                total = slots * l0 + thickness if slots else thickness
                block = tr.layer_on_surface(surface, gx[sel], gy[sel], l0, total, f"release.{k}")
                # layer-major order: the first layers are the cover's place
                snow.append(block[slots * int(sel.sum()):])
        snow = np.vstack(snow)
        snow = snow[thin_out(snow, 0.5 * l0)]  # layers along converging normals crowd
        if len(cover):
            cover = cover[thin_out(cover, 0.5 * l0)]
    except tr.TerrainError as e:
        raise ScenarioError(str(e)) from None
    if len(cover) and len(snow):
        cover = cover[_far_from(cover, snow, 0.5 * l0)]
    for k, pl in enumerate(placed):  # obstacles displace terrain walls and cover, not snow
        if overlaps(snow, [pl], l0).any():
            raise ScenarioError(f"release overlaps an obstacle (obstacles.{k}, "
                                f"{sc.obstacles[k].name}); move the obstacle or the release")
    if placed:
        free = ~overlaps(walls, placed, l0)
        walls, wall_kind, wall_depth = walls[free], wall_kind[free], wall_depth[free]
        cover = cover[~overlaps(cover, placed, l0)]
    pos = np.vstack([snow, cover, walls] + [pl.points for pl in placed])
    kind = np.concatenate([np.full(len(snow), Kind.MOVING, np.int8),
                           np.full(len(cover), Kind.ERODIBLE, np.int8), wall_kind]
                          + [pl.kind for pl in placed])
    depth = np.concatenate([np.zeros(len(snow) + len(cover)), wall_depth]
                           + [pl.depth for pl in placed])
    state = ParticleState.from_positions(pos, kind, depth)
    state.tag = np.concatenate([np.full(len(snow) + len(cover) + len(walls), -1, np.int16)]
                               + [np.full(len(pl.points), k, np.int16)
                                  for k, pl in enumerate(placed)])
    # flow direction: down the fall line at the release's centre
    c = snow.mean(axis=0)
    n = surface.normal(np.array([c[0]]), np.array([c[1]]), l0)[0]
    down = np.array([n[0], n[1], 0.0])
    down = down / np.linalg.norm(down) if np.linalg.norm(down) > 0 else np.array([1.0, 0, 0])
    bx0, _, by0, _ = dem.bounds
    cs = dem.cellsize
    xmin, xmax, ymin, ymax = t.extent_m
    i0, i1 = int(np.floor((xmin - bx0) / cs)), int(np.ceil((xmax - bx0) / cs))
    j0, j1 = int(np.floor((ymin - by0) / cs)), int(np.ceil((ymax - by0) / cs))
    grid = Grid(bx0 + i0 * cs, by0 + j0 * cs, cs, i1 - i0, j1 - j0, dem.crs)
    gxc, gyc = grid.centres()
    cos = surface.normal(gxc.ravel(), gyc.ravel(), l0)[:, 2]
    cos = np.where(np.isfinite(cos), cos, 1.0)
    return Case(name=sc.name, description=sc.description or sc.name, model=model,
                state=prepare_state(state, model),
                end_time=sc.end_time_s, output_interval=sc.output.interval_s,
                front_percentile=sc.output.front_percentile,
                stop_at_rest=sc.output.stop_at_rest_s, rest_fraction=sc.output.rest_fraction,
                flow_direction=down, front_origin=float(c @ down), raster=Raster(grid, cos),
                walls=_terrain_geometry(dem, t.extent_m, model.re_laplacian,
                                        list(zip(sc.obstacles, placed)) if surfaces else []),
                obstacles=tuple(o.name for o in sc.obstacles),
                parameters=dict(scenario=resolved(sc, base_dir),
                                wall_layers=layers, dem=str(t.path),
                                dem_cellsize_m=dem.cellsize))


def _terrain_geometry(dem, extent, margin, obstacles=()):
    """The DEM under the extent (and a margin of cells) as a height-field body, and the
    ``obstacles`` ((scenario entry, Placed) pairs) as theirs (they reach down to below the
    lowest terrain, where the height field hides them); the domain is the extent over the
    terrain's heights there."""
    xmin, xmax, ymin, ymax = extent
    cs = dem.cellsize
    pad = margin + 2 * cs
    ix = np.flatnonzero((dem.x >= xmin - pad) & (dem.x <= xmax + pad))
    iy = np.flatnonzero((dem.y >= ymin - pad) & (dem.y <= ymax + pad))
    z = dem.z[iy[0]:iy[-1] + 1, ix[0]:ix[-1] + 1]
    inner = z[np.isfinite(z)]
    z = np.where(np.isfinite(z), z, inner.max() if inner.size else 0.0)  # outside the reach
    bodies = [wall_geometry.height_field(dem.x[ix[0]], dem.y[iy[0]], cs, z)]
    lo = np.array([xmin - margin, ymin - margin, float(inner.min()) - margin])
    hi = np.array([xmax + margin, ymax + margin, np.inf])
    for k, (o, pl) in enumerate(obstacles):
        bodies += surface_bodies(pl, k, o.name, float(inner.min()) - margin)
    return wall_geometry.WallGeometry(bodies, (lo, hi),
                                      thinnest([o for o, _ in obstacles], bodies))


def _chute_cover(c, xs, zs, width, l0, dim, base_dir):
    """The erodible cover on the chute's bed profile (xs, zs) and the number of layer slots it
    takes (a release over it starts above them): its full layers and, for the thickness short
    of a whole layer, a sparse top layer (scenario/layering.py)."""
    full, fraction = cover_layers(c.thickness_m, l0, c.partial_layer)
    polygons = c.path is not None or c.coordinates_m is not None
    parts = []
    if full:
        pts = _across(profile_cover_2d(xs, zs, l0, full * l0, (c.from_x_m, c.to_x_m)),
                      width, l0, dim)
        parts.append(pts[_in_cover_polygons(c, base_dir, pts[:, 0], pts[:, 1])]
                     if polygons else pts)
    if fraction:
        top = profile_layer_2d(xs, zs, l0, (full + 0.5) * l0)  # in order along the bed
        pts = _across(top, width, l0, dim)
        across = 1 if dim == 2 else len(pts) // len(top)
        i, j = np.repeat(np.arange(len(top)), across), np.tile(np.arange(across), len(top))
        sel = (pts[:, 0] >= c.from_x_m) & (pts[:, 0] < c.to_x_m)
        if polygons:
            sel &= _in_cover_polygons(c, base_dir, pts[:, 0], pts[:, 1])
        pts, i, j = pts[sel], i[sel], j[sel]
        parts.append(pts[evenly_spread(fraction, i, j if dim == 3 else None)])
    return (np.vstack(parts) if parts else np.zeros((0, 3))), full + (fraction > 0)


def _in_cover_polygons(c, base_dir, x, y, dem=None) -> np.ndarray:
    """Which points (x, y) lie inside the cover's polygons (cover.path or .coordinates_m)."""
    from . import terrain as tr

    if c.coordinates_m is not None:
        polys = [np.asarray(c.coordinates_m, float)]
    else:
        where = resolve_path(c.path, base_dir, "cover.path")
        polys = [p for p, _ in tr.read_polygons(where, "cover.path")]
        if dem is not None:
            check_crs(dem, tr.polygons_crs(where, "cover.path"), where, "cover.path")
    sel = np.zeros(len(x), bool)
    for poly in polys:
        sel |= tr.inside(poly, x, y)
    if not sel.any():
        raise ScenarioError("cover: its polygons hold no lattice point of the terrain (are "
                            "they off the terrain, or in other coordinates?)")
    return sel


def _far_from(points, others, distance):
    from scipy.spatial import cKDTree

    d, _ = cKDTree(others).query(points, k=1)
    return d >= distance


def summary(case: Case) -> dict:
    """What ``snowmps check`` prints: counts per kind, domain size, estimated memory."""
    s = case.state
    lo, hi = s.position.min(axis=0), s.position.max(axis=0)
    per_obstacle = {name: int((s.tag == k).sum())
                    for k, name in enumerate(case.obstacles)}
    return dict(name=case.name, particles=s.size, counts=s.counts(),
                domain_m=dict(lo=lo.round(4).tolist(), hi=hi.round(4).tolist()),
                obstacles=per_obstacle,
                snow_mass_kg=float((s.count(Kind.MOVING) + s.count(Kind.ERODIBLE))
                                   * case.model.particle_mass),
                masses=snow_masses(case, s.count(Kind.MOVING), s.count(Kind.ERODIBLE)),
                outside_validated=outside_validated(case),
                estimated_memory_MiB=round(s.size * BYTES_PER_PARTICLE / 2**20, 1),
                available_memory_MiB=round(available_memory() / 2**20, 1),
                end_time_s=case.end_time, spacing_m=case.model.spacing)
