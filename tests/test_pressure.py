"""PPE assembly (Eq. 18 with Eq. 5) and the linear solvers."""

import numpy as np
import pytest
import scipy.sparse.linalg as spla

from snowmps.cases.tanks import hydrostatic
from snowmps.neighbors import build_neighbor_csr
from snowmps.operators import as_period, as_volume, number_density
from snowmps.physics.pressure import assemble_ppe
from snowmps.physics.surface import detect_free_surface
from snowmps.solvers.linear import PressureSolver
from snowmps.state import Kind

OPEN, UNIT = as_period(None), as_volume(None)  # nothing periodic, every volume 1


def _inputs(case, source_value=-1e5):
    """Neighbours, number density, free surface and a uniform source for a case's PPE."""
    m, s = case.model, case.state
    ip, ix = build_neighbor_csr(s.position, m.re_laplacian, s.kind != Kind.DUMMY_WALL)
    has_p = s.kind != Kind.DUMMY_WALL
    nd, cnt = number_density(s.position, ip, ix, has_p, np.ones(s.size, bool), m.re_density,
                             OPEN, UNIT)
    ld = m.lattice_density
    surf = detect_free_surface(nd, cnt, has_p, ld.n0, ld.count, 0.97, 0.85)
    src = np.where(has_p, source_value, 0.0)
    return ip, ix, has_p, nd, surf, src


def _system(case, source_value=-1e5):
    m, s = case.model, case.state
    ip, ix, has_p, nd, surf, src = _inputs(case, source_value)
    ll = m.lattice_laplacian
    return assemble_ppe(s.position, ip, ix, has_p, surf, nd, src, re_lap=m.re_laplacian,
                        n0_lap=ll.n0, lam=ll.lam, dim=m.dim), surf


def test_matrix_is_symmetric_and_diagonally_dominant():
    (a, b, rows, dirichlet), surf = _system(hydrostatic(dim=2, spacing=0.05))
    assert abs(a - a.T).max() < 1e-12
    diag = a.diagonal()
    off = np.asarray(abs(a).sum(axis=1)).ravel() - diag
    assert (diag >= off - 1e-12).all()
    # the top fluid layer and the walls above the water are Dirichlet, the interior is not
    assert dirichlet[rows].sum() == surf.sum() > 0
    assert np.all(b[dirichlet[rows]] == 0)


def test_sealed_cluster_is_pinned_once():
    """A fluid region without any free surface (a closed box filled to the lid) is solvable."""
    from snowmps.geometry import lattice_block, tank_walls
    from snowmps.state import ParticleState

    case = hydrostatic(dim=2, spacing=0.05)
    l0 = 0.05
    fluid = lattice_block([0, 0, 0], [0.5, 0.5, 0.5], l0, 2)
    walls, kinds = tank_walls([0, 0, 0], [0.5, 0.5, 0.5], l0, 2, 4, 2, open_top=False)
    s = ParticleState.from_positions(np.vstack([fluid, walls]),
                                     np.concatenate([np.zeros(len(fluid), np.int8), kinds]))
    case.state = s
    (a, b, rows, dirichlet), surf = _system(case)
    # with the lid there is no free surface at all among the fluid and inner walls...
    assert not surf[s.kind == Kind.MOVING].any()
    # ...and one pin makes the matrix non-singular
    added = dirichlet.sum() - surf.sum()
    assert added == 1
    x = spla.spsolve(a.tocsc(), b)
    assert np.isfinite(x).all()


@pytest.mark.parametrize("method", ["amg-cg", "pyamg-cg", "jacobi-cg"])
def test_solvers_match_direct_solution(method):
    (a, b, rows, _), _ = _system(hydrostatic(dim=2, spacing=0.025))
    exact = spla.spsolve(a.tocsc(), b)
    solver = PressureSolver(method, rtol=1e-10)
    x, info = solver.solve(a, b, np.zeros_like(b))
    assert info.converged
    np.testing.assert_allclose(x, exact, rtol=1e-7, atol=1e-7 * abs(exact).max())
    # warm start from the solution: (almost) no work
    x2, info2 = solver.solve(a, b, exact)
    assert info2.iterations <= 1


@pytest.mark.parametrize("method", ["jacobi-cg", "amg-cg"])
def test_solve_columns_gives_each_column_the_bits_of_its_own_solve(method):
    """The viscous step's components in one solve (jacobi_cg_columns): every column has the
    iterations and the bits of solving the columns one after another with one solver (as the
    step did before), a zero right-hand side included."""
    (a, b, rows, _), _ = _system(hydrostatic(dim=2, spacing=0.025))
    rhs = np.column_stack([b, 1e-3 * b[::-1], np.zeros_like(b)])
    x0 = np.column_stack([np.zeros_like(b), 0.5 * b, b])
    # each solver its own copy: pyamg keeps a spectral-radius estimate on the matrix object
    x, total = PressureSolver(method, rtol=1e-9).solve_columns(a.copy(), rhs, x0)
    iterations, alone, a = 0, PressureSolver(method, rtol=1e-9), a.copy()
    for j in range(3):
        xj, info = alone.solve(a, rhs[:, j], x0[:, j])
        iterations += info.iterations
        np.testing.assert_array_equal(x[:, j], xj)
    assert total.converged and total.iterations == iterations > 0
    assert not x[:, 2].any()


