"""One semi-implicit MPS step (Saito et al. 2012, Eqs. 8-18), as a visible list of stages.

    neighbours     keep the Verlet list valid (rebuild, now and then reorder by cell)
    rheology       shear rate and eta' (Eq. 22) at u^m            stages/rheology.py
    explicit       u*, r* (Eqs. 10-11); collisions                stages/viscous.py, motion.py
    density        n* (Eq. 7) and the free surface (Eq. 19)       stages/pressure.py
    assembly       the pressure Poisson equation (Eq. 18)         stages/pressure.py
    setup, solve   its preconditioner and preconditioned CG       solvers/linear.py
    correction     u' = -dt/rho grad p; u, r (Eqs. 13-15)          stages/pressure.py
    viscous_solve  the implicit viscous step, when dt needs it    stages/viscous.py
    erosion        Eq. 23's transitions                           stages/erosion.py

The stages share one :class:`~snowmps.stages.context.StepContext`; the walls enter through
the wall model of the workspace (walls/base.py). With periodic axes
(``MPSModel.periodic_length``) every pair kernel works with minimum images and every
position update wraps the moving particles back into the box (stages/motion.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from .model import MPSModel
from .neighbors import NeighborList, cell_order
from .operators import as_period
from .solvers.linear import PressureSolver, SolveInfo
from .stages.context import StepContext, timed
from .stages.erosion import erode
from .stages.motion import collisions
from .stages.pressure import assemble, correct, density, solve
from .stages.rheology import rheology
from .stages.viscous import predict, viscous_solve
from .state import ParticleState
from .walls import make_walls

# in the order they run
STAGES = ("neighbors", "rheology", "explicit", "density", "assembly", "setup", "solve",
          "correction", "viscous_solve", "erosion")


@dataclass
class StepInfo:
    dt: float
    solve: SolveInfo
    collisions: int
    free_surface: int
    viscous: SolveInfo | None = None  # the implicit viscous solve (None: explicit)
    deposited: int = 0  # moving -> erodible this step (Eq. 23)
    eroded: int = 0  # erodible -> moving this step
    seconds: dict = field(default_factory=dict)


def step(state: ParticleState, model: MPSModel, work: "Workspace", dt: float) -> StepInfo:
    """Advance ``state`` in place by ``dt``."""
    seconds = dict.fromkeys(STAGES, 0.0)
    with timed(seconds, "neighbors"):
        work.prepare(state)
        ctx = StepContext.begin(state, model, work, dt, seconds)
    with timed(seconds, "rheology"):
        rheology(ctx)
    with timed(seconds, "explicit"):
        predict(ctx)
    with timed(seconds, "neighbors"):
        work.refresh(state, ctx.r_star)
    with timed(seconds, "explicit"):
        collisions(ctx)
    with timed(seconds, "density"):
        density(ctx)
    with timed(seconds, "assembly"):
        assemble(ctx)
    solve(ctx)  # books its own set-up and solve seconds
    with timed(seconds, "correction"):
        correct(ctx)
    if ctx.implicit:
        with timed(seconds, "viscous_solve"):
            viscous_solve(ctx)
    if model.erosion.enabled:
        with timed(seconds, "erosion"):
            erode(ctx)
    return StepInfo(dt, ctx.solve, ctx.collisions, int(state.free_surface.sum()),
                    viscous=ctx.viscous, deposited=ctx.deposited, eroded=ctx.eroded,
                    seconds=seconds)


class Workspace:
    """What a run reuses between steps: the neighbour list, the linear solvers and the wall
    model (walls/base.py)."""

    def __init__(self, model: MPSModel, geometry=None):
        s = model.solvers
        self.model = model
        self.solver = PressureSolver(s.solver, s.solver_rtol, s.solver_maxiter)
        self.viscous_solver = PressureSolver(s.viscous_solver, s.viscous_rtol, s.solver_maxiter)
        self.walls = make_walls(model, geometry)  # geometry: the case's walls as bodies
        self.neighbors: NeighborList | None = None
        self.builds = 0
        # float64[3], empty when no axis is periodic (one compiled version: operators.py)
        self.period = as_period(model.period)
        self.lo = model.periodic_origin
        self.strength = None  # this step's Coulomb normal-stress terms (stages/rheology.py)

    def invalidate_solvers(self) -> None:
        """Drop the preconditioners (the matrices change size or order)."""
        self.solver.invalidate()
        self.viscous_solver.invalidate()

    def forget_neighbors(self) -> None:
        """The particles changed (removal): rebuild the list and the preconditioners."""
        self.neighbors = None
        self.invalidate_solvers()

    def _build(self, state: ParticleState, position, same_order: bool) -> None:
        m = self.model
        rows, seed = self.walls.list_rows(state)
        self.neighbors = NeighborList.build(position, m.neighbor_radius,
                                            m.performance.skin * m.spacing, rows, self.builds,
                                            previous=self.neighbors if same_order else None,
                                            period=self.period, lo=self.lo,
                                            near_radius=m.re_density, seed=seed, reach=2)
        self.builds += 1

    def prepare(self, state: ParticleState) -> None:
        """Neighbours valid at the current positions; reorder by cell every few builds."""
        if self.neighbors is not None and not self.neighbors.needs_rebuild(state.position):
            return
        m = self.model
        reorder = self.builds % m.performance.resort_interval == 0
        if reorder:
            state.permute(cell_order(state.position, m.neighbor_radius, self.period, self.lo))
            self.invalidate_solvers()
            self.walls.invalidate()
        self._build(state, state.position, same_order=not reorder)

    def refresh(self, state: ParticleState, position) -> None:
        """Neighbours valid at intermediate positions (no reordering mid-step)."""
        if self.neighbors.needs_rebuild(position):
            self._build(state, position, same_order=True)
