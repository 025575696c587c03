"""Cell-linked list against brute force."""

import numpy as np
import pytest

from snowmps.neighbors import (NeighborList, brute_force_neighbors, build_neighbor_csr,
                               cell_order, counting_sort)
from snowmps.operators import as_volume


@pytest.mark.parametrize("dim", [2, 3])
def test_csr_matches_brute_force(dim, rng):
    n = 600
    pos = rng.uniform(0, 1, size=(n, 3))
    if dim == 2:
        pos[:, 1] = 0.0
    # particles exactly on cell boundaries and duplicates at the cutoff
    pos[:20] = np.round(pos[:20] * 10) / 10
    cutoff = 0.1
    ip, ix = build_neighbor_csr(pos, cutoff)
    ref = brute_force_neighbors(pos, cutoff)
    for i in range(n):
        row = ix[ip[i]:ip[i + 1]]
        assert len(set(row.tolist())) == len(row)
        assert set(row.tolist()) == ref[i]


def test_row_mask_leaves_rows_empty(rng):
    pos = rng.uniform(0, 1, size=(200, 3))
    mask = np.arange(200) % 3 != 0
    ip, ix = build_neighbor_csr(pos, 0.2, mask)
    counts = np.diff(ip)
    assert (counts[~mask] == 0).all()
    ref = brute_force_neighbors(pos, 0.2)
    assert all(set(ix[ip[i]:ip[i + 1]].tolist()) == ref[i] for i in np.flatnonzero(mask))


def test_counting_sort_is_stable_and_complete():
    cell = np.array([3, 1, 3, 0, 1, 3])
    start, order = counting_sort(cell, 4)
    assert start.tolist() == [0, 1, 3, 3, 6]
    assert order.tolist() == [3, 1, 4, 0, 2, 5]


def test_cell_order_is_a_permutation(rng):
    pos = rng.uniform(0, 1, size=(500, 3))
    order = cell_order(pos, 0.1)
    assert sorted(order.tolist()) == list(range(500))


def test_verlet_list_rebuild_criterion(rng):
    pos = rng.uniform(0, 1, size=(300, 3))
    nl = NeighborList.build(pos, radius=0.1, skin=0.02)
    moved = pos.copy()
    moved[5] += [0.009, 0, 0]
    assert not nl.needs_rebuild(moved)
    # every pair within the radius is still in the list while displacements < skin/2
    ref = brute_force_neighbors(moved, 0.1)
    for i in range(300):
        assert ref[i] <= set(nl.indices[nl.indptr[i]:nl.indptr[i + 1]].tolist())
    moved[7] += [0.011, 0, 0]
    assert nl.needs_rebuild(moved)


def test_single_pass_fill_with_capacity_matches_and_falls_back(rng):
    pos = rng.uniform(0, 1, size=(400, 3))
    ip, ix = build_neighbor_csr(pos, 0.15)
    counts = np.diff(ip)
    # exact capacities, generous ones, and too small ones (fallback) give the same list
    for capacity in (counts, counts + 7, np.maximum(counts - 3, 0)):
        ip2, ix2 = build_neighbor_csr(pos, 0.15, capacity=capacity)
        assert np.array_equal(ip, ip2) and np.array_equal(ix, ix2)
    moved = pos + rng.normal(scale=0.01, size=pos.shape)
    prev = NeighborList.build(pos, 0.15, 0.0)
    again = NeighborList.build(moved, 0.15, 0.0, previous=prev)
    ref = brute_force_neighbors(moved, 0.15)
    assert all(set(again.indices[again.indptr[i]:again.indptr[i + 1]].tolist()) == ref[i]
               for i in range(400))


def _periodic_cloud(rng, dim, n, period, lo):
    """Random particles in the periodic box, a few within 1 % of both ends of every periodic
    axis (and a few a hair outside, as between a position update and the wrap)."""
    extent = np.where(period > 0, period, 1.0)
    pos = lo + rng.uniform(0, 1, size=(n, 3)) * extent
    for k in np.flatnonzero(period > 0):
        pos[:25, k] = lo[k] + rng.uniform(0, 0.01, 25) * period[k]
        pos[25:50, k] = lo[k] + period[k] - rng.uniform(0, 0.01, 25) * period[k]
        pos[50:53, k] = lo[k] - 1e-9
        pos[53:56, k] = lo[k] + period[k] + 1e-9
    if dim == 2:
        pos[:, 1] = 0.0
    return pos


