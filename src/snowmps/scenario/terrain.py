"""Terrain from a DEM: reading (ESRI ASCII grid, GeoTIFF), the surface, wall layers on it.

The elevation between cell centres is bilinear (scipy's RegularGridInterpolator on the cell
centres), so a DEM coarser than the particle spacing is interpolated, not stepped; its slopes
are those of the bilinear surface (docs/scenarios.md). The surface normal comes from central
differences of that surface over one particle spacing. Nodata cells inside the region where
walls are generated are an error.
"""

from __future__ import annotations

from dataclasses import dataclass
import warnings
from pathlib import Path

import numpy as np

from ..geometry import thin_out
from ..state import Kind
from .errors import ScenarioError


class TerrainError(ValueError):
    pass


@dataclass(frozen=True)
class Dem:
    z: np.ndarray  # (ny, nx) elevations (m), row 0 = lowest y; NaN = nodata
    x: np.ndarray  # (nx,) cell-centre x (m)
    y: np.ndarray  # (ny,) cell-centre y (m), increasing
    cellsize: float
    crs: str | None = None

    @property
    def bounds(self):
        h = 0.5 * self.cellsize
        return self.x[0] - h, self.x[-1] + h, self.y[0] - h, self.y[-1] + h


# what a damaged or foreign file makes the readers raise; each becomes one TerrainError
READ_ERRORS = (ValueError, OSError, IndexError, KeyError, TypeError, UnicodeDecodeError,
                OverflowError, MemoryError)


def read_dem(path: str | Path) -> Dem:
    """A DEM from an ESRI ASCII grid (with an optional ``.prj`` beside it for its CRS) or a
    GeoTIFF; a damaged file is a TerrainError naming it, never a traceback."""
    import struct

    import rasterio.errors

    path = Path(path)
    if not path.is_file():
        raise TerrainError(f"terrain.path: DEM file {path} not found")
    suffix = path.suffix.lower()
    if suffix not in (".asc", ".tif", ".tiff"):
        raise TerrainError(f"terrain.path: {path.name}: expected an ESRI ASCII grid (.asc) or "
                           "a GeoTIFF (.tif)")
    try:
        dem = _read_asc(path) if suffix == ".asc" else _read_tif(path)
    except TerrainError:
        raise
    except (*READ_ERRORS, struct.error, rasterio.errors.RasterioError) as e:
        raise TerrainError(f"terrain.path: {path.name}: not a readable "
                           f"{'ESRI ASCII grid' if suffix == '.asc' else 'GeoTIFF'} "
                           f"({type(e).__name__}: {str(e)[:120]})") from None
    if not (np.isfinite(dem.cellsize) and dem.cellsize > 0):
        raise TerrainError(f"terrain.path: {path.name}: cellsize must be positive")
    if dem.crs is None and suffix == ".asc":
        crs = sidecar_crs(path, "terrain.path")
        if crs is not None:
            dem = Dem(dem.z, dem.x, dem.y, dem.cellsize, crs)
    return dem


def sidecar_crs(path: Path, what: str) -> str | None:
    """The CRS in the ``.prj`` beside ``path`` (WKT, as ESRI writes it), or None."""
    from rasterio.crs import CRS
    from rasterio.errors import CRSError

    prj = Path(path).with_suffix(".prj")
    if not prj.is_file():
        return None
    try:
        return CRS.from_wkt(prj.read_text(errors="replace").strip()).to_wkt()
    except CRSError as e:
        raise TerrainError(f"{what}: {prj.name}: not a readable projection ({e})") from None


def same_crs(a: str, b: str) -> bool:
    """Whether two CRS descriptions (WKT or 'EPSG:n') name the same system: equal, or both
    identified with the same EPSG code (an ESRI .prj and its EPSG twin compare unequal)."""
    from rasterio.crs import CRS

    ca, cb = CRS.from_user_input(a), CRS.from_user_input(b)
    if ca == cb:
        return True
    ea, eb = ca.to_epsg(), cb.to_epsg()
    return ea is not None and ea == eb


def crs_name(crs: str) -> str:
    from rasterio.crs import CRS

    c = CRS.from_user_input(crs)
    return f"EPSG:{c.to_epsg()}" if c.to_epsg() else (c.to_dict().get("proj") or "custom CRS")


