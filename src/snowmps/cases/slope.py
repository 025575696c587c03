"""A snow block released on an inclined chute (the benchmark of the snow rheology).

The chute is a flat-bottomed channel inclined by ``slope_deg``; the case works in the chute's
frame (x down the slope, z normal to the bed), so gravity is tilted,
g = |g| (sin theta, 0, -cos theta). Walls: bed, side walls and both end walls
(:func:`snowmps.geometry.tank_walls`, open top). Snow parameters default to the paper's chute
experiments (Saito et al. 2012): rho = 200 kg/m^3, c = 0 Pa, phi = 24 deg, eta = 0.012 Pa s,
with the Bingham-dilatant law of Eq. 22.
"""

from __future__ import annotations

import numpy as np

from ..geometry import inner_wall_layers_needed, lattice_block, tank_walls, wall_layers_needed
from ..model import MPSModel
from ..physics.rheology import Rheology
from ..state import Kind, ParticleState
from .base import Case
from .tanks import snap

SNOW = dict(density=200.0, viscosity=0.012, adhesive_force=0.0, friction_angle_deg=24.0)


def snow_block(dim: int = 3, spacing: float = 0.01, slope_deg: float = 35.0,
               block_length: float = 0.3, block_height: float = 0.1, width: float = 0.2,
               chute_length: float = 1.5, rheology: str = "bingham_dilatant",
               end_time: float = 2.0, **model_options) -> Case:
    """A block ``block_length`` x ``width`` x ``block_height`` m at the top of a chute."""
    kw = dict(model_options)
    kw.setdefault("rheology", Rheology(rheology, adhesive_force=SNOW["adhesive_force"],
                                       friction_angle_deg=SNOW["friction_angle_deg"]))
    theta = np.radians(slope_deg)
    g = 9.81
    model = MPSModel(dim=dim, spacing=spacing, density=SNOW["density"],
                     kinematic_viscosity=SNOW["viscosity"] / SNOW["density"],
                     gravity=(g * np.sin(theta), 0.0, -g * np.cos(theta)), **kw)
    inner = inner_wall_layers_needed(model.radius_density)
    layers = wall_layers_needed(model.radius_density, model.radius_laplacian, inner)
    lb = snap(block_length, spacing, "block_length")
    hb = snap(block_height, spacing, "block_height")
    w = snap(width, spacing, "width")
    length = snap(chute_length, spacing, "chute_length")
    height = snap(2 * block_height, spacing, "chute wall height")
    snow = lattice_block([0, 0, 0], [lb, w, hb], spacing, dim)
    walls, kind, depth = tank_walls([0, 0, 0], [length, w, height], spacing, dim, layers, inner,
                                    with_depth=True)
    pos = np.vstack([snow, walls])
    kinds = np.concatenate([np.full(len(snow), Kind.MOVING, np.int8), kind])
    state = ParticleState.from_positions(pos, kinds, np.concatenate([np.zeros(len(snow)),
                                                                     depth]))
    return Case(
        name="snow-block",
        description=f"{dim}D snow block {lb} x {w} x {hb} m on a {slope_deg} deg chute "
                    f"{length} m long ({rheology})",
        model=model, state=state, end_time=end_time, output_interval=0.1,
        parameters=dict(slope_deg=slope_deg, block_length=lb, block_height=hb, width=w,
                        chute_length=length, **SNOW, rheology=rheology),
    )