@pytest.mark.parametrize("dim, period", [
    (2, [1.0, 0.0, 0.0]),  # periodic in x
    (2, [1.0, 0.0, 0.8]),  # periodic in x and z
    (3, [1.0, 0.0, 0.0]),
    (3, [0.9, 0.7, 0.0]),  # x and y, the box y-length 7 cells of 0.1
    (3, [0.63, 0.7, 0.8]),  # fully periodic, x exactly 3 cells
])
def test_periodic_csr_matches_brute_force_minimum_image(dim, period, rng):
    period = np.array(period)
    lo = np.array([-0.3, 0.1, 0.25])
    pos = _periodic_cloud(rng, dim, 700, period, lo)
    cutoff = 0.21
    ip, ix = build_neighbor_csr(pos, cutoff, period=period, lo=lo)
    ref = brute_force_neighbors(pos, cutoff, period)
    wraps = 0
    for i in range(len(pos)):
        row = ix[ip[i]:ip[i + 1]].tolist()
        assert len(set(row)) == len(row)  # no pair found twice
        assert set(row) == ref[i]
        wraps += any(abs(pos[j] - pos[i]).max() > cutoff for j in row)
    assert wraps > 0  # the test does exercise pairs across the boundary
    # the single-pass fill with capacities gives the same list
    ip2, ix2 = build_neighbor_csr(pos, cutoff, capacity=np.diff(ip), period=period, lo=lo)
    assert np.array_equal(ip, ip2) and np.array_equal(ix, ix2)


def test_periodic_length_needs_three_cells(rng):
    pos = rng.uniform(0, 0.5, size=(50, 3))
    with pytest.raises(ValueError, match=r"at least 3 x \(largest radius \+ skin\)"):
        build_neighbor_csr(pos, 0.2, period=[0.59, 0.0, 0.0])
    with pytest.raises(ValueError, match="at least 3"):
        NeighborList.build(pos, radius=0.18, skin=0.02, period=[0.0, 0.0, 0.5])
    build_neighbor_csr(pos, 0.2, period=[0.61, 0.0, 0.0])  # 3 cells is enough


def test_periodic_cell_order_is_a_permutation(rng):
    period = np.array([1.0, 0.0, 0.0])
    pos = _periodic_cloud(rng, 3, 500, period, np.zeros(3))
    order = cell_order(pos, 0.1, period, np.zeros(3))
    assert sorted(order.tolist()) == list(range(500))


def test_verlet_criterion_uses_minimum_image(rng):
    period = np.array([1.0, 0.0, 0.0])
    pos = _periodic_cloud(rng, 2, 300, period, np.zeros(3))
    pos[0, 0] = 1.0 - 0.004
    nl = NeighborList.build(pos, radius=0.2, skin=0.02, period=period)
    moved = pos.copy()
    moved[0, 0] = 0.004  # wrapped across x = L: moved 0.008 < skin/2, not 0.992
    assert not nl.needs_rebuild(moved)
    ref = brute_force_neighbors(moved, 0.2, period)
    for i in range(300):
        assert ref[i] <= set(nl.indices[nl.indptr[i]:nl.indptr[i + 1]].tolist())
    moved[0, 0] = 0.012  # now 0.016 > skin/2
    assert nl.needs_rebuild(moved)
    # without the period the same wrap would count as a jump of almost L
    assert NeighborList.build(pos, radius=0.2, skin=0.02).needs_rebuild(
        np.where(np.arange(300)[:, None] == 0, [0.004, 0.0, pos[0, 2]], pos))


