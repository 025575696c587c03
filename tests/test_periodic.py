"""Periodic boundaries (minimum image): helpers, every pair kernel, the model and a short run."""

import numpy as np
import pytest

from snowmps.geometry import lattice_block, tank_walls, wall_layout
from snowmps.model import MPSModel
from snowmps.neighbors import build_neighbor_csr
from snowmps.operators import (absent, as_period, as_volume, displacement, divergence, gradient,
                               laplacian, lattice_constants, number_density, wrap, wrap_positions)
from snowmps.physics.collision import collide
from snowmps.physics.pressure import (assemble_ppe, dynamic_stabilisation,
                                      local_minimum_pressure, pressure_gradient, source_term)
from snowmps.physics.rheology import Rheology, shear_rate
from snowmps.physics.viscosity import assemble_viscous, predict_velocity
from snowmps.physics.walls import wall_gap
from snowmps.state import Kind, ParticleState
from snowmps.timestep import Workspace, step

OPEN, UNIT = as_period(None), as_volume(None)  # nothing periodic, every volume 1


def test_wrap_and_displacement():
    assert wrap(0.3, 1.0) == pytest.approx(0.3)
    assert wrap(0.7, 1.0) == pytest.approx(-0.3)
    assert wrap(-0.7, 1.0) == pytest.approx(0.3)
    assert wrap(2.2, 1.0) == pytest.approx(0.2)
    assert wrap(0.7, 0.0) == 0.7  # not periodic
    pos = np.array([[0.05, 0.0, 0.5], [0.95, 0.0, 0.1]])
    period = np.array([1.0, 0.0, 0.0])
    dx, dy, dz = displacement(pos, 0, 1, period)
    assert (dx, dy, dz) == pytest.approx((-0.1, 0.0, -0.4))
    assert displacement(pos, 0, 1, np.zeros(3)) == pytest.approx((0.9, 0.0, -0.4))


def test_wrap_positions_in_place_and_only_rows():
    lo = np.array([-0.5, 0.0, 0.0])
    length = np.array([2.0, 0.0, 1.0])
    pos = np.array([[1.6, 3.0, 1.2], [-0.6, -7.0, -0.1], [0.2, 0.0, 0.3], [-2.6, 0.0, 5.0]])
    rows = np.array([True, True, True, False])
    wrap_positions(pos, lo, length, rows)
    np.testing.assert_allclose(pos[:3], [[-0.4, 3.0, 0.2], [1.4, -7.0, 0.9], [0.2, 0.0, 0.3]])
    assert pos[3].tolist() == [-2.6, 0.0, 5.0]  # not a row: untouched
    wrap_positions(pos, lo, length, np.ones(len(pos), bool))
    assert lo[0] <= pos[3, 0] < lo[0] + length[0] and 0.0 <= pos[3, 2] < 1.0
    # a hair below lo must not land on lo + L (the half-open interval)
    tiny = np.array([[-1e-18, 0.0, 0.0]])
    wrap_positions(tiny, np.zeros(3), np.array([1.0, 0.0, 0.0]), np.ones(1, bool))
    assert 0.0 <= tiny[0, 0] < 1.0


def test_model_periodic_fields():
    m = MPSModel(dim=2, spacing=0.01, periodic_lo=(-0.2, 0, 0), periodic_length=(0.5, 0, 0))
    assert m.period.dtype == np.float64 and m.period.tolist() == [0.5, 0.0, 0.0]
    assert m.periodic_origin.tolist() == [-0.2, 0.0, 0.0]
    assert m.is_periodic and not MPSModel(dim=2, spacing=0.01).is_periodic
    assert MPSModel(dim=2, spacing=0.01).period.tolist() == [0.0, 0.0, 0.0]
    with pytest.raises(ValueError, match="periodic_length"):
        MPSModel(dim=2, spacing=0.01, periodic_length=(-1.0, 0, 0))
    with pytest.raises(ValueError, match="periodic_length"):
        MPSModel(dim=2, spacing=0.01, periodic_length=(1.0, 0))
    with pytest.raises(ValueError, match="periodic_lo"):
        MPSModel(dim=2, spacing=0.01, periodic_lo=("a", 0, 0))
    # cutoff (3.1 + 0.3) l0 = 0.034 m: 3 x 0.034 = 0.102 m is the shortest period
    with pytest.raises(ValueError, match="at least 3"):
        MPSModel(dim=2, spacing=0.01, periodic_length=(0.1, 0, 0))
    MPSModel(dim=2, spacing=0.01, periodic_length=(0.103, 0, 0))


