"""What a scenario will cost before it is built: particle count and memory.

A particle spacing a little too fine for the machine would otherwise fill the memory while the
particles are generated, long before the run could say why. The estimate below needs only the
scenario's dimensions (and, for a DEM, the DEM itself to measure the surface area), so it is
made first, in :func:`snowmps.scenario.build.build_case`, and a scenario that cannot fit is an
error naming ``spacing_m`` and a spacing that would fit (docs/robustness.md).

Counts: snow volume / l0^dim, wall area / l0^(dim-1) x the number of wall layers. They agree
with the built cases within about 20 % (tests/test_resources.py); memory is the count times
the measured ``BYTES_PER_PARTICLE``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..geometry import inner_wall_layers_needed, wall_layers_needed
from ..memory import BYTES_PER_PARTICLE, available_memory, finest_spacing_that_fits
from .errors import ScenarioError
from .layering import laid_thickness
from .paths import resolve_path
from .schema import Scenario



def _polygon_area(xy: np.ndarray) -> float:
    x, y = xy[:, 0], xy[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


def read_terrain_dem(sc: Scenario, base_dir: Path | None):
    """The scenario's DEM (terrain.path), read once per build and shared by the estimate and
    the build; a TerrainError becomes a ScenarioError."""
    from .terrain import TerrainError, read_dem

    try:
        return read_dem(resolve_path(sc.terrain.path, base_dir, "terrain.path"))
    except TerrainError as e:
        raise ScenarioError(str(e)) from None


def _dem_area(sc: Scenario, dem) -> float:
    """Surface area (m^2) of the DEM inside the terrain extent (slopes included)."""
    xmin, xmax, ymin, ymax = sc.terrain.extent_m
    zy, zx = np.gradient(dem.z, dem.y, dem.x)
    stretch = np.sqrt(1 + zx * zx + zy * zy)
    sel = ((dem.x >= xmin) & (dem.x <= xmax))[None, :] & ((dem.y >= ymin)
                                                          & (dem.y <= ymax))[:, None]
    mean = float(np.nanmean(stretch[sel])) if sel.any() else 1.0
    return (xmax - xmin) * (ymax - ymin) * (mean if np.isfinite(mean) else 1.0)


def whole_layers(thickness: float, l0: float) -> float:
    """A thickness as the particles lay it: whole layers of l0, at least one."""
    return max(1.0, np.floor(thickness / l0 + 0.5)) * l0


def _release_volume(sc: Scenario, base_dir: Path | None, layered: bool = True) -> float:
    """Snow volume (m^3; m^2 in 2D) of the release areas, thicknesses in whole layers (as the
    particles lay them) or, with ``layered=False``, as the scenario gives them."""
    from .terrain import TerrainError, read_polygons

    l0, t, total = sc.spacing_m, sc.terrain, 0.0

    def thick(thickness):
        return whole_layers(thickness, l0) if layered else thickness

    for k, r in enumerate(sc.release):
        if r.type == "block":
            ext = np.subtract(r.hi_m, r.lo_m)
            total += ext[0] * ext[2] * (ext[1] if sc.dim == 3 else 1.0)
        elif r.type == "box":
            w = 1.0 if sc.dim == 2 else (r.width_m or t.width_m)
            total += r.length_m * w * thick(r.thickness_m)
        elif r.coordinates_m:
            total += (_polygon_area(np.asarray(r.coordinates_m, float))
                      * thick(r.thickness_m or 0))
        else:
            try:
                polys = read_polygons(resolve_path(r.path, base_dir, f"release.{k}.path"),
                                      f"release.{k}.path")
            except TerrainError as e:
                raise ScenarioError(str(e)) from None
            for poly, attr in polys:
                total += _polygon_area(np.asarray(poly, float)) * thick(r.thickness_m
                                                                        or attr or 0)
    return total


def _obstacle_volume(o, k: int, sc: Scenario, base_dir: Path | None, layers: int,
                     dem) -> float:
    """Solid volume (m^3; m^2 in 2D) of an obstacle, an upper bound for its particles: a
    mesh's whole volume (its deep interior is in fact left out), a wall's trapezoid with
    its foundation (``layers`` l0 deep)."""

    l0, dim, t = sc.spacing_m, sc.dim, sc.terrain
    if o.type in ("stakes", "board") and t.type != "chute":
        return 0.0  # the build says they need the chute
    if o.type == "stakes":
        if dim == 2:
            return o.diameter_m * o.height_m
        n = int(np.floor((t.width_m - o.diameter_m) / (o.diameter_m + o.gap_m))) + 1
        return n * np.pi * (0.5 * o.diameter_m) ** 2 * o.height_m
    if o.type == "board":
        return o.thickness_m * o.height_m * (1.0 if dim == 2 else t.width_m)
    if o.type == "box":
        ext = np.subtract(o.hi_m, o.lo_m)
        return ext[0] * ext[2] * (1.0 if dim == 2 else ext[1])
    if o.type == "mesh":
        from .mesh import read_stl

        c = read_stl(resolve_path(o.path, base_dir, f"obstacles.{k}.path"), f"obstacles.{k}.path",
                     o.scale, o.offset_m)
        return abs(float(np.einsum("ij,ij->i", c[:, 0], np.cross(c[:, 1], c[:, 2])).sum()) / 6)
    if o.type == "wall":
        from .wall import face_slopes, read_line

        if o.points_m is not None:
            xy, crest, slope = np.asarray(o.points_m, float), None, None
        else:
            line = read_line(resolve_path(o.path, base_dir, f"obstacles.{k}.path"),
                             f"obstacles.{k}.path")
            xy, crest, slope = line.xy, line.crest_z, line.slope_deg
        length = float(np.hypot(*np.diff(xy, axis=0).T).sum())
        h = o.height_m
        if h is None and crest is not None and t.type == "dem":
            from .terrain import Surface

            ground = Surface(dem).elevation(xy[:, 0], xy[:, 1])
            h = float(np.nanmax(np.maximum(crest - ground, 0.0)))
        h = h or 0.0
        base = o.crest_thickness_m + sum(h / np.tan(np.radians(a))
                                         for a in face_slopes(o, slope) if a < 90)
        return length * (0.5 * (o.crest_thickness_m + base) * h + base * layers * l0)
    return 0.0


def _cover_polygon_area(sc: Scenario, base_dir: Path | None) -> float | None:
    """Plan area (m^2) of the cover's polygons, None without polygons."""
    from .terrain import TerrainError, read_polygons

    c = sc.cover
    if c.coordinates_m is not None:
        return _polygon_area(np.asarray(c.coordinates_m, float))
    if c.path is None:
        return None
    try:
        polys = read_polygons(resolve_path(c.path, base_dir, "cover.path"), "cover.path")
    except TerrainError as e:
        raise ScenarioError(str(e)) from None
    return sum(_polygon_area(np.asarray(p, float)) for p, _ in polys)