def _read_asc(path: Path) -> Dem:
    header = {}
    with open(path) as f:
        for _ in range(6):
            pos = f.tell()
            line = f.readline().split()
            if len(line) != 2 or line[0][0].isdigit() or line[0][0] == "-":
                f.seek(pos)
                break
            header[line[0].lower()] = float(line[1])
        try:
            with warnings.catch_warnings():  # an empty grid is our error, not a warning
                warnings.simplefilter("ignore", UserWarning)
                data = np.loadtxt(f, dtype=float, ndmin=2)
        except ValueError as e:
            raise TerrainError(f"terrain.path: {path.name}: unreadable grid values ({e})") from None
    for key in ("ncols", "nrows", "cellsize"):
        if key not in header:
            raise TerrainError(f"terrain.path: {path.name}: ESRI ASCII header lacks {key}")
    nx, ny, cs = int(header["ncols"]), int(header["nrows"]), header["cellsize"]
    if data.shape != (ny, nx):
        raise TerrainError(f"terrain.path: {path.name}: {data.shape} values, header says "
                           f"{ny} x {nx}")
    if "xllcenter" in header:
        x0, y0 = header["xllcenter"], header["yllcenter"]
    else:
        x0, y0 = header["xllcorner"] + 0.5 * cs, header["yllcorner"] + 0.5 * cs
    nodata = header.get("nodata_value")
    if nodata is not None:
        data[data == nodata] = np.nan
    return Dem(z=data[::-1].copy(), x=x0 + cs * np.arange(nx), y=y0 + cs * np.arange(ny),
               cellsize=cs)


def _read_tif(path: Path) -> Dem:
    import rasterio

    with rasterio.open(path) as src:
        z = src.read(1, masked=True).filled(np.nan).astype(float)
        t = src.transform
        if t.b != 0 or t.d != 0 or abs(abs(t.a) - abs(t.e)) > 1e-9 * abs(t.a):
            raise TerrainError(f"terrain.path: {path.name}: only north-up grids with square "
                               "cells are supported")
        cs = abs(t.a)
        nx, ny = src.width, src.height
        x = t.c + cs * (np.arange(nx) + 0.5)
        y_top = t.f
        crs = src.crs.to_string() if src.crs else None
    y = y_top - cs * (np.arange(ny) + 0.5)  # rows run south from the top edge
    return Dem(z=z[::-1].copy(), x=x, y=y[::-1].copy(), cellsize=cs, crs=crs)


class Surface:
    """Bilinear elevation and surface normal of a DEM."""

    def __init__(self, dem: Dem):
        from scipy.interpolate import RegularGridInterpolator

        if dem.z.shape[0] < 2 or dem.z.shape[1] < 2:
            raise TerrainError("terrain.path: a DEM needs at least 2 x 2 cells")
        self.dem = dem
        self._f = RegularGridInterpolator((dem.y, dem.x), dem.z, bounds_error=False,
                                          fill_value=np.nan)

    def elevation(self, x, y):
        return self._f(np.column_stack([np.ravel(y), np.ravel(x)]))

    def normal(self, x, y, h):
        zx = (self.elevation(x + h, y) - self.elevation(x - h, y)) / (2 * h)
        zy = (self.elevation(x, y + h) - self.elevation(x, y - h)) / (2 * h)
        n = np.column_stack([-zx, -zy, np.ones_like(zx)])
        return n / np.linalg.norm(n, axis=1)[:, None]


def lattice_xy(extent, spacing):
    xmin, xmax, ymin, ymax = extent
    xs = xmin + (np.arange(int(np.floor((xmax - xmin) / spacing))) + 0.5) * spacing
    ys = ymin + (np.arange(int(np.floor((ymax - ymin) / spacing))) + 0.5) * spacing
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    return gx.ravel(), gy.ravel()


def surface_points(surface: Surface, x, y, spacing, what: str):
    z = surface.elevation(x, y)
    if np.isnan(z).any():
        bad = np.flatnonzero(np.isnan(z))[0]
        raise TerrainError(f"{what}: the DEM has no elevation at x = {x[bad]:.2f}, "
                           f"y = {y[bad]:.2f} m (outside the grid or a nodata hole)")
    n = surface.normal(x, y, 0.5 * spacing)
    if np.isnan(n).any():
        bad = np.flatnonzero(np.isnan(n).any(axis=1))[0]
        raise TerrainError(f"{what}: the DEM has no elevation next to x = {x[bad]:.2f}, "
                           f"y = {y[bad]:.2f} m (nodata or the grid's edge)")
    return np.column_stack([x, y, z]), n


def terrain_walls(surface: Surface, extent, spacing, layers, inner):
    """Wall layers under the terrain over ``extent`` (xmin, xmax, ymin, ymax): layer k at
    (k + 1/2) l0 below the surface along its normal; returns positions, kinds, depths."""
    x, y = lattice_xy(extent, spacing)
    s, n = surface_points(surface, x, y, spacing, "terrain.extent_m")
    pts = np.vstack([s - (k + 0.5) * spacing * n for k in range(layers)])
    depth = np.repeat((np.arange(layers) + 0.5) * spacing, len(s))
    keep = thin_out(pts, 0.5 * spacing)
    kind = np.where(depth < inner * spacing, Kind.INNER_WALL, Kind.DUMMY_WALL).astype(np.int8)
    return pts[keep], kind[keep], depth[keep]


