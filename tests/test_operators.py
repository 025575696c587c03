"""Operators of Eqs. 3-7 against analytic fields on a lattice and against brute force."""

import numpy as np
import pytest

from snowmps.geometry import lattice_block
from snowmps.neighbors import build_neighbor_csr
from snowmps.operators import (absent, as_period, as_volume, corrected_gradient, divergence,
                               gradient, laplacian, lattice_constants, number_density, weight)

OPEN, UNIT = as_period(None), as_volume(None)  # nothing periodic, every volume 1


def _brute_pairs(pos, re):
    """Every pair at once: r_ij = r_j - r_i, |r_ij|^2 (inf on the diagonal) and w_ij (Eq. 3)."""
    rij = pos[None, :, :] - pos[:, None, :]
    d2 = (rij**2).sum(-1)
    np.fill_diagonal(d2, np.inf)
    d = np.sqrt(d2)
    return rij, d2, np.where(d < re, re / d - 1.0, 0.0)


def brute_number_density(pos, re):
    return _brute_pairs(pos, re)[2].sum(axis=1)


def brute_gradient(pos, phi, re, n0, dim):
    rij, d2, w = _brute_pairs(pos, re)
    f = (phi[None, :] - phi[:, None]) * w / d2
    return dim / n0 * (f[..., None] * rij).sum(axis=1)


def brute_laplacian(pos, phi, re, n0, lam, dim):
    w = _brute_pairs(pos, re)[2]
    return 2.0 * dim / (lam * n0) * ((phi[None, :] - phi[:, None]) * w).sum(axis=1)


def brute_divergence(pos, u, re, n0, dim):
    rij, d2, w = _brute_pairs(pos, re)
    du = ((u[None, :, :] - u[:, None, :]) * rij).sum(-1)
    return dim / n0 * (du * w / d2).sum(axis=1)


def test_weight_eq3():
    assert weight(0.5, 1.0) == pytest.approx(1.0)
    assert weight(1.0, 1.0) == 0.0
    assert weight(2.0, 1.0) == 0.0


@pytest.mark.parametrize("dim, radius, n0, count", [
    # hand-computed: 2D r_e = 2.1 l0 -> 4 at 1, 4 at sqrt2, 4 at 2
    (2, 2.1, 4 * 1.1 + 4 * (2.1 / np.sqrt(2) - 1) + 4 * 0.05, 12),
    # 3D r_e = 2.1 l0 -> 6 at 1, 12 at sqrt2, 8 at sqrt3, 6 at 2
    (3, 2.1, 6 * 1.1 + 12 * (2.1 / np.sqrt(2) - 1) + 8 * (2.1 / np.sqrt(3) - 1) + 6 * 0.05, 32),
])
def test_lattice_constants(dim, radius, n0, count):
    c = lattice_constants(0.01, radius * 0.01, dim)
    assert c.n0 == pytest.approx(n0, rel=1e-12)
    assert c.count == count
    # lambda (Eq. 6) is a weighted mean of r^2: between l0^2 and r_e^2
    assert 0.01**2 < c.lam < (radius * 0.01) ** 2


def _lattice(dim, n=11, l0=0.1):
    pos = lattice_block([0, 0, 0], [n * l0] * 3, l0, dim)
    centre = pos.mean(axis=0)
    inner = np.linalg.norm(pos - centre, axis=1) < (n / 2 - 3.5) * l0
    return pos, inner, l0


@pytest.mark.parametrize("dim", [2, 3])
def test_gradient_of_linear_field_is_exact_in_the_interior(dim):
    pos, inner, l0 = _lattice(dim)
    re = 2.1 * l0
    n0 = lattice_constants(l0, re, dim).n0
    a = np.array([1.5, -0.7 if dim == 3 else 0.0, 2.5])
    phi = pos @ a + 3.0
    ip, ix = build_neighbor_csr(pos, re)
    everyone = np.ones(len(pos), bool)
    g = gradient(pos, phi, ip, ix, everyone, everyone, re, n0, dim)
    np.testing.assert_allclose(g[inner], np.broadcast_to(a, g[inner].shape), atol=1e-10)


