"""Moving the particles: r += du dt with the periodic wrap (Eqs. 11 and 14), and collisions
of close pairs (physics/collision.py)."""

from __future__ import annotations

from ..operators import wrap_positions
from ..physics.collision import collide
from ..physics.viscosity import advance_positions


def advance(ctx, position, velocity):
    """position + velocity dt for the moving particles (a new array), wrapped back into the
    periodic box on periodic axes."""
    moved = advance_positions(position, velocity, ctx.moving, ctx.dt)
    wrap(ctx, moved)
    return moved


def wrap(ctx, position) -> None:
    """In place: moving particles back into the periodic box (nothing when no axis is)."""
    if ctx.model.is_periodic:
        wrap_positions(position, ctx.work.lo, ctx.period, ctx.moving)


def collisions(ctx) -> None:
    """Pairs closer than the collision distance at r* bounce (restitution), r* and u* change."""
    p = ctx.model.pressure
    distance = p.collision_distance * ctx.model.spacing
    before = ctx.r_star
    ctx.r_star, ctx.u_star, ctx.collisions = collide(
        ctx.r_star, ctx.u_star, *ctx.nb.within(distance), ctx.moving, distance, p.restitution,
        ctx.dt, ctx.period)
    wrap(ctx, ctx.r_star)
    ctx.work.walls.keep_out(ctx, before, ctx.r_star, ctx.u_star)
