"""One semi-implicit MPS step (Saito et al. 2012, Eqs. 8-18), as a visible list of stages.

    1. neighbours   keep the Verlet list valid (rebuild, now and then reorder by cell)
    2. rheology     shear rate (Eq. 4 on u) and effective viscosity eta' (Eq. 22) at u^m
    3. explicit     u* = u + (div(eta' grad u)/rho + g) dt (Eq. 10) while the viscous term is
                    explicit, else u* = u + g dt; r* = r + u* dt (Eq. 11); collisions.
                    div(eta' grad u): pairwise (physics/viscosity.py), by default with the
                    yield part as a particle stress (physics/stress.py)
    4. density      n* (Eq. 7) and the free surface (Eq. 19 + neighbour count)
    5. assembly     PPE source and matrix (Eq. 18, Eq. 5), Dirichlet p = 0 on the surface
                    or the half-layer pressure (surface_pressure); rows: the
                    pressure-carrying particles plus decoupled spare rows
                    (Workspace.pressure_rows)
    6. solve        preconditioned CG (warm start from the previous pressure)
    7. correction   u' = -dt/rho grad p (Eq. 15, Eq. 4) [+ dynamic stabilisation, Tsuruta et al.
                    2013]; u = u* + u'; r = r* + u' dt (Eqs. 13-14)
    8. viscous_solve  only when the viscous term is implicit: backward Euler
                    (I - dt/rho div(eta' grad)) u = u' on the projected velocity, eta' with
                    this step's pressure in tau0; r += (u - u') dt.
    9. erosion      Eq. 23: moving <-> erodible transitions (only with erosion enabled)

Why the implicit viscous solve comes last: solved before the projection (Eq. 10's place) it
would see the gravity impulse first, and a Bingham plug's eta' (up to eta + m tau0) with
no-slip walls would hold the snow up against gravity by viscosity, for the normal component
too, leaving the pressure near zero (measured: a resting layer's bed pressure 30 % below
rho g h, the yield stress tau0 = p tan(phi) with it, and the layer creeping down a slope
flatter than phi). After the projection the pressure carries the weight and the viscous step
acts on the divergence-free part only.

With periodic axes (``MPSModel.periodic_length``) every pair kernel gets ``model.period`` and
works with minimum images, and moving particles are wrapped back into the periodic box after
every position update (r*, collisions, correction).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import partial

import numba
import numpy as np

from .model import MPSModel
from .neighbors import NeighborList, cell_order
from .operators import lattice_constants, number_density, wrap_positions
from .physics.collision import collide
from .physics.erosion import apply_transitions, transitions
from .physics.pressure import (assemble_ppe, dynamic_stabilisation, half_layer_pressure,
                               pressure_gradient, source_term)
from .physics.stress import (gradient_matrices, near_free_surface, stress_operator,
                             velocity_gradient)
from .physics.surface import detect_free_surface
from .physics.rheology import shear_rate
from .physics.viscosity import (advance_positions, assemble_viscous, explicit_limit,
                                predict_velocity)
from .physics.walls import wall_gap
from .solvers.linear import PressureSolver, SolveInfo
from .state import Kind, ParticleState

STAGES = ("neighbors", "rheology", "explicit", "viscous_solve", "density", "assembly", "setup",
          "solve", "correction", "erosion")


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


class Workspace:
    """What a run reuses between steps: the neighbour list and the pressure solver."""

    def __init__(self, model: MPSModel):
        self.model = model
        self.solver = PressureSolver(model.solver, model.solver_rtol, model.solver_maxiter)
        self.viscous_solver = PressureSolver(model.viscous_solver, model.viscous_rtol,
                                             model.solver_maxiter)
        self.neighbors: NeighborList | None = None
        self.builds = 0
        self._ppe_rows: np.ndarray | None = None  # see pressure_rows
        # None when no axis is periodic: the kernels then compile without any wrapping
        self.period = model.period if model.is_periodic else None
        self.lo = model.periodic_origin

    def _build(self, state: ParticleState, position: np.ndarray, same_order: bool) -> None:
        m = self.model
        radius = m.neighbor_radius
        rows = state.kind != Kind.DUMMY_WALL
        # Rows only near the snow: walls farther than two list radii from any moving or
        # erodible particle are neither active nor spare rows (pressure_rows) and need no
        # neighbours; on a chute or a DEM they are most of the particles.
        seed = None
        if m.active_walls_only:
            seed = (state.kind == Kind.MOVING) | (state.kind == Kind.ERODIBLE)
        self.neighbors = NeighborList.build(position, radius, m.skin * m.spacing, rows,
                                            self.builds,
                                            previous=self.neighbors if same_order else None,
                                            period=self.period, lo=self.lo,
                                            near_radius=m.re_density, seed=seed, reach=2)
        self.builds += 1

    def prepare(self, state: ParticleState) -> None:
        """Neighbours valid at the current positions; reorder by cell every few builds."""
        if self.neighbors is not None and not self.neighbors.needs_rebuild(state.position):
            return
        m = self.model
        reorder = self.builds % m.resort_interval == 0
        if reorder:
            state.permute(cell_order(state.position, m.neighbor_radius,
                                     self.period, self.lo))
            self.solver.invalidate()
            self.viscous_solver.invalidate()
        self._build(state, state.position, same_order=not reorder)

    def pressure_rows(self, has_pressure: np.ndarray, inner: np.ndarray) -> np.ndarray:
        """The PPE's rows: the pressure-carrying particles plus spare rows for the inner walls
        that may become active soon, kept while the AMG hierarchy is kept.

        With ``active_walls_only`` the set of active walls changes at almost every neighbour
        list build in a moving flow, and with it the matrix size, which forced a new AMG
        hierarchy each time (measured: 3D dam break at t = 0.05 s, 100k particles, 5 set-ups
        in 10 steps, 90 ms per step). The row set is therefore chosen when a hierarchy is
        built: the active walls plus the inner walls that have an active wall or a fluid
        particle in their list (one more list radius, about 3.4 l0, of margin). Walls in it
        that are not active get decoupled spare rows (:func:`assemble_ppe`), so the pressures
        are those of the plain system. It is chosen anew when the hierarchy is dropped (stale,
        reorder, erosion) or when an active wall falls outside it. Meanwhile amg-cg smooths
        with the current step's matrix once CG needs more iterations than after the build
        (``ThreadedVCycle.refresh_fine``). Measured at t = 0.05 s: 1 set-up instead of 5 in
        10 steps, 15 CG iterations instead of 14, 263,008 instead of 229,890 particle-steps/s.
        """
        if not (self.model.active_walls_only and self.model.solver == "amg-cg"):
            return has_pressure  # (jacobi-cg keeps nothing; pyamg-cg cannot refresh its cycle)
        rows = self._ppe_rows
        if (rows is None or rows.shape != has_pressure.shape
                or not self.solver.has_preconditioner or (has_pressure & ~rows).any()):
            nb = self.neighbors
            rows = has_pressure | active_walls(inner, has_pressure, nb.indptr, nb.indices)
            self._ppe_rows = rows
            self.solver.invalidate()  # a new row set: a new hierarchy
        return rows

    def refresh(self, state: ParticleState, position: np.ndarray) -> None:
        """Neighbours valid at intermediate positions (no reordering mid-step)."""
        if self.neighbors.needs_rebuild(position):
            self._build(state, position, same_order=True)


def step(state: ParticleState, model: MPSModel, work: Workspace, dt: float) -> StepInfo:
    """Advance ``state`` in place by ``dt``."""
    seconds = {s: 0.0 for s in STAGES}
    clock = time.perf_counter()

    def lap(stage):
        nonlocal clock
        now = time.perf_counter()
        seconds[stage] += now - clock
        clock = now

    d = model.dim
    period = work.period
    periodic = period is not None
    ld, ll = model.lattice_density, model.lattice_laplacian
    work.prepare(state)
    kind = state.kind
    moving = kind == Kind.MOVING
    erodible = kind == Kind.ERODIBLE
    inner = kind == Kind.INNER_WALL
    all_inner = inner
    if model.active_walls_only:  # walls out of reach of the snow carry no pressure
        inner = active_walls(inner, moving | erodible, work.neighbors.indptr,
                             work.neighbors.indices)
    has_pressure = moving | inner | erodible
    everyone = np.ones(state.size, dtype=np.bool_)
    volume = state.volumes  # None unless the walls have guards (Fig. 3): the fast path
    nb = work.neighbors
    lap("neighbors")

    gap = wall_gap(state.position, nb.indptr, nb.indices, moving, state.wall_depth, period)
    gdot, eta = effective_viscosity(state, model, nb, moving, gap, period, volume)
    state.shear_rate, state.viscosity = gdot, eta
    lap("rheology")
    viscous = None
    implicit = _use_implicit(model, dt, eta, moving)
    if implicit:  # gravity now, the viscous solve after the projection (see the docstring)
        u_star = state.velocity.copy()
        u_star[moving] += dt * model.gravity_vector
    else:
        stress = model.particle_stress
        pair_eta = pair_viscosity(model, eta, moving) if stress else eta
        u_star = predict_velocity(state.position, state.velocity, nb.indptr, nb.indices, moving,
                                  pair_eta, model.density, model.gravity_vector, dt,
                                  model.re_laplacian, ll.n0, ll.lam, d,
                                  model.viscosity_mean == "midpoint" and not stress, gdot,
                                  state.pressure, model.law_parameters, state.wall_depth, gap,
                                  model.wall_mirror_beta_max, period, volume)
        if stress:  # the particle-stress part of eta' (physics/stress.py)
            k, k0, c = yield_operator(state, model, work, nb, moving, eta, gap, volume)
            rows = np.flatnonzero(moving)
            u_star[rows] -= dt * (k @ state.velocity[rows] + k0 - c)
    r_star = advance_positions(state.position, u_star, moving, dt)
    if periodic:
        wrap_positions(r_star, work.lo, period, moving)
    lap("explicit")
    work.refresh(state, r_star)
    nb = work.neighbors
    lap("neighbors")
    near_ptr, near_idx = nb.within(model.re_density)  # the pairs of the r_e kernels
    r_star, u_star, collisions = collide(r_star, u_star,
                                         *nb.within(model.collision_distance * model.spacing),
                                         moving, model.collision_distance * model.spacing,
                                         model.restitution, dt, period)
    if periodic:
        wrap_positions(r_star, work.lo, period, moving)
    lap("explicit")

    n_star, count = number_density(r_star, near_ptr, near_idx, has_pressure, everyone,
                                   model.re_density, period, volume)
    surface = detect_free_surface(n_star, count, has_pressure, ld.n0, ld.count,
                                  model.surface_beta, model.surface_beta_count)
    lap("density")

    source = source_term(model.source_term, position=r_star, velocity=u_star,
                         number_density=n_star, indptr=near_ptr, indices=near_idx,
                         rows=has_pressure, all_particles=everyone, rho=model.density, dt=dt,
                         n0=ld.n0, re=model.re_density, dim=d,
                         relaxation=model.source_relaxation, period=period, volume=volume)
    kappa_diag = _compressibility_diag(model, ll, dt)
    ppe_rows = work.pressure_rows(has_pressure, all_inner)
    surface_value = None
    if model.surface_pressure == "half-layer":  # p l0/2 below the surface, lagged one step
        surface_value = half_layer_pressure(r_star, state.pressure, near_ptr, near_idx,
                                            surface & (moving | erodible), has_pressure,
                                            model.re_density, ld.n0, d, model.spacing,
                                            period, volume)
    a, b, rows, dirichlet = assemble_ppe(r_star, nb.indptr, nb.indices, has_pressure, surface,
                                         n_star, source, re_lap=model.re_laplacian,
                                         n0_lap=ll.n0, lam=ll.lam, dim=d,
                                         compressibility_diag=kappa_diag, period=period,
                                         volume=volume, rows_mask=ppe_rows,
                                         dirichlet_value=surface_value)
    lap("assembly")

    sparse = None  # the same rows with the smaller radius, for the AMG hierarchy only
    if model.preconditioner_radius < model.radius_laplacian:
        sparse = partial(_preconditioner_matrix, model, dt, r_star, nb, has_pressure,
                         dirichlet, n_star, source, period, volume, ppe_rows)
    # warm start from the previous pressure; a spare row starts (and ends) at 0
    p_rows, info = work.solver.solve(a, b, np.where(has_pressure[rows], state.pressure[rows], 0.0),
                                     sparse)
    seconds["setup"] += info.setup_seconds
    seconds["solve"] += info.solve_seconds
    clock = time.perf_counter()

    if model.clip_negative_pressure:
        np.maximum(p_rows, 0.0, out=p_rows)
    pressure = np.zeros(state.size)
    pressure[rows] = p_rows
    pressure[~has_pressure] = 0.0  # the spare rows' p (zero to the solver's tolerance)
    grad_p = pressure_gradient(model.pressure_gradient, r_star, pressure, near_ptr, near_idx,
                               moving, has_pressure, model.re_density, ld.n0, d, period,
                               volume)
    u_corr = -dt / model.density * grad_p
    if model.dynamic_stabilisation > 0.0:
        u_corr += dynamic_stabilisation(r_star, u_star + u_corr,
                                        *nb.within(model.dynamic_stabilisation * model.spacing),
                                        moving, model.dynamic_stabilisation * model.spacing,
                                        model.ds_relaxation, dt, period)
    state.velocity = u_star + u_corr
    state.position = advance_positions(r_star, u_corr, moving, dt)
    if periodic:
        wrap_positions(state.position, work.lo, period, moving)
    state.pressure = pressure
    state.number_density = n_star
    state.free_surface = dirichlet
    lap("correction")

    if implicit:
        if not model.rheology.is_newtonian:  # tau0 from this step's pressure
            eta = model.rheology.viscosity(gdot, pressure, model.dynamic_viscosity)
            eta[~moving] = 0.0
            state.viscosity = eta
        u_new, viscous = implicit_viscous_velocity(state, model, work, nb, moving, eta, gap, dt,
                                                   volume)
        # the viscous change of velocity also moves the particles: r = r^m + u^(m+1) dt
        state.position = advance_positions(state.position, u_new - state.velocity, moving, dt)
        if periodic:
            wrap_positions(state.position, work.lo, period, moving)
        state.velocity = u_new
        seconds["viscous_solve"] += time.perf_counter() - clock
        clock = time.perf_counter()
    deposited = eroded = 0
    if model.erosion.enabled:
        deposited, eroded = erosion_deposition(state, model, work.neighbors, period)
        if deposited or eroded:  # the matrices change size: new preconditioners
            work.solver.invalidate()
            work.viscous_solver.invalidate()
        lap("erosion")
    return StepInfo(dt, info, collisions, int(dirichlet.sum()), seconds=seconds, viscous=viscous,
                    deposited=deposited, eroded=eroded)


def _preconditioner_matrix(model, dt, position, nb, has_pressure, dirichlet, number_density,
                           source, period, volume, rows_mask):
    """The step's PPE over the same rows and Dirichlet set, assembled with r_e =
    ``preconditioner_radius`` (sparser; amg-cg builds its hierarchy on it)."""
    re = model.preconditioner_radius * model.spacing
    lc = lattice_constants(model.spacing, re, model.dim)
    return assemble_ppe(position, *nb.within(re), has_pressure, dirichlet, number_density,
                        source, re_lap=re, n0_lap=lc.n0, lam=lc.lam, dim=model.dim,
                        compressibility_diag=_compressibility_diag(model, lc, dt),
                        period=period, volume=volume, rows_mask=rows_mask)[0]


def _compressibility_diag(model, lattice, dt):
    """c = (lambda n0_lap / 2d) rho kappa / dt^2 of the PPE (physics/pressure.py)."""
    return (lattice.lam * lattice.n0 / (2.0 * model.dim)) * model.density \
        * model.compressibility / dt**2


@numba.njit(parallel=True, cache=True)
def active_walls(inner, fluid, indptr, indices):
    """Inner-wall particles with a fluid (moving or erodible) particle in their neighbour list.

    The list reaches r_e,lap + skin, beyond the r_e of the pressure gradient, so a wall
    particle outside it influences no fluid particle in this step; leaving it out of the
    pressure equation is exact for the fluid up to its effect on the active walls' own
    Laplacian at the edge of the active zone. In a chute the walls outside the snow's reach are
    most of the particles (docs/performance.md)."""
    out = np.zeros(inner.shape[0], dtype=np.bool_)
    rows_on = np.flatnonzero(inner)  # balanced threads (see operators.py)
    for slot in numba.prange(rows_on.shape[0]):
        i = rows_on[slot]
        for k in range(indptr[i], indptr[i + 1]):
            if fluid[indices[k]]:
                out[i] = True
                break
    return out


def erosion_deposition(state: ParticleState, model: MPSModel, nb: NeighborList,
                       period) -> tuple[int, int]:
    """Eq. 23 at the end of the step (physics/erosion.py); returns (deposited, eroded)."""
    e = model.erosion
    speed = np.linalg.norm(state.velocity, axis=1)
    state.mobilised |= (state.kind == Kind.MOVING) & (speed >= e.deposition_speed)
    g = model.gravity_vector
    down = g / max(float(np.linalg.norm(g)), 1e-300)
    reach = max(model.re_density, e.contact_distance * model.spacing)
    deposit, erode = transitions(state.position, state.velocity, state.kind, state.pressure,
                                 state.mobilised, *nb.within(reach), down, model.re_density,
                                 e.contact_distance * model.spacing,
                                 np.cos(np.radians(e.support_cone_deg)),
                                 model.rheology.adhesive_force, model.rheology.tan_phi,
                                 e.deposition_speed, e.erosion_speed,
                                 0.5 * model.density * float(np.linalg.norm(g)) * model.spacing,
                                 period)
    apply_transitions(state, deposit, erode)
    return int(deposit.sum()), int(erode.sum())


def effective_viscosity(state: ParticleState, model: MPSModel, nb: NeighborList,
                        moving: np.ndarray, gap: np.ndarray,
                        period: np.ndarray | None,
                        volume: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Shear rate (1/s) and eta' (Pa s) per particle at the start of the step (Eq. 22 with the
    pressure of the previous step in tau0). Fixed particles get eta' = 0 (unused)."""
    eta0 = model.dynamic_viscosity
    if model.rheology.is_newtonian:
        return np.zeros(state.size), np.where(moving, eta0, 0.0)
    gdot = shear_rate(state.position, state.velocity, *nb.within(model.re_shear_rate), moving,
                      model.re_shear_rate, model.lattice_shear_rate.n0, model.dim,
                      state.wall_depth,
                      gap, model.wall_mirror_beta_max, period, volume)
    eta = model.rheology.viscosity(gdot, state.pressure, eta0)
    eta[~moving] = 0.0
    return gdot, eta


