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


def require_memory(need, spacing: float) -> None:
    """Raise a ValueError naming ``spacing`` when a case built at it cannot fit in memory.

    ``need(l0)`` gives (particles, bytes) of the case at spacing l0, from its dimensions alone,
    before anything is allocated; the memory available is $SNOWMPS_MEMORY_LIMIT_MIB or the
    system's (scenario/resources.py). The spacing suggested is the finest whose case fits 80 %
    of it."""
    from ..scenario.resources import available_memory, finest_spacing_that_fits

    particles, bytes_needed = need(spacing)
    have = available_memory()
    if bytes_needed <= have:
        return
    fits = finest_spacing_that_fits(lambda l0: need(l0)[1], spacing, 0.8 * have)
    raise ValueError(
        f"spacing = {spacing:g} m needs about {particles:,.0f} particles and "
        f"{bytes_needed / 2**30:.1f} GiB of memory, but {have / 2**30:.1f} GiB is available; "
        f"use a spacing of at least {fits:.3g} m")


def estimated_need(volume: float, wall_area: float, layers: int, dim: int):
    """``need`` for :func:`require_memory` from a case's dimensions: particles filling
    ``volume`` (m^dim; an area in 2D) and ``layers`` of wall over ``wall_area`` (m^(dim-1); a
    length in 2D), each at the measured run cost per particle."""
    from ..scenario.resources import BYTES_PER_PARTICLE

    def need(l0):
        particles = volume / l0 ** dim + layers * wall_area / l0 ** (dim - 1)
        return particles, particles * BYTES_PER_PARTICLE

    return need
