"""The viscous and gravity terms of the step (Saito et al. 2012, Eqs. 9-10; physics/viscosity.py,
physics/stress.py).

While the viscous term is explicit, the prediction is Eq. 10, u* = u + (div(eta' grad u)/rho +
g) dt, with div(eta' grad u) pairwise or with the yield part of eta' as a particle stress
(``viscous_form``). Once dt exceeds the explicit limit (``viscous_scheme = "auto"``, or
always with ``"implicit"``), the prediction carries gravity only, and after the projection a
backward-Euler step (I - dt/rho div(eta' grad)) u = u' solves the viscous term on the
projected velocity, eta' with this step's pressure in tau0.

Why the implicit viscous solve comes last: solved before the projection (Eq. 10's place) it
would see the gravity impulse first, and a Bingham plug's eta' (up to eta + m tau0) with
no-slip walls would hold the snow up against gravity by viscosity, for the normal component
too, leaving the pressure near zero (measured: a resting layer's bed pressure 30 % below
rho g h, the yield stress tau0 = p tan(phi) with it, and the layer creeping down a slope
flatter than phi). After the projection the pressure carries the weight and the viscous step
acts on the divergence-free part only.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..physics.bed import STICK_PASSES, friction_deceleration, friction_rate, holds, \
    spend_friction, stuck_rows
from ..physics.overburden import coulomb_normal_stress
from ..physics.stress import gradient_matrices, near_free_surface, stress_operator, \
    velocity_gradient
from ..physics.viscosity import assemble_viscous, explicit_limit, predict_velocity
from ..solvers.linear import add_solves
from ..solvers.sparse import csr_add
from ..walls.stamps import wall_part
from .motion import advance


def predict(ctx) -> None:
    """u* (Eq. 10, or gravity alone when the viscous term waits for the implicit solve) and
    r* = r + u* dt (Eq. 11)."""
    s, model, dt, moving = ctx.state, ctx.model, ctx.dt, ctx.moving
    ctx.implicit = use_implicit(model, dt, ctx.viscosity, moving) or ctx.bed is not None
    if ctx.implicit:
        u_star = s.velocity.copy()
        u_star[moving] += dt * model.gravity_vector
    else:
        u_star = _explicit_velocity(ctx)
    ctx.u_star = u_star
    ctx.r_star = advance(ctx, s.position, u_star)
    ctx.work.walls.keep_out(ctx, s.position, ctx.r_star, ctx.u_star)


def _explicit_velocity(ctx):
    s, model, nb, dt, moving = ctx.state, ctx.model, ctx.nb, ctx.dt, ctx.moving
    ll, v = model.lattice_laplacian, model.viscous
    stress = model.particle_stress
    pair_eta = pair_viscosity(model, ctx.viscosity, moving) if stress else ctx.viscosity
    u_star = predict_velocity(s.position, s.velocity, nb.indptr, nb.indices, moving,
                              pair_eta, model.material.density, model.gravity_vector, dt,
                              model.re_laplacian, ll.n0, ll.lam, model.dim,
                              v.viscosity_mean == "midpoint" and not stress, ctx.shear_rate,
                              coulomb_normal_stress(ctx.work.strength, s.pressure),
                              model.law_parameters, s.wall_depth, ctx.gap,
                              v.wall_mirror_beta_max, ctx.period, ctx.volume)
    wall_b = wall_part(ctx.wall_now, "b")
    if wall_b is not None:  # the surface walls' no-slip part: -eta_i sum(omega w beta) u_i
        coef = 2.0 * model.dim / (ll.lam * ll.n0 * model.material.density)
        u_star[moving] -= (dt * coef * (pair_eta * wall_b)[moving])[:, None] * s.velocity[moving]
    if stress:  # the particle-stress part of eta' (physics/stress.py)
        k, k0, c = yield_operator(s, model, ctx.work, nb, moving, ctx.viscosity, ctx.gap,
                                  ctx.volume, wall_part(ctx.wall_now, "s"), ctx.slip_cut)
        rows = np.flatnonzero(moving)
        u_star[rows] -= dt * (k @ s.velocity[rows] + k0 - c)
    return u_star


def viscous_solve(ctx) -> None:
    """The implicit viscous step after the projection; its change of velocity also moves the
    particles: r = r^m + u^(m+1) dt."""
    s, model, moving = ctx.state, ctx.model, ctx.moving
    eta = ctx.viscosity
    if not model.rheology.is_newtonian:  # tau0 from this step's pressure
        eta = model.rheology.viscosity(ctx.shear_rate,
                                       coulomb_normal_stress(ctx.work.strength, ctx.pressure),
                                       model.dynamic_viscosity)
        eta[~moving] = 0.0
        s.viscosity = eta
    rh = model.rheology
    friction = None
    if ctx.bed is not None:  # the Coulomb bed's drag k u (physics/bed.py)
        deceleration = friction_deceleration(ctx.bed_load, rh.tan_delta,
                                             model.material.density, model.spacing)
        speed = np.linalg.norm(s.velocity, axis=1)
        friction = np.where(ctx.bed, friction_rate(deceleration, speed, model.spacing,
                                                   rh.stress_growth), 0.0)
    system = viscous_system(s, model, ctx.work, ctx.nb, moving, eta, ctx.gap, ctx.dt,
                            ctx.volume, ctx.wall_now, ctx.slip_cut)
    u_new, ctx.viscous = solve_viscous(s, model, ctx.work, system, ctx.dt, friction)
    if friction is not None:
        u_new, friction, ctx.viscous = hold_stuck_rows(s, model, ctx.work, system, ctx.dt,
                                                       ctx.bed, friction, deceleration, u_new,
                                                       ctx.viscous)
        u_new = spend_friction(u_new, ctx.bed, friction, deceleration, ctx.dt)
    before = s.position
    s.position = advance(ctx, s.position, u_new - s.velocity)
    s.velocity = u_new
    ctx.work.walls.keep_out(ctx, before, s.position, s.velocity)


def use_implicit(model, dt: float, eta: np.ndarray, moving: np.ndarray) -> bool:
    scheme = model.viscous.viscous_scheme
    if scheme != "auto":
        return scheme == "implicit"
    eta_max = float(eta.max()) if moving.any() else 0.0
    return dt > explicit_limit(eta_max, model.material.density, model.spacing,
                               model.time.diffusion_number)


def solve_viscous(state, model, work, system, dt, friction=None):
    """The backward-Euler viscous step on the projected velocity (no body force: gravity went
    in before the projection): the SPD system ``system`` = (A, rhs, rows) of
    :func:`viscous_system`, solved for the velocity components at once
    (PressureSolver.solve_columns) with the current velocity as the first guess; the Coulomb
    bed's drag rates ``friction`` (k per particle, 1/s; physics/bed.py) as dt k on the
    diagonal. Returns (u, SolveInfo summed over the components)."""
    a, rhs, rows = system
    if friction is not None:
        a = csr_add(a, sp.diags(dt * friction[rows]).tocsr())
    u_star = state.velocity.copy()
    components = [0, 2] if model.dim == 2 else [0, 1, 2]
    x, total = work.viscous_solver.solve_columns(a, rhs[:, components],
                                                 state.velocity[rows][:, components])
    u_star[np.ix_(rows, components)] = x
    return u_star, total


def hold_stuck_rows(state, model, work, system, dt, bed, friction, deceleration, u_new, info):
    """The Coulomb bed's stick passes (physics/bed.py, "Stick and slip"): the bed rows whose
    friction can stop them (:func:`~snowmps.physics.bed.stuck_rows`) are solved again held by
    the drag of a row at rest, so that the snow above them sees them at rest in the same
    solve; a held row that the snow pulls harder than its friction can hold slips again.
    At most :data:`~snowmps.physics.bed.STICK_PASSES` extra solves. Returns (u, the drag
    rates used, SolveInfo of the solves summed)."""
    at_rest = friction_rate(deceleration, np.zeros(len(friction)), model.spacing,
                            model.rheology.stress_growth)
    slipping = friction
    held = np.zeros(len(friction), dtype=bool)
    released = held.copy()  # held once and pulled free: they slip for the rest of the step
    for _ in range(STICK_PASSES):
        keeps = held & holds(u_new, model.spacing, model.rheology.stress_growth)
        released |= held & ~keeps
        now = keeps | (stuck_rows(u_new, bed, friction, deceleration, dt) & ~released)
        if np.array_equal(now, held):
            break
        held = now
        friction = np.where(held, at_rest, slipping)
        u_new, more = solve_viscous(state, model, work, system, dt, friction)
        info = add_solves(info, more)
    return u_new, friction, info


def viscous_system(state, model, work, nb, moving, eta, gap, dt, volume=None, wall=None,
                   slip_cut=None):
    """(A, rhs, rows) of the backward-Euler viscous step (physics/viscosity.assemble_viscous);
    with the particle stress (``model.particle_stress``) the pairs carry eta + theta eta_y only
    (pair_viscosity) and dt K of physics/stress.py the rest of eta'. Surface walls put their
    no-slip part, dt/rho 2d/(lambda n0) eta_i sum(omega w beta), on the diagonal."""
    ll, v = model.lattice_laplacian, model.viscous
    stress = model.particle_stress
    pair_eta = pair_viscosity(model, eta, moving) if stress else eta
    a, rhs, rows = assemble_viscous(state.position, state.velocity, nb.indptr, nb.indices,
                                    moving, pair_eta, rho=model.material.density,
                                    gravity=np.zeros(3), dt=dt,
                                    re_lap=model.re_laplacian, n0_lap=ll.n0, lam=ll.lam,
                                    dim=model.dim,
                                    pair_mean="harmonic" if stress else v.viscosity_mean,
                                    shear_rate=state.shear_rate,
                                    pressure=coulomb_normal_stress(work.strength, state.pressure),
                                    law=model.law_parameters, wall_depth=state.wall_depth,
                                    gap=gap, beta_max=v.wall_mirror_beta_max,
                                    period=work.period, volume=volume)
    wall_b = wall_part(wall, "b")
    if wall_b is not None:
        scale = dt * 2.0 * model.dim / (ll.lam * ll.n0 * model.material.density)
        a = csr_add(a, sp.diags(scale * (pair_eta * wall_b)[rows]).tocsr())
    if stress:  # a + dt K, formed at once
        a, k0, c = yield_operator(state, model, work, nb, moving, eta, gap, volume,
                                  wall_part(wall, "s"), slip_cut, into=a, scale=dt)
        rhs = rhs - dt * (k0 - c)
    return a, rhs, rows


def pair_viscosity(model, eta, moving):
    """The particle viscosity the pairs carry with ``viscous_form = "stress"``:
    eta + theta eta_y, theta = ``yield_pair_fraction`` (physics/stress.py: the pairs' share
    damps the null mode of Eq. 4), with the harmonic pair mean. (With a given dilatant k below
    eta / gdot, eta' < eta and the pairs still carry eta: eta_y is clipped at 0.)"""
    eta0 = model.dynamic_viscosity
    theta = model.viscous.yield_pair_fraction
    return np.where(moving, eta0 + theta * np.maximum(eta - eta0, 0.0), 0.0)


def yield_operator(state, model, work, nb, moving, eta, gap, volume=None, wall_s=None,
                   slip_cut=None, into=None, scale=1.0):
    """K, k0, c of physics/stress.stress_operator for (1 - theta) eta_y, eta_y = eta' - eta, over
    the moving particles (clipped at 0: a given dilatant k below eta/gdot would make it
    negative; theta = ``yield_pair_fraction``, the share on the pairs), c at the current
    velocity. ``wall_s``: the surface walls' part of the gradient (walls/stamps.py).
    ``slip_cut``: rows whose stencil a free-slip wall cuts (the Coulomb bed, physics/bed.py);
    like the free surface's, they get no correction c: a free-slip wall is traction-free, and
    c there would apply the layer's own shear stress to the wall, a second bed friction.
    ``into``, ``scale``: K comes back as into + scale K (stress_operator)."""
    grads, known, rows = gradient_matrices(
        state.position, state.velocity, *nb.within(model.re_shear_rate), moving,
        re=model.re_shear_rate, n0=model.lattice_shear_rate.n0, dim=model.dim,
        wall_depth=state.wall_depth, gap=gap, beta_max=model.viscous.wall_mirror_beta_max,
        period=work.period, volume=volume, wall_s=wall_s)
    eta0 = model.dynamic_viscosity
    share = 1.0 - model.viscous.yield_pair_fraction
    eta_yield = share * np.maximum(eta[rows] - eta0, 0.0)
    velocity = state.velocity[rows]
    # eta_y for the lagged term at |grad u| (Frobenius), not at sqrt(2 D:D): equal in simple
    # shear, but in a rotation sqrt(2 D:D) ~ 0 would leave eta_y at m tau0 and tau = eta_y grad u
    # unbounded; so tau <= tau0 (Bingham branch) whatever the flow
    grad = velocity_gradient(grads, known, velocity)
    gradient_norm = np.sqrt(np.einsum("iab,iab->i", grad, grad))
    sigma = coulomb_normal_stress(work.strength, state.pressure)
    eta_now = model.rheology.viscosity(gradient_norm, sigma[rows], eta0)
    surface = near_free_surface(state.position, *nb.within(model.re_shear_rate), moving,
                                state.free_surface, model.re_shear_rate, work.period)
    if slip_cut is not None:
        surface = surface | slip_cut
    return stress_operator(grads, known, eta_yield, velocity, rho=model.material.density,
                           eta_yield_now=share * np.maximum(eta_now - eta0, 0.0),
                           bulk=~surface[rows], into=into, scale=scale)
