"""The yield stress as the divergence of a particle stress (physics/stress.py)."""

import numpy as np
import pytest

from snowmps.geometry import lattice_block
from snowmps.neighbors import NeighborList
from snowmps.operators import absent, as_period, as_volume, lattice_constants
from snowmps.physics.rheology import shear_rate
from snowmps.physics.stress import (gradient_matrices, near_free_surface, stress_operator,
                                   velocity_gradient)
from snowmps.physics.walls import wall_gap

L0 = 0.01


def _slab(layers=8, depth_layers=4, jitter=0.0, seed=0, dim=2, length=12):
    """A strip (2D) or slab (3D, ``length`` l0 square) of fluid on a floor of mirrored wall
    particles (face at z = 0), ``length`` l0 long."""
    side = length * L0 if dim == 3 else L0
    fluid = lattice_block([0, 0, 0], [length * L0, side, layers * L0], L0, dim)
    walls = lattice_block([0, 0, -depth_layers * L0], [length * L0, side, 0.0], L0, dim)
    if jitter:
        fluid = fluid + np.random.default_rng(seed).uniform(-jitter, jitter, fluid.shape) * L0
        if dim == 2:
            fluid[:, 1] = 0.0
    pos = np.vstack([fluid, walls])
    moving = np.zeros(len(pos), bool)
    moving[:len(fluid)] = True
    depth = np.where(moving, 0.0, -pos[:, 2])
    nb = NeighborList.build(pos, 3.1 * L0, 0.0)
    gap = wall_gap(pos, nb.indptr, nb.indices, moving, depth, as_period(None))
    return pos, moving, depth, nb, gap