@pytest.mark.parametrize("dim, radius", [(2, 3.1), (3, 3.1), (2, 2.1)])
def test_laplacian_of_quadratic_field_is_exact_in_the_interior(dim, radius):
    pos, inner, l0 = _lattice(dim, n=13)
    re = radius * l0
    c = lattice_constants(l0, re, dim)
    phi = (pos**2).sum(axis=1) + 0.3 * pos[:, 0] * pos[:, 2]
    exact = 2.0 * dim  # lap(|r|^2) = 2d; the mixed term is harmonic
    ip, ix = build_neighbor_csr(pos, re)
    everyone = np.ones(len(pos), bool)
    lap = laplacian(pos, phi[:, None], ip, ix, everyone, everyone, re, c.n0, c.lam, dim, OPEN,
                    UNIT)[:, 0]
    np.testing.assert_allclose(lap[inner], exact, rtol=1e-10)


def test_divergence_of_linear_velocity_field():
    pos, inner, l0 = _lattice(3)
    re = 2.1 * l0
    n0 = lattice_constants(l0, re, 3).n0
    u = np.column_stack([2.0 * pos[:, 0], -0.5 * pos[:, 1], 0.25 * pos[:, 2] + pos[:, 0]])
    ip, ix = build_neighbor_csr(pos, re)
    everyone = np.ones(len(pos), bool)
    div = divergence(pos, u, ip, ix, everyone, everyone, re, n0, 3, OPEN, UNIT)
    np.testing.assert_allclose(div[inner], 1.75, rtol=1e-10)