def _cover_area(sc: Scenario, base_dir: Path | None, dem=None) -> float:
    """Bed area (m^2; m in 2D) the cover lies on: the chute's bed (its length along the
    profile, less the end walls), or the DEM's surface inside the extent, the cover's x range
    and (at most) its polygons; 0 without a cover or in a tank."""
    from .chute import chute_profile

    t, dim = sc.terrain, sc.dim
    if sc.cover is None or t.type == "tank":
        return 0.0
    if t.type == "dem":
        if dem is None:
            dem = read_terrain_dem(sc, base_dir)
        area = _dem_area(sc, dem)
        xmin, xmax = t.extent_m[:2]
        lo, hi = max(xmin, sc.cover.from_x_m), min(xmax, sc.cover.to_x_m)
        cover_area = area * max(hi - lo, 0.0) / (xmax - xmin)
        polygons = _cover_polygon_area(sc, base_dir)
        if polygons is not None:  # inside the polygons and the extent, at most
            cover_area = min(cover_area, polygons * area / ((xmax - xmin)
                                                            * (t.extent_m[3] - t.extent_m[2])))
        return cover_area
    xs, zs = chute_profile(t.slope_deg, t.slope_length_m, t.runout_length_m,
                           t.side_wall_height_m)
    bx, bz = np.asarray(xs[1:-1], float), np.asarray(zs[1:-1], float)  # slope and runout
    lo = np.clip(sc.cover.from_x_m, bx[:-1], bx[1:])
    hi = np.clip(sc.cover.to_x_m, bx[:-1], bx[1:])
    # each segment's length times the share of its horizontal extent the cover's x range holds
    bed = float((np.hypot(np.diff(bx), np.diff(bz)) * (hi - lo) / np.diff(bx)).sum())
    return bed * (1.0 if dim == 2 else t.width_m)


def defined_snow(sc: Scenario, base_dir: Path | None = None, dem=None) -> dict:
    """The snow as the scenario defines it, area x thickness (m^3; m^2 per metre in 2D), before
    the particles round each thickness to whole layers of l0: ``release`` and ``cover``
    (estimates for the cover, as for the particle count: its bed area from the profile or the
    DEM's surface), and the thinnest release's thickness (m, ``thinnest_release_m``)."""
    cover = 0.0 if sc.cover is None else _cover_area(sc, base_dir, dem) * sc.cover.thickness_m
    return dict(release=_release_volume(sc, base_dir, layered=False), cover=cover,
                thinnest_release_m=_thinnest_release(sc, base_dir))