def test_open_forms_of_period_and_volume_agree(rng):
    """The kernels' runtime forms of "nothing periodic" and "every volume 1" (operators.py:
    zeros and an empty array) give bit for bit what a periodic length far beyond every
    pair's reach and explicit unit volumes give, so one compiled version serves both."""
    pos, kind, _, l0 = _disordered(rng)
    vel = rng.normal(size=pos.shape) * [1, 0, 1]
    phi = rng.normal(size=len(pos))
    far = np.full(3, 1e3)  # every pair vector far below half of it: wrap(d, L) = d exactly
    ip, ix = build_neighbor_csr(pos, 3.4 * l0)
    ip0, ix0 = build_neighbor_csr(pos, 3.4 * l0, period=OPEN)
    assert np.array_equal(ip, ip0) and np.array_equal(ix, ix0)
    everyone = np.ones(len(pos), bool)
    ones = np.ones(len(pos))
    c = lattice_constants(l0, 3.1 * l0, 2)
    args = (pos, vel, ip, ix, everyone, everyone, 3.1 * l0, c.n0, c.lam, 2)
    ref = laplacian(*args, OPEN, UNIT)
    assert np.abs(ref).max() > 0.0
    assert np.array_equal(laplacian(*args, far, ones), ref)
    nd = number_density(pos, ip, ix, everyone, everyone, 2.1 * l0, OPEN,
                        UNIT)[0]
    assert np.array_equal(number_density(pos, ip, ix, everyone, everyone, 2.1 * l0, far,
                                         ones)[0], nd)
    assert np.array_equal(gradient(pos, phi, ip, ix, everyone, everyone, 2.1 * l0, 1.0, 2),
                          gradient(pos, phi, ip, ix, everyone, everyone, 2.1 * l0, 1.0, 2,
                                   far, ones))
    with pytest.raises(ValueError, match="3 components"):
        as_period([1.0, 0.0])


def _disordered(rng, l0=0.1, nx=16, nz=8):
    """A noisy 2D lattice [0, nx l0) x [0, nz l0), periodic in x; the bottom two rows fixed."""
    pos = lattice_block([0, 0, 0], [nx * l0, 0, nz * l0], l0, 2)
    pos += rng.normal(scale=0.15 * l0, size=pos.shape) * [1, 0, 1]
    period = np.array([nx * l0, 0.0, 0.0])
    wrap_positions(pos, np.zeros(3), period, np.ones(len(pos), bool))
    kind = np.where(pos[:, 2] < 2 * l0, Kind.INNER_WALL, Kind.MOVING).astype(np.int8)
    return pos, kind, period, l0