def layer_on_surface(surface: Surface, x, y, spacing, thickness, what):
    """Particles filling a layer ``thickness`` m thick normal to the surface over the lattice
    points (x, y): at (k + 1/2) l0 along the normal, k < round(thickness / l0)."""
    n_layers = int(np.floor(thickness / spacing + 0.5))  # whole layers, half rounds up
    if n_layers < 1:
        raise TerrainError(f"{what}: thickness {thickness} m is less than half a particle "
                           f"spacing ({spacing} m); use a finer spacing")
    s, n = surface_points(surface, x, y, spacing, what)
    return np.vstack([s + (k + 0.5) * spacing * n for k in range(n_layers)])


def read_polygons(path: str | Path, what: str = "release.path"):
    """Polygons (list of (m, 2) arrays) and their ``thickness`` attribute (or None) from a
    shapefile or a GeoJSON file. A damaged file, a shape that is no polygon, fewer than three
    corners or non-finite coordinates are a TerrainError naming ``what`` and the file."""
    import struct

    import shapefile

    path = Path(path)
    if not path.is_file():
        raise TerrainError(f"{what}: {path} not found")
    try:
        polys = _read_polygons(path, what)
    except TerrainError:
        raise
    except (*READ_ERRORS, struct.error, shapefile.ShapefileException) as e:
        raise TerrainError(f"{what}: {path.name}: not a readable polygon file "
                           f"({type(e).__name__}: {str(e)[:120]})") from None
    for poly, t in polys:
        if len(poly) < 3 or not np.isfinite(poly).all():
            raise TerrainError(f"{what}: {path.name}: a polygon needs at least 3 corners with "
                               "finite coordinates")
        if t is not None and not isinstance(t, (int, float)):
            raise TerrainError(f"{what}: {path.name}: the 'thickness' attribute must be a "
                               f"number, not {t!r}")
    return polys


def polygons_crs(path: str | Path, what: str = "release.path") -> str | None:
    """The CRS of a polygon file: a shapefile's ``.prj``; a GeoJSON's (pre-RFC 7946) ``crs``
    member. None when the file does not say."""
    path = Path(path)
    if path.suffix.lower() == ".shp":
        return sidecar_crs(path, what)
    try:
        import json

        name = (json.loads(path.read_text()).get("crs") or {}).get("properties", {}).get("name")
    except (ValueError, OSError, AttributeError):
        return None
    if not name:
        return None
    from rasterio.crs import CRS
    from rasterio.errors import CRSError

    try:
        return CRS.from_user_input(name).to_wkt()
    except CRSError:
        raise TerrainError(f"{what}: {path.name}: unknown crs {name!r}") from None


def _read_polygons(path: Path, what: str):
    if path.suffix.lower() == ".shp":
        import shapefile

        r = shapefile.Reader(str(path))
        names = [f[0] for f in r.fields[1:]]
        out = []
        for shape, rec in zip(r.shapes(), r.records()):
            if shape.shapeType not in (5, 15, 25):
                raise TerrainError(f"{what}: {path.name}: shapes must be polygons")
            pts = np.asarray(shape.points, float)[:, :2]
            parts = list(shape.parts) + [len(pts)]
            t = rec[names.index("thickness")] if "thickness" in names else None
            for a, b in zip(parts[:-1], parts[1:]):
                out.append((pts[a:b], t))
        return out
    if path.suffix.lower() in (".geojson", ".json"):
        import json

        data = json.loads(path.read_text())
        out = []
        for feat in data.get("features", []):
            g = feat.get("geometry") or {}
            t = (feat.get("properties") or {}).get("thickness")
            rings = ([g["coordinates"][0]] if g.get("type") == "Polygon" else
                     [p[0] for p in g.get("coordinates", [])] if g.get("type") == "MultiPolygon"
                     else [])
            out += [(np.asarray(r, float)[:, :2], t) for r in rings]
        if not out:
            raise TerrainError(f"{what}: {path.name}: no polygons")
        return out
    raise TerrainError(f"{what}: {path.name}: expected a shapefile (.shp) or GeoJSON")


def inside(polygon, x, y):
    from matplotlib.path import Path as MplPath

    return MplPath(polygon).contains_points(np.column_stack([x, y]))


def check_crs(dem, crs, path: Path, what: str) -> None:
    """Both the DEM and the file name a CRS and they differ: an error (coordinates in two
    systems would place the release anywhere). Where either is silent, they are taken to
    agree (docs/scenarios.md)."""
    if dem.crs and crs and not same_crs(dem.crs, crs):
        raise ScenarioError(f"{what}: {path.name} is in {crs_name(crs)} but the DEM is in "
                            f"{crs_name(dem.crs)}; reproject one of them (e.g. in QGIS)")