def _thinnest_release(sc: Scenario, base_dir: Path | None) -> float | None:
    """The smallest thickness (m) among the release areas (a block: its height)."""
    from .terrain import read_polygons

    found = []
    for k, r in enumerate(sc.release):
        if r.type == "block":
            found.append(r.hi_m[2] - r.lo_m[2])
        elif r.thickness_m is not None:
            found.append(r.thickness_m)
        elif r.path is not None:  # the file's thickness attributes (read by the estimate)
            polys = read_polygons(resolve_path(r.path, base_dir, f"release.{k}.path"),
                                  f"release.{k}.path")
            found += [attr for _, attr in polys if attr]
    return float(min(found)) if found else None


def estimate_particles(sc: Scenario, base_dir: Path | None = None, dem=None) -> dict:
    """Estimated particle counts per group (snow, cover, walls) and in all; ``dem``: the
    terrain's DEM if already read (read_terrain_dem), else it is read here."""
    from .chute import chute_profile

    l0, dim, t = sc.spacing_m, sc.dim, sc.terrain
    re_d, re_l = sc.numerics.radius_density_l0, sc.numerics.radius_laplacian_l0
    layers = wall_layers_needed(re_d, re_l, inner_wall_layers_needed(re_d))
    if t.type == "tank":
        w = t.width_m + 2 * layers * l0
        if dim == 2:
            walls = layers * (t.length_m + 2 * layers * l0 + 2 * t.height_m) / l0
        else:
            walls = layers * ((t.length_m + 2 * layers * l0) * w
                              + 2 * t.height_m * (t.length_m + w)) / l0 ** 2
    elif t.type == "dem":
        if dem is None:
            dem = read_terrain_dem(sc, base_dir)
        walls = layers * _dem_area(sc, dem) / l0 ** 2
    else:
        xs, zs = chute_profile(t.slope_deg, t.slope_length_m, t.runout_length_m,
                               t.side_wall_height_m)
        path = float(np.hypot(np.diff(xs), np.diff(zs)).sum())
        if dim == 2:
            walls = layers * path / l0
        else:
            # the bed reaches under the side walls, which stand layers * l0 thick
            bed = t.width_m + 2 * layers * l0
            walls = layers * path * (bed + 2 * t.side_wall_height_m) / l0 ** 2
    cover = 0.0
    if sc.cover is not None:  # as laid (scenario/layering.py)
        cover = (_cover_area(sc, base_dir, dem)
                 * laid_thickness(sc.cover.thickness_m, l0, sc.cover.partial_layer) / l0 ** dim)
    snow = _release_volume(sc, base_dir) / l0 ** dim
    solids = sum(_obstacle_volume(o, k, sc, base_dir, layers, dem)
                 for k, o in enumerate(sc.obstacles)) / l0 ** dim
    if sc.numerics.wall_refinement == 2:  # guards: 2^(d-1) - 1 more per face particle
        walls *= 1.0 + (2 ** (dim - 1) - 1) / layers
    if sc.numerics.walls == "surface":  # walls and obstacles are geometry, not particles
        walls = solids = 0
    counts = dict(snow=int(snow), cover=int(cover), walls=int(walls), obstacles=int(solids))
    counts["total"] = sum(counts.values())
    return counts


def check_memory(sc: Scenario, base_dir: Path | None = None, dem=None) -> dict:
    """Raise ScenarioError when the scenario cannot fit in memory; returns the estimate."""
    counts = estimate_particles(sc, base_dir, dem)
    need = counts["total"] * BYTES_PER_PARTICLE
    have = available_memory()
    if need > have:
        # snow scales as l0^-dim, walls and cover (layers of fixed count) as l0^-(dim-1)
        volume = counts["snow"] + counts.get("obstacles", 0)
        surface = counts["walls"] + counts["cover"]
        d = sc.dim

        def need_bytes(l0):
            k = l0 / sc.spacing_m
            return (volume / k ** d + surface / k ** (d - 1)) * BYTES_PER_PARTICLE

        fits = finest_spacing_that_fits(need_bytes, sc.spacing_m, 0.8 * have)
        raise ScenarioError(
            f"spacing_m = {sc.spacing_m:g} m needs about {counts['total']:,} particles and "
            f"{need / 2**30:.1f} GiB of memory, but {have / 2**30:.1f} GiB is available; "
            f"use spacing_m >= {fits:.3g} m or a smaller terrain extent or release")
    return dict(particles=counts, memory_MiB=round(need / 2 ** 20, 1),
                available_MiB=round(have / 2 ** 20, 1))