def _all_kernels(pos, kind, vel, phi, period, l0):
    """Every pair kernel on one configuration; returns a dict of results."""
    n = len(pos)
    re, re_lap = 2.1 * l0, 3.1 * l0
    ld, ll = lattice_constants(l0, re, 2), lattice_constants(l0, re_lap, 2)
    moving = kind == Kind.MOVING
    has_p = np.ones(n, bool)
    everyone = np.ones(n, bool)
    ip, ix = build_neighbor_csr(pos, re_lap + 0.3 * l0, period=period)
    out = {}
    out["nd"], out["count"] = number_density(pos, ip, ix, everyone, everyone, re, period, UNIT)
    out["grad"] = gradient(pos, phi, ip, ix, everyone, everyone, re, ld.n0, 2, period)
    out["lap"] = laplacian(pos, vel, ip, ix, everyone, everyone, re_lap, ll.n0, ll.lam, 2,
                           period, UNIT)
    out["div"] = divergence(pos, vel, ip, ix, everyone, everyone, re, ld.n0, 2, period, UNIT)
    eta = np.where(moving, 10.0 + pos[:, 2], 0.0)  # variable viscosity, Pa s
    depth = np.where(moving, 0.0, 2 * l0 - pos[:, 2])  # mirrored no-slip below z = 2 l0
    gap = wall_gap(pos, ip, ix, moving, depth, period)
    out["gap"] = gap
    gdot = np.abs(phi) * 7.0  # any per-particle fields: the kernels must be shift invariant
    p_mid = 100.0 * np.abs(phi)
    law = Rheology("bingham_dilatant", adhesive_force=5.0, friction_angle_deg=24.0,
                   switching_shear_rate=3.0).law_parameters(0.5)
    out["u_star"] = predict_velocity(pos, vel, ip, ix, moving, eta, 1000.0,
                                     np.array([0, 0, -9.81]), 1e-3, re_lap, ll.n0, ll.lam, 2,
                                     True, gdot, p_mid, law, depth, gap, 3.0, period, UNIT)
    out["gdot"] = shear_rate(pos, vel, ip, ix, moving, re, ld.n0, 2, depth, gap, 3.0, period,
                             UNIT, absent(None, 3))
    a, rhs, rows = assemble_viscous(pos, vel, ip, ix, moving, eta, rho=1000.0,
                                    gravity=np.zeros(3), dt=1e-3, re_lap=re_lap, n0_lap=ll.n0,
                                    lam=ll.lam, dim=2, pair_mean="midpoint", shear_rate=gdot,
                                    pressure=p_mid, law=law, wall_depth=depth, gap=gap,
                                    beta_max=3.0,
                                    period=period)
    out["viscous_rhs"] = np.zeros_like(vel)
    out["viscous_rhs"][rows] = rhs
    out["viscous_diag"] = np.zeros(len(pos))
    out["viscous_diag"][rows] = a.diagonal()
    r_c, out["u_coll"], out["hits"] = collide(pos, vel, ip, ix, moving, 0.9 * l0, 0.2, 1e-3,
                                              period)
    out["dr_coll"] = r_c - pos
    out["ds"] = dynamic_stabilisation(pos, vel, ip, ix, moving, l0, 0.5, 1e-3, period)
    out["pmin"] = local_minimum_pressure(pos, phi, ip, ix, has_p, re, period)
    for name in ("plain", "koshizuka-oka", "corrected"):
        out[f"gradp-{name}"] = pressure_gradient(name, pos, phi, ip, ix, moving, has_p, re,
                                                 ld.n0, 2, period)
    out["source"] = source_term("tanaka-masunaga", position=pos, velocity=vel,
                                number_density=out["nd"], indptr=ip, indices=ix, rows=has_p,
                                all_particles=everyone, rho=1000.0, dt=1e-3, n0=ld.n0, re=re,
                                dim=2, relaxation=0.01, period=period)
    surface = pos[:, 2] > 7 * l0
    a, b, rows, dirichlet = assemble_ppe(pos, ip, ix, has_p, surface, out["nd"], out["source"],
                                         re_lap=re_lap, n0_lap=ll.n0, lam=ll.lam, dim=2,
                                         period=period)
    out["A"] = a.toarray()
    out["b"] = b
    return out


def test_every_pair_kernel_is_invariant_under_a_periodic_shift(rng):
    """Shifting the whole configuration along the periodic axis (and wrapping) changes which
    pairs cross the boundary but must change no result."""
    pos, kind, period, l0 = _disordered(rng)
    vel = rng.normal(size=pos.shape) * [1, 0, 1]
    phi = rng.normal(size=len(pos))
    ref = _all_kernels(pos, kind, vel, phi, period, l0)
    assert ref["hits"] > 0 and abs(ref["ds"]).max() > 0
    for shift in (0.37, 0.8, 1.55):
        moved = pos + [shift, 0, 0]
        wrap_positions(moved, np.zeros(3), period, np.ones(len(moved), bool))
        got = _all_kernels(moved, kind, vel, phi, period, l0)
        for key, value in ref.items():
            np.testing.assert_allclose(got[key], value, rtol=1e-9, atol=1e-9, err_msg=key)
    # and without the period the same shift does change them (the test has teeth)
    open_ = _all_kernels(moved, kind, vel, phi, np.zeros(3), l0)
    assert not np.allclose(open_["nd"], ref["nd"])


# --- a still water layer on a bed periodic in x -------------------------------------------