def _use_implicit(model: MPSModel, dt: float, eta: np.ndarray, moving: np.ndarray) -> bool:
    if model.viscous_scheme != "auto":
        return model.viscous_scheme == "implicit"
    eta_max = float(eta.max()) if moving.any() else 0.0
    return dt > explicit_limit(eta_max, model.density, model.spacing, model.diffusion_number)


def implicit_viscous_velocity(state, model, work, nb, moving, eta, gap, dt, volume=None):
    """Backward-Euler viscous step on the projected velocity (no body force: gravity went in
    before the projection): one SPD system, solved for each velocity component with the
    current velocity as the first guess. Returns (u, SolveInfo summed over components)."""
    a, rhs, rows = viscous_system(state, model, work, nb, moving, eta, gap, dt, volume)
    u_star = state.velocity.copy()
    total = SolveInfo(0, 0.0, True, 0.0, 0.0, False)
    components = (0, 2) if model.dim == 2 else (0, 1, 2)
    for c in components:
        x, info = work.viscous_solver.solve(a, rhs[:, c], state.velocity[rows, c])
        u_star[rows, c] = x
        total = SolveInfo(total.iterations + info.iterations, max(total.residual, info.residual),
                          total.converged and info.converged,
                          total.setup_seconds + info.setup_seconds,
                          total.solve_seconds + info.solve_seconds, total.rebuilt or info.rebuilt)
    return u_star, total