def test_spare_rows_leave_the_pressure_carrying_system_unchanged():
    """Rows for particles outside has_pressure are decoupled p = 0 rows that no other row sees:
    the solution on the pressure-carrying particles is the one without them."""
    case = hydrostatic(dim=2, spacing=0.05)
    m, s = case.model, case.state
    ip, ix, has_p, nd, surf, src = _inputs(case)
    ll = m.lattice_laplacian
    inner = np.flatnonzero(s.kind == Kind.INNER_WALL)
    active = has_p.copy()
    active[inner[::3]] = False  # a third of the inner walls out of the system...
    spare = active | (s.kind == Kind.INNER_WALL)  # ...but kept as spare rows
    kw = dict(re_lap=m.re_laplacian, n0_lap=ll.n0, lam=ll.lam, dim=m.dim)
    a0, b0, rows0, d0 = assemble_ppe(s.position, ip, ix, active, surf, nd, src, **kw)
    a1, b1, rows1, d1 = assemble_ppe(s.position, ip, ix, active, surf, nd, src, rows_mask=spare,
                                     **kw)
    assert len(rows1) == spare.sum() > len(rows0)
    assert np.array_equal(d0, d1)  # spare rows are not reported as free surface
    p0, p1 = np.zeros(s.size), np.zeros(s.size)
    p0[rows0] = spla.spsolve(a0.tocsc(), b0)
    p1[rows1] = spla.spsolve(a1.tocsc(), b1)
    np.testing.assert_allclose(p1, p0, rtol=1e-12, atol=1e-12 * abs(p0).max())
    assert abs(p0).max() > 0
    is_spare = ~active[rows1]
    assert np.all(b1[is_spare] == 0)
    assert np.all(np.diff(a1.indptr)[is_spare] == 1)  # diagonal only: decoupled
    assert abs(a1 - a1.T).max() < 1e-12


def test_known_surface_pressures_are_moved_to_the_right_hand_side():
    """``dirichlet_value`` (the `half-layer` surface pressure): the Dirichlet rows take the
    given values and every other row satisfies its Eq. 5 row with those neighbours' values
    (brute force), while the matrix is the one of p = 0 (still symmetric)."""
    case = hydrostatic(dim=2, spacing=0.05)
    m, s = case.model, case.state
    ip, ix, has_p, nd, surf, src = _inputs(case)
    ll = m.lattice_laplacian
    kw = dict(re_lap=m.re_laplacian, n0_lap=ll.n0, lam=ll.lam, dim=2)
    value = np.where(surf & has_p, 50.0 + 10.0 * s.position[:, 0], 0.0)
    a0, b0, rows, dirichlet = assemble_ppe(s.position, ip, ix, has_p, surf, nd, src, **kw)
    a, b, rows1, dirichlet1 = assemble_ppe(s.position, ip, ix, has_p, surf, nd, src, **kw,
                                           dirichlet_value=value)
    assert (a != a0).nnz == 0 and np.array_equal(rows, rows1)
    p = np.zeros(s.size)
    p[rows] = spla.spsolve(a.tocsc(), b)
    d_rows = dirichlet[rows]
    np.testing.assert_allclose(p[rows][d_rows], value[rows][d_rows], rtol=1e-12)
    re = m.re_laplacian
    checked = 0
    for r, i in enumerate(rows):
        if d_rows[r]:
            continue
        js = ix[ip[i]:ip[i + 1]]
        js = js[has_p[js]]
        dist = np.linalg.norm(s.position[js] - s.position[i], axis=1)
        w = np.where(dist < re, re / np.maximum(dist, 1e-300) - 1.0, 0.0)
        assert np.sum(w * (p[i] - p[js])) == pytest.approx(b0[r], rel=1e-9, abs=1e-6)
        checked += 1
    assert checked > 50 and (value[rows][d_rows] > 0).sum() > 5


def test_pressure_scheme_options_name_the_field_and_reach_the_model():
    from snowmps.model import MPSModel
    from snowmps.scenario.build import build_model
    from snowmps.scenario.load import load_scenario
    from snowmps.scenario.schema import Numerics

    with pytest.raises(ValueError, match="surface_pressure must be one of 'zero', 'half-layer'"):
        MPSModel(dim=2, spacing=0.01, surface_pressure="ghost")
    with pytest.raises(ValueError, match="pressure_gradient must be one of"):
        MPSModel(dim=2, spacing=0.01, pressure_gradient="ghost")
    with pytest.raises(Exception, match="surface_pressure"):
        Numerics(surface_pressure="ghost")
    # the tank cases and the water scenario files use the water scheme, snow the plain one
    tank = hydrostatic(dim=2, spacing=0.05).model
    assert (tank.pressure.surface_pressure, tank.pressure.pressure_gradient) == (
        "half-layer", "corrected")
    water = build_model(load_scenario("water-hydrostatic"))
    snow = build_model(load_scenario("lab-slope-only"))
    assert (water.pressure.pressure_gradient, water.pressure.surface_pressure) == (
        "corrected", "half-layer")
    assert (snow.pressure.pressure_gradient, snow.pressure.surface_pressure) == (
        "plain", "zero")
    # the source term, its relaxation and beta reach the model from a scenario's [numerics]
    sc = load_scenario("lab-slope-only")
    p = snow.pressure
    assert (p.source_term, p.source_relaxation, p.surface_beta) == ("tanaka-masunaga", 0.01, 0.97)
    numerics = sc.numerics.model_copy(update=dict(source_term="koshizuka-oka", surface_beta=0.95))
    ko = build_model(sc.model_copy(update=dict(numerics=numerics)))
    p = ko.pressure
    assert (p.source_term, p.source_relaxation, p.surface_beta) == ("koshizuka-oka", 0.2, 0.95)
    with pytest.raises(Exception, match="source_relaxation"):
        Numerics(source_relaxation=1.5)