def periodic_still_water(nx=40, nz=10, spacing=0.02, **model_options):
    """Water ``nz`` layers deep on a flat bed, periodic in x over nx l0, no side walls (2D).

    The bed is the bottom of :func:`snowmps.geometry.tank_walls` cut to [0, L): its layers then
    span exactly the periodic box with spacing l0, so the lattice is seamless across x = L."""
    length = nx * spacing
    model = MPSModel(dim=2, spacing=spacing, periodic_length=(length, 0.0, 0.0),
                     **model_options)
    inner, layers = wall_layout(model.discretisation)
    height = nz * spacing
    fluid = lattice_block([0, 0, 0], [length, 0, height], spacing, 2)
    walls, wall_kind = tank_walls([0, 0, 0], [length, 0, height + 3 * spacing], spacing, 2,
                                  layers, inner)
    bed = (walls[:, 0] > 0.0) & (walls[:, 0] < length)
    walls, wall_kind = walls[bed], wall_kind[bed]
    pos = np.vstack([fluid, walls])
    kind = np.concatenate([np.full(len(fluid), Kind.MOVING, np.int8), wall_kind])
    return model, ParticleState.from_positions(pos, kind)


def test_bed_is_seamless_across_the_boundary():
    model, state = periodic_still_water()
    x = state.position[:, 0]
    assert x.min() == pytest.approx(0.5 * model.spacing)
    assert x.max() == pytest.approx(model.periodic_length[0] - 0.5 * model.spacing)
    # every bed row has nx particles: nothing missing or doubled at the ends
    bed_z = state.position[state.kind != Kind.MOVING, 2]
    rows, counts = np.unique(np.round(bed_z / model.spacing, 6), return_counts=True)
    assert (counts == 40).all() and len(rows) == 4


def test_periodic_still_water_stays_still():
    model, state = periodic_still_water()
    work = Workspace(model)
    n_moving = state.count(Kind.MOVING)
    ids = np.sort(state.particle_id)
    wall_before = {int(i): p.copy() for i, p, k in zip(state.particle_id, state.position,
                                                       state.kind) if k != Kind.MOVING}
    length = model.periodic_length[0]
    dt = model.stable_dt(0.0)
    for _ in range(300):  # 0.4 s
        step(state, model, work, dt)
    moving = state.kind == Kind.MOVING
    # every particle kept, moving ones inside the box, walls exactly where they were
    assert state.count(Kind.MOVING) == n_moving
    assert np.array_equal(np.sort(state.particle_id), ids)
    assert np.isfinite(state.position).all() and np.isfinite(state.velocity).all()
    x = state.position[moving, 0]
    assert (x >= 0.0).all() and (x < length).all()
    for i, p, k in zip(state.particle_id, state.position, state.kind):
        if k != Kind.MOVING:
            assert np.array_equal(p, wall_before[int(i)])
    # still: speeds small compared with sqrt(g H) ~ 1.4 m/s
    assert np.abs(state.velocity[moving]).max() < 0.01
    # interior number density near n0 (at the ends as in the middle)
    n0 = model.lattice_density.n0
    z = state.position[:, 2]
    interior = moving & (z < 10 * model.spacing - 3 * model.spacing)
    dev = abs(state.number_density[interior] / n0 - 1.0)
    assert dev.mean() < 0.005 and dev.max() < 0.02
    ends = interior & ((state.position[:, 0] < 3 * model.spacing)
                       | (state.position[:, 0] > length - 3 * model.spacing))
    assert ends.sum() > 0 and dev[ends[interior]].max() < 0.02
    # no pile-up at the ends: the x-histogram is flat (10 columns per bin)
    hist, _ = np.histogram(x, bins=4, range=(0.0, length))
    assert abs(hist / hist.mean() - 1.0).max() < 0.05
    # the free surface stays flat and in place
    top = state.position[moving & state.free_surface, 2]
    assert abs(np.median(top) - 9.5 * model.spacing) < 0.5 * model.spacing


