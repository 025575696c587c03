"""What the ensemble results are made of: the peak fields of the members' rasters, the outputs
of the members table, and reading a member's raster."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..case import Grid
from ..scenario.terrain import read_dem


FIELDS = {"pft": ("pft_m", "peak flow depth", "m"), "pfv": ("pfv_m_s", "peak speed", "m/s"),
          "ppr": ("ppr_kpa", "peak pressure (rho u^2)", "kPa")}
OUTPUTS = {"runout_m": "runout (m)", "peak_speed_m_s": "peak speed (m/s)",
           "deposit_volume_m3": "deposit volume (m³)",
           "retained_mass_kg": "mass retained upstream of the obstacles (kg)"}


def read_raster(path: Path) -> tuple[Grid, np.ndarray]:
    """An ESRI ASCII raster written by a run: its grid (CRS from the GeoTIFF beside it, if
    any) and values with row 0 at the lowest y."""
    d = read_dem(path)
    crs = None
    tif = path.with_suffix(".tif")
    if tif.is_file():
        import rasterio

        with rasterio.open(tif) as src:
            crs = src.crs.to_string() if src.crs else None
    h = 0.5 * d.cellsize
    return Grid(float(d.x[0] - h), float(d.y[0] - h), d.cellsize, len(d.x), len(d.y), crs), d.z