def viscous_system(state, model, work, nb, moving, eta, gap, dt, volume=None):
    """(A, rhs, rows) of the backward-Euler viscous step (physics/viscosity.assemble_viscous);
    with the particle stress (``model.particle_stress``) the pairs carry eta + theta eta_y only
    (pair_viscosity) and dt K of physics/stress.py the rest of eta'."""
    ll = model.lattice_laplacian
    stress = model.particle_stress
    pair_eta = pair_viscosity(model, eta, moving) if stress else eta
    a, rhs, rows = assemble_viscous(state.position, state.velocity, nb.indptr, nb.indices,
                                    moving, pair_eta, rho=model.density,
                                    gravity=np.zeros(3), dt=dt,
                                    re_lap=model.re_laplacian, n0_lap=ll.n0, lam=ll.lam,
                                    dim=model.dim,
                                    pair_mean="harmonic" if stress else model.viscosity_mean,
                                    shear_rate=state.shear_rate, pressure=state.pressure,
                                    law=model.law_parameters, wall_depth=state.wall_depth, gap=gap,
                                    beta_max=model.wall_mirror_beta_max, period=work.period,
                                    volume=volume)
    if stress:
        k, k0, c = yield_operator(state, model, work, nb, moving, eta, gap, volume)
        a = (a + dt * k).tocsr()
        rhs = rhs - dt * (k0 - c)
    return a, rhs, rows