def test_near_list_holds_every_close_pair_in_the_full_lists_order(rng):
    """The near list (pairs within near_radius + skin, for the r_e kernels) is the full list
    filtered in order, so a kernel of radius r_e gets the same sums from either, bit for bit."""
    from snowmps.operators import number_density

    pos = rng.uniform(0, 1, size=(600, 3))
    period = [0.0, 1.0, 0.0]  # near pairs are minimum images too
    nl = NeighborList.build(pos, radius=0.15, skin=0.02, near_radius=0.1, period=period)
    close = brute_force_neighbors(pos, 0.12, period)
    for i in range(600):
        full = nl.indices[nl.indptr[i]:nl.indptr[i + 1]].tolist()
        near = nl.near_indices[nl.near_indptr[i]:nl.near_indptr[i + 1]].tolist()
        assert near == [j for j in full if j in set(near)]  # same order
        assert set(near) == close[i]
    moved = pos + rng.uniform(-0.0057, 0.0057, size=pos.shape)  # |d| < skin/2: still valid
    assert not nl.needs_rebuild(moved)
    rows = np.ones(600, dtype=np.bool_)
    per = np.array(period)
    unit = as_volume(None)
    n_full, c_full = number_density(moved, nl.indptr, nl.indices, rows, rows, 0.1, per, unit)
    n_near, c_near = number_density(moved, *nl.within(0.1), rows, rows, 0.1, per, unit)
    assert np.array_equal(n_full, n_near) and np.array_equal(c_full, c_near)
    assert nl.within(0.1)[1] is nl.near_indices
    assert nl.within(0.12)[1] is nl.indices  # beyond the near radius: the full list
    with pytest.raises(ValueError, match="beyond the neighbour list"):
        nl.within(0.16)


def test_near_list_single_pass_and_its_fallbacks_agree(rng):
    """Near capacities from the previous build (single pass), too small near capacities (the
    near list is filtered from the full one), too small full capacities (count, then fill):
    the same two lists every time."""
    pos = rng.uniform(0, 1, size=(500, 3))
    fresh = NeighborList.build(pos, radius=0.15, skin=0.02, near_radius=0.1)
    moved = pos + rng.uniform(-0.003, 0.003, size=pos.shape)
    ref = NeighborList.build(moved, radius=0.15, skin=0.02, near_radius=0.1)
    starved_near = NeighborList.build(pos, radius=0.15, skin=0.02, near_radius=0.1)
    starved_near.near_indptr = np.zeros_like(starved_near.near_indptr)  # capacities 8 < counts
    starved_full = NeighborList.build(pos, radius=0.15, skin=0.02, near_radius=0.1)
    starved_full.indptr = np.zeros_like(starved_full.indptr)
    assert np.diff(ref.near_indptr).max() > 8 and np.diff(ref.indptr).max() > 4
    for previous in (fresh, starved_near, starved_full):
        again = NeighborList.build(moved, radius=0.15, skin=0.02, near_radius=0.1,
                                   previous=previous)
        for name in ("indptr", "indices", "near_indptr", "near_indices"):
            assert np.array_equal(getattr(again, name), getattr(ref, name)), name


def test_rows_fill_only_near_the_seeds(rng):
    """With seeds (the snow) only rows within ``reach`` cells of a seed are filled, each as
    in the full build; a far row stays empty."""
    pos = rng.uniform(0, 1, size=(800, 3))
    seed = np.zeros(800, dtype=np.bool_)
    seed[np.argmin(np.linalg.norm(pos - 0.2, axis=1))] = True  # one particle near a corner
    full = NeighborList.build(pos, radius=0.1, skin=0.02, near_radius=0.07)
    part = NeighborList.build(pos, radius=0.1, skin=0.02, near_radius=0.07, seed=seed,
                              reach=2)
    d_seed = np.abs(pos - pos[seed][0]).max(axis=1)  # per-axis distance to the seed
    filled = np.diff(part.indptr) > 0
    assert filled[d_seed < 2 * 0.12].all()  # within two cells of 0.12 m: all filled...
    assert not filled[d_seed > 3 * 0.12].any()  # ...beyond three: none
    assert 0 < filled.sum() < 800
    for i in np.flatnonzero(filled):
        for a, b in (("indptr", "indices"), ("near_indptr", "near_indices")):
            pa, ia = getattr(part, a), getattr(part, b)
            pf, jf = getattr(full, a), getattr(full, b)
            assert np.array_equal(ia[pa[i]:pa[i + 1]], jf[pf[i]:pf[i + 1]])
