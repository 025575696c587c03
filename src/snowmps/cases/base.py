"""A built-in case: a model, an initial state and what a run of it needs to know."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..model import MPSModel
from ..state import ParticleState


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
    parameters: dict = field(default_factory=dict)  # case geometry, for validation and records
    # the grid of the peak-value rasters and the cosine of the terrain slope per cell
    # (output/rasters.py); None: 2 l0 cells over the walls' extent, flat
    raster: tuple | None = None

    def __post_init__(self) -> None:
        # Fig. 3 wall layout: refine the walls' face layer once (a state restored from a
        # checkpoint already carries the refined particles and their volumes)
        if self.model.wall_refinement == 2 and self.state.volumes is None:
            from ..geometry import refine_wall_face

            m = self.model
            self.state = refine_wall_face(self.state, m.spacing, m.dim, m.periodic_lo,
                                          m.periodic_length)