def pair_viscosity(model, eta, moving):
    """The particle viscosity the pairs carry with ``viscous_form = "stress"``:
    eta + theta eta_y, theta = ``yield_pair_fraction`` (physics/stress.py: the pairs' share
    damps the null mode of Eq. 4), with the harmonic pair mean. (With a given dilatant k below
    eta / gdot, eta' < eta and the pairs still carry eta: eta_y is clipped at 0.)"""
    eta0 = model.dynamic_viscosity
    theta = model.yield_pair_fraction
    return np.where(moving, eta0 + theta * np.maximum(eta - eta0, 0.0), 0.0)


def yield_operator(state, model, work, nb, moving, eta, gap, volume=None):
    """K, k0, c of physics/stress.stress_operator for (1 - theta) eta_y, eta_y = eta' - eta, over
    the moving particles (clipped at 0: a given dilatant k below eta/gdot would make it
    negative; theta = ``yield_pair_fraction``, the share on the pairs), c at the current
    velocity."""
    grads, known, rows = gradient_matrices(
        state.position, state.velocity, *nb.within(model.re_shear_rate), moving,
        re=model.re_shear_rate, n0=model.lattice_shear_rate.n0, dim=model.dim,
        wall_depth=state.wall_depth, gap=gap, beta_max=model.wall_mirror_beta_max,
        period=work.period, volume=volume)
    eta0 = model.dynamic_viscosity
    share = 1.0 - model.yield_pair_fraction
    eta_yield = share * np.maximum(eta[rows] - eta0, 0.0)
    velocity = state.velocity[rows]
    # eta_y for the lagged term at |grad u| (Frobenius), not at sqrt(2 D:D): equal in simple
    # shear, but in a rotation sqrt(2 D:D) ~ 0 would leave eta_y at m tau0 and tau = eta_y grad u
    # unbounded; so tau <= tau0 (Bingham branch) whatever the flow
    grad = velocity_gradient(grads, known, velocity)
    gradient_norm = np.sqrt(np.einsum("iab,iab->i", grad, grad))
    eta_now = model.rheology.viscosity(gradient_norm, state.pressure[rows], eta0)
    surface = near_free_surface(state.position, *nb.within(model.re_shear_rate), moving,
                                state.free_surface, model.re_shear_rate, work.period)
    return stress_operator(grads, known, eta_yield, velocity, rho=model.density,
                           eta_yield_now=share * np.maximum(eta_now - eta0, 0.0),
                           bulk=~surface[rows])
