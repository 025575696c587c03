"""Collisions (physics/collision.py): momentum, restitution and the fixed-wall rule."""

import numpy as np
import pytest

from snowmps.neighbors import build_neighbor_csr
from snowmps.operators import as_period
from snowmps.physics.collision import collide


def _pair(u_a, u_b, moving_b=True, gap=0.4, e=0.2, dt=1e-3):
    pos = np.array([[0.0, 0.0, 0.0], [gap, 0.0, 0.0]])
    vel = np.array([u_a, u_b], float)
    ip, ix = build_neighbor_csr(pos, 1.0)
    moving = np.array([True, moving_b])
    return collide(pos, vel, ip, ix, moving, 0.5, e, dt, as_period(None)), pos, vel


@pytest.mark.parametrize("e", [0.0, 0.2, 1.0])
def test_a_moving_pair_keeps_its_momentum_and_loses_normal_speed_by_restitution(e):
    (new_pos, new_vel, hits), pos, vel = _pair([1.0, 0.3, 0.0], [-0.5, 0.0, 0.2], e=e)
    assert hits == 2
    np.testing.assert_allclose(new_vel.sum(axis=0), vel.sum(axis=0), atol=1e-15)
    closing = vel[0, 0] - vel[1, 0]  # 1.5 m/s along x, the line of centres
    np.testing.assert_allclose(new_vel[0, 0] - new_vel[1, 0], -e * closing, atol=1e-15)
    np.testing.assert_allclose(new_vel[:, 1:], vel[:, 1:], atol=1e-15)  # tangential untouched
    np.testing.assert_allclose(new_pos - pos, (new_vel - vel) * 1e-3, atol=1e-15)


def test_against_a_fixed_particle_the_moving_one_rebounds_with_restitution():
    (_, new_vel, hits), _, vel = _pair([2.0, 0.0, 1.0], [0.0, 0.0, 0.0], moving_b=False, e=0.2)
    assert hits == 1
    np.testing.assert_allclose(new_vel[0], [-0.4, 0.0, 1.0], atol=1e-15)
    np.testing.assert_allclose(new_vel[1], 0.0)


def test_separating_or_distant_pairs_do_not_collide():
    (_, new_vel, hits), _, vel = _pair([-1.0, 0.0, 0.0], [1.0, 0.0, 0.0])
    assert hits == 0 and np.array_equal(new_vel, vel)
    (_, new_vel, hits), _, vel = _pair([1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], gap=0.6)
    assert hits == 0 and np.array_equal(new_vel, vel)