@pytest.mark.parametrize("dim", [2, 3])
def test_operators_match_brute_force_on_disordered_particles(dim, rng):
    pos, _, l0 = _lattice(dim, n=7)
    pos = pos + rng.normal(scale=0.15 * l0, size=pos.shape) * ([1, 1, 1] if dim == 3 else [1, 0, 1])
    re = 2.1 * l0
    n0 = lattice_constants(l0, re, dim).n0
    phi = rng.normal(size=len(pos))
    ip, ix = build_neighbor_csr(pos, re)
    everyone = np.ones(len(pos), bool)
    nd, _ = number_density(pos, ip, ix, everyone, everyone, re, OPEN, UNIT)
    np.testing.assert_allclose(nd, brute_number_density(pos, re), rtol=1e-12)
    g = gradient(pos, phi, ip, ix, everyone, everyone, re, n0, dim)
    np.testing.assert_allclose(g, brute_gradient(pos, phi, re, n0, dim), rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("dim", [2, 3])
def test_laplacian_and_divergence_match_brute_force_on_disordered_particles(dim, rng):
    """Eq. 5 and the divergence on a jittered lattice, with the separate Laplacian radius, and
    with some particles left out as rows or as contributors (walls that take no part)."""
    pos, _, l0 = _lattice(dim, n=7)
    pos = pos + rng.normal(scale=0.15 * l0, size=pos.shape) * ([1, 1, 1] if dim == 3 else [1, 0, 1])
    re_lap = 3.1 * l0
    c = lattice_constants(l0, re_lap, dim)
    phi = rng.normal(size=len(pos))
    u = rng.normal(size=(len(pos), 3)) * ([1, 1, 1] if dim == 3 else [1, 0, 1])
    ip, ix = build_neighbor_csr(pos, re_lap)
    everyone = np.ones(len(pos), bool)
    lap = laplacian(pos, phi[:, None], ip, ix, everyone, everyone, re_lap, c.n0, c.lam, dim, OPEN,
                    UNIT)[:, 0]
    np.testing.assert_allclose(lap, brute_laplacian(pos, phi, re_lap, c.n0, c.lam, dim),
                               rtol=1e-10, atol=1e-10)
    re = 2.1 * l0
    n0 = lattice_constants(l0, re, dim).n0
    div = divergence(pos, u, ip, ix, everyone, everyone, re, n0, dim, OPEN, UNIT)
    np.testing.assert_allclose(div, brute_divergence(pos, u, re, n0, dim), rtol=1e-10, atol=1e-10)
    # a particle that does not contribute is absent from its neighbours' sums; a row that is
    # off is zero
    contributes = rng.random(len(pos)) > 0.3
    rows = rng.random(len(pos)) > 0.5
    lap = laplacian(pos, phi[:, None], ip, ix, rows, contributes, re_lap, c.n0, c.lam, dim, OPEN,
                    UNIT)[:, 0]
    kept = np.flatnonzero(contributes)
    sub = np.full(len(pos), np.nan)
    for i in np.flatnonzero(rows):  # brute force over the row and the contributors
        idx = np.concatenate([[i], kept[kept != i]])
        sub[i] = brute_laplacian(pos[idx], phi[idx], re_lap, c.n0, c.lam, dim)[0]
    np.testing.assert_allclose(lap[rows], sub[rows], rtol=1e-10, atol=1e-10)
    assert np.all(lap[~rows] == 0.0)


def _periodic_lattice(dim, nx=20, nz=12, l0=0.1, ny=8):
    """Lattice filling [0, nx l0) in x (periodic), [0, nz l0) in z (and y in 3D)."""
    hi = [nx * l0, ny * l0, nz * l0]
    pos = lattice_block([0, 0, 0], hi, l0, dim)
    period = np.array([nx * l0, 0.0, 0.0])
    return pos, period, l0


@pytest.mark.parametrize("dim", [2, 3])
def test_number_density_on_a_periodic_lattice_is_n0_everywhere(dim):
    pos, period, l0 = _periodic_lattice(dim)
    re = 2.1 * l0
    c = lattice_constants(l0, re, dim)
    everyone = np.ones(len(pos), bool)
    # periodic in x only: every particle at least r_e from the z (and y) faces, ends in x
    # included, has the full lattice neighbourhood
    ip, ix = build_neighbor_csr(pos, re, period=period)
    nd, count = number_density(pos, ip, ix, everyone, everyone, re, as_period(period), UNIT)
    hi = pos.max(axis=0) + 0.5 * l0
    away = (pos[:, 2] > re) & (pos[:, 2] < hi[2] - re)
    if dim == 3:
        away &= (pos[:, 1] > re) & (pos[:, 1] < hi[1] - re)
    x_end = (pos[:, 0] < re) | (pos[:, 0] > period[0] - re)
    assert (away & x_end).sum() > 0
    np.testing.assert_allclose(nd[away], c.n0, rtol=0, atol=1e-12 * c.n0)
    assert (count[away] == c.count).all()
    # without the period the ends lose neighbours
    ip0, ix0 = build_neighbor_csr(pos, re)
    nd0, _ = number_density(pos, ip0, ix0, everyone, everyone, re, OPEN, UNIT)
    assert (nd0[away & x_end] < c.n0 - 0.01).all()
    # periodic on every axis: literally every particle
    full = hi.copy()
    if dim == 2:
        full[1] = 0.0
    ip, ix = build_neighbor_csr(pos, re, period=full)
    nd, _ = number_density(pos, ip, ix, everyone, everyone, re, full, UNIT)
    np.testing.assert_allclose(nd, c.n0, rtol=0, atol=1e-12 * c.n0)


@pytest.mark.parametrize("dim", [2, 3])
def test_gradient_of_periodic_field_is_as_accurate_at_the_ends(dim):
    pos, period, l0 = _periodic_lattice(dim)
    length = period[0]
    re = 2.1 * l0
    n0 = lattice_constants(l0, re, dim).n0
    k = 2 * np.pi / length
    phi = np.sin(k * pos[:, 0])
    exact = k * np.cos(k * pos[:, 0])
    ip, ix = build_neighbor_csr(pos, re, period=period)
    everyone = np.ones(len(pos), bool)
    g = gradient(pos, phi, ip, ix, everyone, everyone, re, n0, dim, period)
    hi = pos.max(axis=0) + 0.5 * l0
    away = (pos[:, 2] > re) & (pos[:, 2] < hi[2] - re)
    if dim == 3:
        away &= (pos[:, 1] > re) & (pos[:, 1] < hi[1] - re)
    x_end = (pos[:, 0] < re) | (pos[:, 0] > length - re)
    middle = abs(pos[:, 0] - length / 2) < re
    err = abs(g[:, 0] - exact)
    # on a uniform periodic lattice the MPS gradient of sin(kx) is C k cos(kx) exactly, with
    # the same C everywhere: the ends are exactly as accurate as the middle
    steep = away & (abs(exact) > 0.5 * k)
    ratio = np.median(g[steep, 0] / exact[steep])
    np.testing.assert_allclose(g[away, 0], ratio * exact[away], atol=1e-10 * k)
    assert abs(ratio - 1) < 0.05  # 20 particles per wavelength
    assert err[away & x_end].max() <= err[away & middle].max() * (1 + 1e-9) + 1e-12
    np.testing.assert_allclose(g[away, 1:], 0.0, atol=1e-10 * k)


@pytest.mark.parametrize("dim", [2, 3])
def test_laplacian_of_quadratic_in_z_is_exact_at_the_periodic_ends(dim):
    pos, period, l0 = _periodic_lattice(dim, nz=14)
    re = 3.1 * l0
    c = lattice_constants(l0, re, dim)
    phi = (pos[:, 2] ** 2 + 0.4 * pos[:, 2])[:, None]
    ip, ix = build_neighbor_csr(pos, re, period=period)
    everyone = np.ones(len(pos), bool)
    lap = laplacian(pos, phi, ip, ix, everyone, everyone, re, c.n0, c.lam, dim, as_period(period),
                    UNIT)[:, 0]
    hi = pos.max(axis=0) + 0.5 * l0
    away = (pos[:, 2] > re) & (pos[:, 2] < hi[2] - re)
    if dim == 3:
        away &= (pos[:, 1] > re) & (pos[:, 1] < hi[1] - re)
    x_end = (pos[:, 0] < re) | (pos[:, 0] > period[0] - re)
    assert (away & x_end).sum() > 0
    # lap(z^2 + 0.4 z) = 2, exact on the lattice, at the ends as in the middle
    np.testing.assert_allclose(lap[away], 2.0, rtol=1e-10)
    # and the divergence of u = (0, 0, z) is 1 at the ends as in the middle
    u = np.column_stack([np.zeros(len(pos)), np.zeros(len(pos)), pos[:, 2]])
    ld = lattice_constants(l0, 2.1 * l0, dim)
    ip, ix = build_neighbor_csr(pos, 2.1 * l0, period=period)
    div = divergence(pos, u, ip, ix, everyone, everyone, 2.1 * l0, ld.n0, dim, as_period(period),
                     UNIT)
    away_d = (pos[:, 2] > 2.1 * l0) & (pos[:, 2] < hi[2] - 2.1 * l0)
    if dim == 3:
        away_d &= (pos[:, 1] > 2.1 * l0) & (pos[:, 1] < hi[1] - 2.1 * l0)
    np.testing.assert_allclose(div[away_d], 1.0, rtol=1e-10)


def _corrected(dim, pos, phi, flags, re, l0):
    n0 = lattice_constants(l0, re, dim).n0
    ip, ix = build_neighbor_csr(pos, re)
    everyone = np.ones(len(pos), bool)
    return corrected_gradient(pos, phi, ip, ix, everyone, flags, everyone, re, n0, dim, OPEN, UNIT,
                              phi, 0.05, absent(None, 3), absent(None, 6))


@pytest.mark.parametrize("dim", [2, 3])
def test_corrected_gradient_is_exact_for_a_linear_field_everywhere(dim, rng):
    """The gradient correction makes Eq. 4 exact for linear fields in truncated
    neighbourhoods too (the block's faces and corners), and on disordered particles."""
    pos, inner, l0 = _lattice(dim)
    pos = pos + rng.uniform(-0.1, 0.1, pos.shape) * l0 * np.array([1, dim == 3, 1])
    re = 2.1 * l0
    a = np.array([1.5, -0.7 if dim == 3 else 0.0, 2.5])
    phi = pos @ a + 3.0
    everyone = np.ones(len(pos), bool)
    g = _corrected(dim, pos, phi, everyone, re, l0)
    np.testing.assert_allclose(g, np.broadcast_to(a, g.shape), atol=1e-9)
    # and plain Eq. 4 is not exact there: at the faces it misses a large part
    n0 = lattice_constants(l0, re, dim).n0
    ip, ix = build_neighbor_csr(pos, re)
    plain = gradient(pos, phi, ip, ix, everyone, everyone, re, n0, dim)
    assert np.abs(plain[~inner] - a).max() > 0.3 * np.abs(a).max()


@pytest.mark.parametrize("dim", [2, 3])
def test_corrected_gradient_is_eq4_where_not_flagged_and_on_a_full_lattice(dim):
    pos, inner, l0 = _lattice(dim)
    re = 2.1 * l0
    n0 = lattice_constants(l0, re, dim).n0
    phi = np.sin(pos[:, 0] / (3 * l0)) + pos[:, 2] ** 2 / l0
    ip, ix = build_neighbor_csr(pos, re)
    everyone = np.ones(len(pos), bool)
    plain = gradient(pos, phi, ip, ix, everyone, everyone, re, n0, dim)
    np.testing.assert_array_equal(_corrected(dim, pos, phi, ~everyone, re, l0), plain)
    full = _corrected(dim, pos, phi, everyone, re, l0)
    # on the full lattice the moment matrix is (n0/d) I: the correction is Eq. 4 itself
    np.testing.assert_allclose(full[inner], plain[inner], rtol=1e-12, atol=1e-9)


def test_eq4_holds_a_surface_particle_by_half_its_weight_and_pushes_it_off_sideways():
    """Top row of a still square lattice, r_e = 2.1 l0, p = rho g depth with p = 0 at the top
    row: Eq. 4 gives half of rho g there, and a particle shifted sideways by 0.05 l0 is pushed
    further along its shift; the corrected gradient gives rho g straight down."""
    l0 = 0.01
    pos = lattice_block([0, 0, 0], [12 * l0, 0, 8 * l0], l0, 2)
    re = 2.1 * l0
    top = np.isclose(pos[:, 2], pos[:, 2].max())
    probe = int(np.flatnonzero(top & np.isclose(pos[:, 0], 6.5 * l0))[0])
    pos[probe, 0] += 0.05 * l0
    rho_g = 9810.0
    p = rho_g * (pos[:, 2].max() - pos[:, 2])
    p[top] = 0.0
    n0 = lattice_constants(l0, re, 2).n0
    ip, ix = build_neighbor_csr(pos, re)
    everyone = np.ones(len(pos), bool)
    plain = gradient(pos, p, ip, ix, everyone, everyone, re, n0, 2)[probe]
    fixed = _corrected(2, pos, p, top, re, l0)[probe]
    assert -plain[2] / rho_g == pytest.approx(0.5, abs=0.06)
    assert -plain[0] / rho_g > 0.004  # the force -grad p points along the shift (+x)
    np.testing.assert_allclose(fixed, [0.0, 0.0, -rho_g], atol=1e-6 * rho_g)


def test_smallest_eigenvalue_in_closed_form_matches_lapack(rng):
    from snowmps.operators import smallest_eigenvalue_sym3
    for _ in range(200):
        a = rng.normal(size=(3, 3))
        m = a @ a.T * rng.uniform(0.01, 100) + np.diag(rng.uniform(0, 1, 3))
        got = smallest_eigenvalue_sym3(m[0, 0], m[0, 1], m[0, 2], m[1, 1], m[1, 2], m[2, 2])
        assert got == pytest.approx(np.linalg.eigvalsh(m)[0], abs=1e-9 * np.trace(m))
    assert smallest_eigenvalue_sym3(2.0, 0.0, 0.0, 2.0, 0.0, 2.0) == 2.0
