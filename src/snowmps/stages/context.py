"""What the stages of one step share: the state, the masks and pair lists, the intermediate
u*, r*, n* (Saito et al. 2012, Eqs. 10-14), and the stage timer."""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from ..state import Kind


@dataclass
class StepContext:
    """One step's working set. Made by :meth:`begin` after the neighbour list is valid at
    r^m; each stage reads what the earlier ones left and adds its own results."""

    state: object  # ParticleState, advanced in place
    model: object  # MPSModel
    work: object  # timestep.Workspace: neighbour list, solvers, wall model
    dt: float
    moving: np.ndarray
    erodible: np.ndarray
    walls: np.ndarray  # every wall particle the wall model could give pressure (spare rows)
    has_pressure: np.ndarray  # Eq. 18's unknowns: moving, erodible and active walls
    everyone: np.ndarray
    volume: np.ndarray | None  # particle volumes (None: all 1, the kernels' fast path)
    seconds: dict
    gap: np.ndarray | None = None  # distance of the moving particles to the wall face
    # (-inf at the Coulomb bed's free-slip rows, physics/bed.py)
    bed: np.ndarray | None = None  # rows with the Coulomb bed friction (None: none)
    bed_load: np.ndarray | None = None  # sigma_b at those rows (Pa)
    slip_cut: np.ndarray | None = None  # rows whose Eq. 4 stencil a free-slip wall cuts
    wall_reach: np.ndarray | None = None  # rows with walls within r_e (the Coulomb bed)
    bed_normal: np.ndarray | None = None  # unit bed normals (physics/overburden.py)
    wall_now: np.ndarray | None = None  # surface walls' sums at r^m (walls/stamps.py)
    wall_star: np.ndarray | None = None  # surface walls' sums at r*
    shear_rate: np.ndarray | None = None  # gdot at u^m
    viscosity: np.ndarray | None = None  # eta' at u^m (Eq. 22)
    implicit: bool = False  # the viscous term is solved after the projection
    u_star: np.ndarray | None = None  # Eq. 10
    r_star: np.ndarray | None = None  # Eq. 11
    n_star: np.ndarray | None = None  # Eq. 7 at r*
    surface: np.ndarray | None = None  # Eq. 19
    system: tuple | None = None  # (A, b, rows, dirichlet, ppe_rows) of Eq. 18
    pressure: np.ndarray | None = None  # p^(m+1)
    solve: object = None  # SolveInfo of the pressure solve
    viscous: object = None  # SolveInfo of the implicit viscous solve, None when explicit
    collisions: int = 0
    deposited: int = 0
    eroded: int = 0

    @classmethod
    def begin(cls, state, model, work, dt: float, seconds: dict) -> "StepContext":
        """The masks of this step (the wall model says which walls carry pressure)."""
        kind = state.kind
        moving = kind == Kind.MOVING
        erodible = kind == Kind.ERODIBLE
        nb = work.neighbors
        walls = kind == Kind.INNER_WALL
        active = work.walls.pressure_carriers(state, nb)
        return cls(state=state, model=model, work=work, dt=dt, moving=moving,
                   erodible=erodible, walls=walls, has_pressure=moving | active | erodible,
                   everyone=np.ones(state.size, dtype=np.bool_), volume=state.volumes,
                   seconds=seconds)

    @property
    def nb(self):
        """The neighbour list (valid at r^m until ``work.refresh``, then at r*)."""
        return self.work.neighbors

    @property
    def period(self):
        return self.work.period


@contextmanager
def timed(seconds: dict, stage: str):
    """Adds the wall time of the block to ``seconds[stage]``."""
    start = time.perf_counter()
    try:
        yield
    finally:
        seconds[stage] += time.perf_counter() - start
