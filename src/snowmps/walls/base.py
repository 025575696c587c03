"""The interface of a wall model: what the step asks of the walls.

A wall model decides how the walls enter the MPS sums of a step: as particle layers
(walls/particles.py, the paper's Figs. 2-3) or as surfaces (walls/surface.py). The step
(``snowmps.timestep``) and the run call it at fixed points and nowhere else look at how walls
are made:

``list_rows(state)``
    which particles need neighbour lists, and near which particles;
``pressure_carriers(state, neighbors)``
    the wall particles whose pressure is solved with the snow this step (Eq. 18's unknowns
    beside the moving and erodible particles);
``ppe_rows(has_pressure, walls, neighbors, solver)``
    the rows of the pressure matrix (the carriers plus any spare rows the model keeps);
``begin(ctx)``
    at r^m: the moving particles' gap to the wall (``ctx.gap``, for the mirrored no-slip
    condition) and what the viscous terms need of the walls (``ctx.wall_now``);
``at_star(ctx)``
    at r*: what the density, the pressure equation and the gradient need (``ctx.wall_star``);
``keep_out(ctx, before, after, velocity)``
    after a position update: no particle inside a wall;
``stabilise(ctx, velocity)``
    the wall's share of the dynamic stabilisation (None: the walls are particles and take
    part in physics/pressure.dynamic_stabilisation themselves);
``obstacle_forces(state, neighbors, model, period, n)``
    the snow's pressure force on each named obstacle and its peak pressure;
``bed(position, moving, contact, down, cos_cone)``
    what the walls add to Eq. 23's support and bed direction (None: nothing);
``domain()``
    the box the snow must stay in (None: the walls' particles give it);
``obstacle_extents(n, direction)``
    where each named obstacle begins and ends along the flow (None: its particles say);
``invalidate()``
    forget what was kept between steps (the particles were reordered or removed);
``prepare_state(state, model)`` (a class method)
    the initial particles as this model wants them, called once by every case builder.

A second wall model is one module with a class that implements these and one name in
:data:`snowmps.walls.WALL_MODELS` (and in ``settings.WALL_MODEL_NAMES``).
"""

from __future__ import annotations

import numpy as np


class WallModel:
    """Base of the wall models (see the module docstring for the contract)."""

    name = "base"

    def list_rows(self, state) -> tuple[np.ndarray, np.ndarray | None]:
        raise NotImplementedError

    def pressure_carriers(self, state, neighbors) -> np.ndarray:
        raise NotImplementedError

    def ppe_rows(self, has_pressure: np.ndarray, walls: np.ndarray, neighbors,
                 solver) -> np.ndarray:
        raise NotImplementedError

    def begin(self, ctx) -> None:
        raise NotImplementedError

    def at_star(self, ctx) -> None:
        """Nothing by default: particle walls are in the particle sums."""

    def keep_out(self, ctx, before, after, velocity) -> None:
        """Nothing by default: particle walls repel by pressure and collisions."""

    def stabilise(self, ctx, velocity):
        return None

    def obstacle_forces(self, state, neighbors, model, period, n_obstacles):
        raise NotImplementedError

    def bed(self, position, moving, contact, down, cos_cone):
        return None

    def domain(self):
        return None

    def obstacle_extents(self, n_obstacles: int, direction):
        """(s_face, s_back) along ``direction`` of each obstacle, None: from its particles."""
        return None

    def invalidate(self) -> None:
        """Nothing is kept by default."""

    @classmethod
    def prepare_state(cls, state, model):
        return state