@pytest.mark.parametrize("dim", [2, 3])
def test_free_surface_eq19_flags_exactly_the_outer_layer_of_a_block(dim):
    """Eq. 19 with beta = 0.97 and the neighbour-count guard (0.85) on a free lattice block:
    the outer layer is short of about a third of its neighbours, the next one of a single
    weight of 0.05 (n = 0.99 n0), so exactly the outer layer is surface."""
    from snowmps.geometry import lattice_block
    from snowmps.operators import lattice_constants

    l0, n = 0.1, 9
    pos = lattice_block([0, 0, 0], [n * l0] * 3, l0, dim)
    re = 2.1 * l0
    ip, ix = build_neighbor_csr(pos, re)
    everyone = np.ones(len(pos), bool)
    nd, cnt = number_density(pos, ip, ix, everyone, everyone, re, OPEN, UNIT)
    lc = lattice_constants(l0, re, dim)
    surf = detect_free_surface(nd, cnt, everyone, lc.n0, lc.count, 0.97, 0.85)
    k = np.rint(pos / l0 - 0.5).astype(int)  # lattice index per axis
    axes = [0, 1, 2] if dim == 3 else [0, 2]
    outer = np.any((k[:, axes] == 0) | (k[:, axes] == n - 1), axis=1)
    np.testing.assert_array_equal(surf, outer)
    # a particle whose density is low but whose neighbours are all there (an interior particle
    # in a stretched patch) is kept inside by the count guard; without the guard it is surface
    nd_low = nd.copy()
    centre = np.flatnonzero(np.all(k[:, axes] == n // 2, axis=1))[0]
    nd_low[centre] = 0.9 * lc.n0
    assert not detect_free_surface(nd_low, cnt, everyone, lc.n0, lc.count, 0.97, 0.85)[centre]
    assert detect_free_surface(nd_low, cnt, everyone, lc.n0, lc.count, 0.97, 1.0)[centre]


def test_source_terms_match_their_formulas():
    """Eq. 18's relaxed source (koshizuka-oka) on a compressed lattice, and the mixed source
    of Tanaka & Masunaga (2010) with a velocity field of known divergence."""
    from snowmps.geometry import lattice_block
    from snowmps.operators import lattice_constants
    from snowmps.physics.pressure import source_term

    l0, n, dim = 0.1, 9, 3
    pos = 0.99 * lattice_block([0, 0, 0], [n * l0] * 3, l0, dim)  # compressed by 1 % per axis
    re = 2.1 * l0
    ip, ix = build_neighbor_csr(pos, re)
    everyone = np.ones(len(pos), bool)
    nd, _ = number_density(pos, ip, ix, everyone, everyone, re, OPEN, UNIT)
    n0 = lattice_constants(l0, re, dim).n0
    rho, dt = 1000.0, 1e-3
    u = np.column_stack([0.3 * pos[:, 0], -0.1 * pos[:, 1], 0.5 * pos[:, 2]])  # div u = 0.7
    k = np.rint(pos / (0.99 * l0) - 0.5).astype(int)
    inner = np.all((k >= 3) & (k <= n - 4), axis=1)
    common = dict(position=pos, velocity=u, number_density=nd, indptr=ip, indices=ix,
                  rows=inner, all_particles=everyone, rho=rho, dt=dt, n0=n0, re=re, dim=dim)
    density_error = (nd - n0) / n0
    assert np.all(density_error[inner] > 0.02)  # compressed: the relaxed source pushes out
    s_ko = source_term("koshizuka-oka", relaxation=0.2, **common)
    np.testing.assert_allclose(s_ko[inner], -0.2 * rho / dt**2 * density_error[inner],
                               rtol=1e-12)
    assert np.all(s_ko[~inner] == 0.0)
    s_tm = source_term("tanaka-masunaga", relaxation=0.01, **common)
    # the MPS divergence of a linear field on the (uniformly compressed) lattice is exact up
    # to the factor n_i / n0 of its normalisation
    div = 0.7 * nd / n0
    np.testing.assert_allclose(s_tm[inner], rho / dt * div[inner]
                               - 0.01 * rho / dt**2 * density_error[inner], rtol=1e-10)