def test_gradient_matrices_reproduce_the_measured_shear_rate():
    pos, moving, depth, nb, gap = _slab(jitter=0.1)
    vel = np.zeros_like(pos)
    vel[moving, 0] = 3.0 * pos[moving, 2] + 40.0 * pos[moving, 2] ** 2
    vel[moving, 2] = 0.5 * pos[moving, 0]
    re = 2.1 * L0
    n0 = lattice_constants(L0, re, 2).n0
    g, known, rows = gradient_matrices(pos, vel, nb.indptr, nb.indices, moving, re=re, n0=n0,
                                       dim=2, wall_depth=depth, gap=gap, beta_max=6.0)
    grad = np.array([[gb @ vel[rows, a] + known[:, b, a] for b, gb in enumerate(g)]
                     for a in (0, 2)])  # [component a][axis b]
    d_xz = 0.5 * (grad[0, 1] + grad[1, 0])
    mine = np.sqrt(2.0 * (grad[0, 0] ** 2 + grad[1, 1] ** 2 + 2.0 * d_xz**2))
    tensor = velocity_gradient(g, known, vel[rows])
    assert np.allclose(tensor, np.moveaxis(grad, 2, 0), rtol=1e-14, atol=1e-14)
    theirs = shear_rate(pos, vel, nb.indptr, nb.indices, moving, re, n0, 2, depth, gap, 6.0,
                        as_period(None), as_volume(None), absent(None, 3))[rows]
    assert np.allclose(mine, theirs, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("dim", [2, 3])
def test_stress_divergence_identity_and_symmetry(dim):
    # F_i = -sum_k G[k, i] (tau_k - tau_i) with tau = eta_y (G u + known), on a disordered cloud
    if dim == 2:
        pos, moving, depth, nb, gap = _slab(jitter=0.15, seed=3)
    else:
        pos, moving, depth, nb, gap = _slab(layers=4, depth_layers=3, jitter=0.15, seed=3,
                                            dim=3, length=5)
    rng = np.random.default_rng(1)
    vel = np.zeros_like(pos)
    vel[moving] = rng.normal(size=(moving.sum(), 3))
    vel[~moving, 0] = 0.3  # a moving wall: the known part matters
    re = 2.1 * L0
    n0 = lattice_constants(L0, re, dim).n0
    g, known, rows = gradient_matrices(pos, vel, nb.indptr, nb.indices, moving, re=re, n0=n0,
                                       dim=dim, wall_depth=depth, gap=gap, beta_max=6.0)
    assert len(g) == dim and known.shape == (len(rows), dim, 3)
    eta_y = rng.uniform(1.0, 50.0, len(rows))
    rho = 300.0
    k, k0, c = stress_operator(g, known, eta_y, vel[rows], rho=rho)
    force = -(k @ vel[rows] + k0) + c
    expected = np.zeros_like(force)
    for b, gb in enumerate(g):
        dense = gb.toarray()
        tau = eta_y[:, None] * (dense @ vel[rows] + known[:, b, :])
        expected -= np.einsum("ki,kia->ia", dense, tau[:, None, :] - tau[None, :, :]) / rho
    assert np.allclose(force, expected, rtol=1e-10, atol=1e-10 * np.abs(expected).max())
    dense_k = k.toarray()
    assert np.allclose(dense_k, dense_k.T, atol=1e-12 * np.abs(dense_k).max())
    assert np.linalg.eigvalsh(dense_k).min() > -1e-9 * np.abs(dense_k).max()


def test_stress_divergence_is_exact_for_a_linear_stress_on_the_lattice():
    # u_x = z^2: Eq. 4 gives du/dz = 2 z exactly on a lattice, tau = eta_y 2 z, div = 2 eta_y
    pos, moving, depth, nb, gap = _slab(layers=12)
    vel = np.zeros_like(pos)
    vel[moving, 0] = pos[moving, 2] ** 2
    vel[~moving, 0] = pos[~moving, 2] ** 2  # the exact field on the walls too (no mirror)
    depth0 = np.zeros_like(depth)
    re = 2.1 * L0
    n0 = lattice_constants(L0, re, 2).n0
    g, known, rows = gradient_matrices(pos, vel, nb.indptr, nb.indices, moving, re=re, n0=n0,
                                       dim=2, wall_depth=depth0, gap=gap, beta_max=6.0)
    eta_y, rho = 7.0, 200.0
    k, k0, c = stress_operator(g, known, np.full(len(rows), eta_y), vel[rows], rho=rho)
    force = -(k @ vel[rows, 0] + k0[:, 0]) + c[:, 0]
    x, z = pos[rows, 0], pos[rows, 2]
    # two stencils (4.2 l0) from the strip's ends, its top and the floor
    interior = (z > 4.2 * L0) & (z < 7.8 * L0) & (x > 4.2 * L0) & (x < 7.8 * L0)
    assert interior.sum() >= 9
    assert np.allclose(force[interior], 2.0 * eta_y / rho, rtol=1e-9)


@pytest.mark.parametrize("field, value, words", [
    ("viscous_form", "tensor", "viscous_form must be one of"),
])
def test_bad_viscous_options_name_the_field(field, value, words):
    from snowmps.model import MPSModel

    with pytest.raises(ValueError, match=words):
        MPSModel(dim=2, spacing=L0, **{field: value})


def test_scenario_numerics_select_the_viscous_form():
    from snowmps.scenario.schema import Numerics

    assert Numerics().viscous_form == "stress"
    assert Numerics(viscous_form="pairwise").viscous_form == "pairwise"
    with pytest.raises(Exception, match="viscous_form"):
        Numerics(viscous_form="tensor")


def test_weighted_gram_matches_the_sparse_product():
    pos, moving, depth, nb, gap = _slab(layers=5, depth_layers=3, jitter=0.2, seed=5, dim=3,
                                        length=6)
    vel = np.zeros_like(pos)
    re = 2.1 * L0
    n0 = lattice_constants(L0, re, 3).n0
    g, known, rows = gradient_matrices(pos, vel, nb.indptr, nb.indices, moving, re=re, n0=n0,
                                       dim=3, wall_depth=depth, gap=gap, beta_max=6.0)
    w = np.random.default_rng(2).uniform(0.0, 3.0, len(rows))
    k, _, _ = stress_operator(g, known, w, vel[rows], rho=1.0)
    expected = sum((gb.T @ (gb.multiply(w[:, None]))).toarray() for gb in g)
    assert np.allclose(k.toarray(), expected, rtol=1e-12, atol=1e-12 * np.abs(expected).max())


@pytest.mark.parametrize("dim", [2, 3])
def test_k_added_into_a_matrix_has_the_bits_of_scipys_sum(dim):
    """stress_operator(..., into=a, scale=dt) is scipy's a + dt K entry for entry, in scipy's
    order (what the viscous step solves with), a with unsorted rows as the step's are, and
    with zero weights (K's explicit zeros) on some rows."""
    import scipy.sparse as sp

    pos, moving, depth, nb, gap = _slab(layers=5, depth_layers=3, jitter=0.2, seed=7, dim=dim,
                                        length=6)
    vel = np.zeros_like(pos)
    re = 2.1 * L0
    n0 = lattice_constants(L0, re, dim).n0
    g, known, rows = gradient_matrices(pos, vel, nb.indptr, nb.indices, moving, re=re, n0=n0,
                                       dim=dim, wall_depth=depth, gap=gap, beta_max=6.0)
    rng = np.random.default_rng(3)
    w = rng.uniform(0.0, 3.0, len(rows))
    w[rng.random(len(rows)) < 0.3] = 0.0
    m = len(rows)
    a = (sp.random(m, m, density=0.02, random_state=4, format="csr") + sp.eye(m)).tocsr()
    for i in range(m):  # the rows in a scrambled order, as assemble_viscous leaves them
        lo, hi = a.indptr[i], a.indptr[i + 1]
        order = rng.permutation(hi - lo)
        a.indices[lo:hi], a.data[lo:hi] = a.indices[lo:hi][order], a.data[lo:hi][order]
    a.has_sorted_indices = False
    k, _, _ = stress_operator(g, known, w, vel[rows], rho=1.0)
    added, _, _ = stress_operator(g, known, w, vel[rows], rho=1.0, into=a, scale=1e-3)
    expected = a + 1e-3 * k
    np.testing.assert_array_equal(added.indptr, expected.indptr)
    np.testing.assert_array_equal(added.indices, expected.indices)
    np.testing.assert_array_equal(added.data, expected.data)
    assert added.indices.dtype == expected.indices.dtype


def test_explicit_and_implicit_stress_steps_agree_for_a_small_step():
    from snowmps.cases.periodic import bingham_poiseuille
    from snowmps.state import Kind
    from snowmps.timestep import Workspace, step
    from snowmps.validate.bingham_poiseuille import analytic_velocity

    out = {}
    for scheme in ("explicit", "implicit"):
        case = bingham_poiseuille(dim=2, spacing=0.005, viscous_scheme=scheme)
        m, s, p = case.model, case.state, case.parameters
        moving = s.kind == Kind.MOVING
        # a Bingham profile 20 % short of the steady one: the viscous term is far from zero
        s.velocity[moving, 0] = 0.8 * analytic_velocity(s.position[moving, 2], p["half_width"],
                                                        p["body_force"], p["yield_stress"],
                                                        p["viscosity"])
        u0 = s.velocity[moving, 0][np.argsort(s.particle_id[moving])]
        # dt far below the plug's explicit limit (5e-8 s), so forward and backward Euler agree
        step(s, m, Workspace(m), 1e-8)  # (reorders the particles: compare by id)
        moving = s.kind == Kind.MOVING
        out[scheme] = s.velocity[moving, 0][np.argsort(s.particle_id[moving])] - u0
    body = 1e-8 * m.material.gravity[0]  # the body force's share of the change
    viscous = out["implicit"] - body
    assert np.abs(viscous).max() > 1.0 * body  # the viscous term acts (measured 2.4 x)
    # measured 3 % (the plug's stiffness dt eta'/(rho l0^2) = 0.02, and the solver tolerance)
    assert np.abs(out["explicit"] - out["implicit"]).max() < 0.06 * np.abs(viscous).max()


def _channel_state(**options):
    """The Bingham Poiseuille channel (tau0 = 10 Pa, eta = 2 Pa s) ready for yield_operator."""
    from snowmps.cases.periodic import bingham_poiseuille
    from snowmps.state import Kind
    from snowmps.stages.rheology import effective_viscosity
    from snowmps.timestep import Workspace

    case = bingham_poiseuille(dim=2, spacing=0.005, **options)
    m, s = case.model, case.state
    work = Workspace(m)
    work.prepare(s)
    moving = s.kind == Kind.MOVING
    return case, m, s, work, moving, effective_viscosity


def test_the_lagged_term_stays_bounded_in_a_rotation():
    # rigid rotation: sqrt(2 D:D) ~ 0 keeps eta_y at m tau0, but the lagged term's stress is
    # taken at |grad u| and stays below tau0 (it was 1e5 Pa at omega = 1/s with sqrt(2 D:D))
    from snowmps.stages.viscous import yield_operator

    case, m, s, work, moving, effective_viscosity = _channel_state()
    nb = work.neighbors
    centre = s.position[moving].mean(axis=0)
    omega = 1.0
    r = s.position - centre
    s.velocity[:] = 0.0
    s.velocity[moving, 0] = -omega * r[moving, 2]
    s.velocity[moving, 2] = omega * r[moving, 0]
    gap = wall_gap(s.position, nb.indptr, nb.indices, moving, s.wall_depth, work.period)
    gdot, eta = effective_viscosity(s, m, nb, moving, gap, work.period)
    k, k0, c = yield_operator(s, m, work, nb, moving, eta, gap)
    g, known, rows = gradient_matrices(s.position, s.velocity, *nb.within(m.re_shear_rate),
                                       moving, re=m.re_shear_rate,
                                       n0=m.lattice_shear_rate.n0, dim=2,
                                       wall_depth=s.wall_depth, gap=gap,
                                       beta_max=m.viscous.wall_mirror_beta_max, period=work.period)
    column_sums = sum(np.abs(gb.T @ np.ones(len(rows))) for gb in g)
    tau0 = case.parameters["yield_stress"]
    assert np.abs(eta[moving]).max() > 1000.0  # eta_y at the start of the step is m tau0
    assert np.all(np.abs(c).max(axis=1) * m.material.density <= tau0 * column_sums + 1e-9)


def test_the_pairs_and_the_particle_stress_share_eta_prime():
    from snowmps.stages.viscous import pair_viscosity

    case, m, s, work, moving, _ = _channel_state(yield_pair_fraction=0.2)
    eta0 = m.dynamic_viscosity
    eta = np.where(moving, np.linspace(eta0, 5000.0, s.size), 0.0)
    pairs = pair_viscosity(m, eta, moving)
    particle = (1.0 - m.viscous.yield_pair_fraction) * np.maximum(eta - eta0, 0.0)
    assert np.allclose((pairs + particle)[moving], eta[moving], rtol=1e-14)
    assert np.all(pairs[~moving] == 0.0)


def test_near_free_surface_marks_the_surface_and_its_stencil():
    pos, moving, depth, nb, gap = _slab(layers=6)
    top = moving & np.isclose(pos[:, 2], 5.5 * L0)
    near = near_free_surface(pos, nb.indptr, nb.indices, moving, top, 2.1 * L0, as_period(None))
    z = pos[:, 2]
    assert np.all(near[top])
    assert np.all(near[moving & (z > 3.4 * L0)])  # within 2.1 l0 of the top layer
    assert not near[moving & (z < 3.4 * L0)].any()
    assert not near[~moving].any()


def test_weighted_gram_does_not_depend_on_the_block_count(monkeypatch):
    import snowmps.physics.stress as stress

    pos, moving, depth, nb, gap = _slab(layers=5, jitter=0.2, seed=7)
    vel = np.zeros_like(pos)
    re = 2.1 * L0
    g, known, rows = gradient_matrices(pos, vel, nb.indptr, nb.indices, moving, re=re,
                                       n0=lattice_constants(L0, re, 2).n0, dim=2,
                                       wall_depth=depth, gap=gap, beta_max=6.0)
    w = np.linspace(0.5, 2.0, len(rows))
    mats = []
    for blocks in (1, 3, 64):
        monkeypatch.setattr(stress, "_blocks", lambda m, b=blocks: min(b, m))
        mats.append(stress_operator(g, known, w, vel[rows], rho=1.0)[0].toarray())
    assert np.array_equal(mats[0], mats[1]) and np.array_equal(mats[0], mats[2])
