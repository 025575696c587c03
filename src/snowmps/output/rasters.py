"""Peak-value rasters of a run (AvaFrame/RAMMS style): peak flow depth (``_pft``, m), peak flow
speed (``_pfv``, m/s), peak pressure (``_ppr``, kPa: the dynamic pressure rho |u|^2 as AvaFrame
defines it, so that the rasters compare with other tools'), peak MPS pressure (``_pmps``, Pa:
the fluid pressure of the pressure equation, Eq. 18, which holds the static load too) and
final deposit depth (``_deposit``, m).

The grid is the DEM's when the scenario has one, else a grid of 2 l0 cells over the
horizontal extent of the walls. Each step the moving particles are binned by cell:
flow depth h = N l0^3 cos(theta) / A (N particles in a cell of area A, theta the terrain slope
in the cell: the volume per unit of slope-parallel area, i.e. the depth normal to the
terrain), speed and pressures the largest of the cell's particles; the running maximum is kept.
The deposit depth at the end bins the deposited snow (erodible particles that have flowed) the
same way. Written as ESRI ASCII grids and, with a DEM, as GeoTIFFs with the DEM's
georeferencing (docs/results.md).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..case import Grid  # noqa: F401  (the rasters' grid; re-exported)
from .atomic import atomic_path, write_text


class PeakFields:
    """Running peak flow depth, speed and pressure on a grid (see the module docstring)."""

    def __init__(self, grid: Grid, spacing: float, dim: int, cos_slope: np.ndarray,
                 density: float):
        self.grid, self.l0, self.dim, self.density = grid, spacing, dim, float(density)
        self.cos = np.asarray(cos_slope, float).ravel()
        n = grid.nx * grid.ny
        self.depth = np.zeros(n)
        self.speed = np.zeros(n)
        self.pressure = np.zeros(n)  # MPS pressure (Pa)
        self.dynamic = np.zeros(n)  # rho |u|^2 (Pa)

    def _bin_depth(self, positions):
        cell, ok = self.grid.index(positions[:, 0], positions[:, 1])
        count = np.bincount(cell[ok], minlength=self.grid.nx * self.grid.ny)
        area = self.grid.cellsize**2 if self.dim == 3 else self.grid.cellsize
        return count * self.l0**self.dim * self.cos / area, cell, ok

    def update(self, state) -> None:
        from ..state import Kind

        moving = state.kind == Kind.MOVING
        if not moving.any():
            return
        p = state.position[moving]
        h, cell, ok = self._bin_depth(p)
        np.maximum(self.depth, h, out=self.depth)
        speed = np.linalg.norm(state.velocity[moving], axis=1)
        np.maximum.at(self.speed, cell[ok], speed[ok])
        np.maximum.at(self.pressure, cell[ok], state.pressure[moving][ok])
        np.maximum.at(self.dynamic, cell[ok], self.density * speed[ok] ** 2)

    def deposit(self, state) -> np.ndarray:
        from ..state import Kind

        dep = (state.kind == Kind.ERODIBLE) & state.mobilised
        return self._bin_depth(state.position[dep])[0]

    def write(self, folder: Path, name: str, state) -> dict:
        """Write the five rasters; returns their paths and the deposit's figures."""
        folder = Path(folder)
        folder.mkdir(parents=True, exist_ok=True)
        deposit = self.deposit(state)
        out = {}
        for suffix, values in (("pft", self.depth), ("pfv", self.speed),
                               ("ppr", self.dynamic / 1000.0), ("pmps", self.pressure),
                               ("deposit", deposit)):
            grid2d = values.reshape(self.grid.ny, self.grid.nx)
            out[suffix] = str(write_asc(folder / f"{name}_{suffix}.asc", self.grid, grid2d))
            if self.grid.crs is not None or self.dim == 3:
                out[suffix + "_tif"] = str(write_tif(folder / f"{name}_{suffix}.tif",
                                                     self.grid, grid2d))
        a = self.grid.cellsize**2 if self.dim == 3 else self.grid.cellsize
        has = deposit > 0
        xc, yc = self.grid.centres()
        out["deposit_volume_m3"] = float((deposit / np.maximum(self.cos, 1e-12) * a).sum())
        out["deposit_max_depth_m"] = float(deposit.max(initial=0.0))
        out["deposit_extent_m"] = ([float(xc.ravel()[has].min()), float(xc.ravel()[has].max()),
                                    float(yc.ravel()[has].min()), float(yc.ravel()[has].max())]
                                   if has.any() else None)
        return out


def write_asc(path: Path, grid: Grid, values: np.ndarray) -> Path:
    """ESRI ASCII grid; ``values`` has row 0 at the lowest y (written north row first)."""
    header = (f"ncols {grid.nx}\nnrows {grid.ny}\nxllcorner {grid.x0:.6f}\n"
              f"yllcorner {grid.y0:.6f}\ncellsize {grid.cellsize:.6f}\nNODATA_value -9999\n")
    rows = "\n".join(" ".join(f"{v:.6g}" for v in row) for row in values[::-1])
    write_text(path, header + rows + "\n")
    return path


def write_tif(path: Path, grid: Grid, values: np.ndarray) -> Path:
    import rasterio
    from rasterio.transform import Affine

    transform = Affine(grid.cellsize, 0.0, grid.x0, 0.0, -grid.cellsize,
                       grid.y0 + grid.ny * grid.cellsize)
    with atomic_path(path) as tmp:
        with rasterio.open(tmp, "w", driver="GTiff", height=grid.ny, width=grid.nx, count=1,
                           dtype="float64", crs=grid.crs, transform=transform,
                           nodata=-9999.0) as dst:
            dst.write(values[::-1], 1)
    return path
