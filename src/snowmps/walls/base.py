"""The interface of a wall model: what the step asks of the walls.

A wall model decides how the walls enter the MPS sums of a step (Saito et al. 2012, Figs.
2-3, for the particle layers). The step (``snowmps.timestep``) calls it at fixed points and
nowhere else looks at how walls are made:

``list_rows(state)``
    which particles need neighbour lists, and near which particles (the rest are walls no
    snow can reach this list's lifetime);
``pressure_carriers(state, neighbors)``
    the wall particles whose pressure is solved with the snow this step (Eq. 18's unknowns
    beside the moving and erodible particles);
``ppe_rows(has_pressure, walls, neighbors, solver)``
    the rows of the pressure matrix: the carriers plus any spare rows the model keeps so that
    the matrix keeps its size (and its AMG hierarchy) while walls become active;
``gap(state, neighbors, moving, period)``
    each moving particle's distance to the nearest wall face (m; inf far from walls), for the
    mirrored no-slip condition (physics/walls.py);
``invalidate()``
    forget what was kept between steps (the particles were reordered or removed);
``prepare_state(state, model)`` (a class method)
    the initial particles as this model wants them, called once by every case builder.

A second wall model is one module with a class that implements these and one name in
:data:`snowmps.walls.WALL_MODELS`.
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

    def gap(self, state, neighbors, moving: np.ndarray, period) -> np.ndarray:
        raise NotImplementedError

    def invalidate(self) -> None:
        """Nothing is kept by default."""

    @classmethod
    def prepare_state(cls, state, model):
        return state