def test_periodic_layer_drifting_through_the_boundary():
    """A slightly disordered layer moving at 0.5 m/s along x: a quarter of it crosses x = L
    within 0.4 s. Nothing is lost, nothing piles up at the seam, the density stays near n0.

    jacobi-cg: with fewer than 500 unknowns pyamg's whole hierarchy is its dense coarse solve
    (pinv by LAPACK gesdd), which was seen to fail to converge on a well-conditioned
    matrix of this case (another seed); that is a solver matter, not a periodic one."""
    model, state = periodic_still_water(solver="jacobi-cg")
    from snowmps.diagnostics import max_speed

    rng = np.random.default_rng(1)
    moving = state.kind == Kind.MOVING
    state.position[moving] += rng.normal(scale=0.1 * model.spacing,
                                         size=(moving.sum(), 3)) * [1, 0, 1]
    state.velocity[moving, 0] = 0.5
    length = model.periodic_length[0]
    start = np.empty(state.size)
    start[state.particle_id] = state.position[:, 0]
    travel = np.zeros(state.size)  # unwrapped x-displacement per particle id
    work = Workspace(model)
    for _ in range(300):
        dt = model.stable_dt(max_speed(state))
        before = np.empty(state.size)
        before[state.particle_id] = state.position[:, 0]
        step(state, model, work, dt)
        d = state.position[:, 0] - before[state.particle_id]
        travel[state.particle_id] += d - length * np.floor(d / length + 0.5)
    moving = state.kind == Kind.MOVING
    ids = state.particle_id[moving]
    x = state.position[moving, 0]
    assert moving.sum() == 400 and (x >= 0.0).all() and (x < length).all()
    assert np.isfinite(state.velocity).all()
    # every particle went along with the layer, a quarter of them across the seam
    assert 0.1 < travel[ids].min() and travel[ids].max() < 0.25
    assert ((start[ids] + travel[ids]) >= length).sum() >= 80
    assert 0.45 < state.velocity[moving, 0].mean() < 0.52
    z = state.position[:, 2]
    interior = moving & (z < 7 * model.spacing)
    dev = abs(state.number_density[interior] / model.lattice_density.n0 - 1.0)
    assert dev.mean() < 0.02 and dev.max() < 0.08
    hist, _ = np.histogram(x, bins=4, range=(0.0, length))
    assert abs(hist / hist.mean() - 1.0).max() < 0.05


def test_dam_break_with_a_periodic_span_stays_plane():
    from snowmps.cases.tanks import dam_break

    l0 = 0.025
    case = dam_break(dim=3, spacing=l0, width=12 * l0, periodic_span=True)
    wide = dam_break(dim=3, spacing=l0, width=24 * l0, periodic_span=True)
    counts, counts_wide = case.state.counts(), wide.state.counts()
    # no side walls: every kind doubles with the width, and nothing lies outside [0, W)
    assert all(counts_wide[k] == 2 * counts[k] for k in counts)
    y = case.state.position[:, 1]
    assert y.min() > 0 and y.max() < 12 * l0
    s, m = case.state, case.model
    work = Workspace(m)
    for _ in range(40):
        step(s, m, work, 1e-3)
    fluid = s.kind == Kind.MOVING
    speed = np.abs(s.velocity[fluid]).max()
    assert speed > 0.1  # the column collapses (about 0.4 m/s after 0.04 s)
    # translation invariance across the span: the sections move alike to round-off
    assert np.abs(s.velocity[fluid, 1]).max() < 1e-9 * speed
    pos = s.position[fluid]
    section = np.floor(pos[:, 1] / l0).astype(int)

    def sorted_xz(j):
        xz = pos[section == j][:, [0, 2]]
        return xz[np.lexsort((xz[:, 1], xz[:, 0]))]

    assert all(np.allclose(sorted_xz(j), sorted_xz(0), rtol=0, atol=1e-9) for j in range(12))


def test_snow_block_with_a_periodic_span_has_no_side_walls():
    """The 3D sliding block of infinite width (validate/sliding_block.py): the chute wraps
    across its 12 l0 span, with walls only below and at the ends."""
    from snowmps.cases.slope import snow_block

    l0 = 0.02
    case = snow_block(dim=3, spacing=l0, slope_deg=34.0, block_length=0.2, block_height=0.04,
                      width=12 * l0, chute_length=0.6, end_time=0.1, periodic_span=True)
    y = case.state.position[:, 1]
    assert y.min() > 0.0 and y.max() < 12 * l0
    assert case.model.periodic_length == pytest.approx((0.0, 12 * l0, 0.0))
    walled = snow_block(dim=3, spacing=l0, slope_deg=34.0, block_length=0.2, block_height=0.04,
                        width=12 * l0, chute_length=0.6, end_time=0.1)
    assert len(walled.walls.bodies) == len(case.walls.bodies) + 2  # the two side walls
    assert (walled.state.position[:, 1] < 0.0).any()
    with pytest.raises(ValueError, match=r"^periodic_span needs dim = 3"):
        snow_block(dim=2, spacing=l0, periodic_span=True)
