"""A runnable case: a model, an initial state and what a run of it needs to know.

Builders (the shipped cases in snowmps/cases, the scenarios in snowmps/scenario) make one;
the simulation runs it. It sits below both, so neither imports the other.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .model import MPSModel
from .state import ParticleState
from .walls.geometry import WallGeometry


@dataclass
class Grid:
    """A raster grid: lower-left corner (m), square cells, optional CRS (the peak-value
    rasters, output/rasters.py)."""

    x0: float
    y0: float
    cellsize: float
    nx: int
    ny: int
    crs: str | None = None

    def index(self, x, y):
        i = np.floor((x - self.x0) / self.cellsize).astype(np.int64)
        j = np.floor((y - self.y0) / self.cellsize).astype(np.int64)
        ok = (i >= 0) & (i < self.nx) & (j >= 0) & (j < self.ny)
        return j * self.nx + i, ok

    def centres(self):
        x = self.x0 + (np.arange(self.nx) + 0.5) * self.cellsize
        y = self.y0 + (np.arange(self.ny) + 0.5) * self.cellsize
        return np.meshgrid(x, y)


@dataclass
class Raster:
    """The grid of a case's peak-value rasters and the cosine of the terrain slope per cell
    (row-major, grid.ny x grid.nx): flow depth is measured normal to the terrain."""

    grid: Grid
    cos_slope: np.ndarray


@dataclass
class Case:
    name: str
    description: str
    model: MPSModel
    state: ParticleState
    end_time: float  # s
    output_interval: float  # s between VTU snapshots
    flow_direction: np.ndarray = field(default_factory=lambda: np.array([1.0, 0.0, 0.0]))
    front_origin: float = 0.0  # m, along flow_direction
    # the propagation front is this percentile of the snow's downslope coordinate
    # (diagnostics.propagation_front)
    front_percentile: float = 99.0
    # the run ends when the snow's kinetic energy has stayed below ``rest_fraction`` of its
    # peak for this long (s of simulated time; checks.AtRest); None: it runs to end_time
    stop_at_rest: float | None = None
    rest_fraction: float = 1e-3
    # the snow as the scenario defines it, area x thickness (m^3; m^2 in 2D): "release" and
    # "cover", and "thinnest_release_m" (scenario/resources.defined_snow); None for cases
    # built in Python
    defined_snow: dict | None = None
    # the named obstacles; a particle's ``tag`` is the index of its obstacle here
    obstacles: tuple = ()
    # x (m) where the runout starts: the snow retained upstream of an obstacle is counted from
    # here (diagnostics.obstacle_retention); -inf: everywhere upstream
    runout_start_x: float = -np.inf
    # the peak-value rasters' grid; None: 2 l0 cells over the walls' extent, flat
    raster: Raster | None = None
    # the walls as bodies (walls/geometry.py): what the surface wall model works with, and
    # what is drawn as the walls' surface; None: the walls are only particles
    walls: WallGeometry | None = None
    # what describes the case for its record and the validations (geometry, the scenario)
    parameters: dict = field(default_factory=dict)


def snow_masses(case: Case, moving: int, erodible: int) -> dict | None:
    """The release's and the cover's mass (kg; kg per metre in 2D) as the scenario defines
    them (area x thickness x density) beside the mass of the particles laid for them
    (``moving`` and ``erodible`` at the start); None for a case without a definition."""
    if case.defined_snow is None:
        return None
    rho, m = case.model.material.density, case.model.particle_mass
    return {"release_defined_kg": rho * case.defined_snow["release"],
            "release_particles_kg": moving * m,
            "cover_defined_kg": rho * case.defined_snow["cover"],
            "cover_particles_kg": erodible * m}
