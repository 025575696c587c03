"""Neighbour search: an O(N) cell-linked list built by counting sort, and a full CSR list.

The list holds, for every particle that needs one (``row_mask``), all particles within
``cutoff`` = largest effective radius + skin. Kernels loop over a row and test the actual
radius they need, so one list serves the number density (r_e), the gradient and the Laplacian
(r_e,lap). With a skin the list stays valid until some particle has moved more than skin/2
since the build (the Verlet criterion); :class:`NeighborList` tracks that explicitly.

A second, *near* list holds the pairs within a smaller radius + skin (r_e of Eqs. 4 and 7),
written in the same pass, in the full list's order. The kernels of radius r_e loop over it: in 3D at
r_e = 2.1 l0 and r_e,lap = 3.1 l0 (skin 0.3 l0) it has (2.4/3.4)^3 = 35 % of the pairs, and
since a row keeps its order and only pairs beyond the kernel's radius are left out, every sum
is the same to the last bit (:meth:`NeighborList.within`).

Rows of particles that need no neighbours (dummy walls) stay empty: dummy walls only appear as
neighbours of others (Saito et al. 2012, Fig. 2).

Periodic boundaries (minimum image): ``period`` (float64[3], box length per axis in m, 0 = not
periodic) and ``lo`` (the box's lower corner) make the cell grid span [lo, lo + L) exactly on a
periodic axis, with neighbour cells wrapping modulo the cell count; see :func:`cell_grid` for
the 3-cell requirement.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba as nb
import numpy as np

from .operators import as_period, displacement, is_periodic, wrap


@nb.njit(inline="always")
def _is_periodic(period, k):
    """Axis k periodic? ``period`` is a float64[3] (0 on the open axes) or empty (none)."""
    return period.shape[0] > 0 and period[k] > 0.0


@nb.njit(cache=True)
def _cell_coordinates(position, origin, cell_size, shape, period):
    """Flat cell index per particle. Off a periodic axis coordinates are clamped to the grid;
    on a periodic axis (period[k] > 0) they wrap modulo the cell count, so a particle a hair
    outside [lo, lo + L) still lands in the right cell."""
    n = position.shape[0]
    cell = np.empty(n, dtype=np.int64)
    c = np.empty(3, dtype=np.int64)
    for i in range(n):
        for k in range(3):
            ck = int(np.floor((position[i, k] - origin[k]) / cell_size[k]))
            if _is_periodic(period, k):
                ck = ck % shape[k]
            else:
                ck = min(max(ck, 0), shape[k] - 1)
            c[k] = ck
        cell[i] = (c[0] * shape[1] + c[1]) * shape[2] + c[2]
    return cell


@nb.njit(cache=True)
def counting_sort(cell, n_cells):
    """Stable counting sort of particles by cell: returns (cell_start, order).

    Particles of cell c are ``order[cell_start[c]:cell_start[c + 1]]``, in increasing index.
    """
    count = np.zeros(n_cells + 1, dtype=np.int64)
    for i in range(cell.shape[0]):
        count[cell[i] + 1] += 1
    for c in range(n_cells):
        count[c + 1] += count[c]
    cell_start = count.copy()
    fill = count[:-1].copy()
    order = np.empty(cell.shape[0], dtype=np.int64)
    for i in range(cell.shape[0]):
        c = cell[i]
        order[fill[c]] = i
        fill[c] += 1
    return cell_start, order


@nb.njit(inline="always")
def _cell_range(c, size, periodic):
    """Neighbour cells c-1..c+1 along one axis as a loop range; on a periodic axis the range
    may leave [0, size) and is taken modulo size by the caller."""
    if periodic:
        return c - 1, c + 2
    return max(c - 1, 0), min(c + 2, size)


@nb.njit(parallel=True, cache=True)
def _fill_pairs(position, row_mask, cell, cell_start, order, shape, cutoff2, start, capacity,
                buffer, near2, near_start, near_capacity, near_buffer, period):
    """Row i writes at most capacity[i] neighbours into buffer from start[i] and returns the
    true counts (a count above the capacity means the row overflowed). With zero capacities
    this is the counting pass; with the counts as capacities and indptr as starts, the fill.
    The pairs closer than sqrt(near2) go, in the same order, into the near list
    (near_start, near_capacity, near_buffer) in the same pass; near2 = 0: no near list.
    Neighbour cells wrap and distances are minimum images on periodic axes (period[k] > 0)."""
    n = position.shape[0]
    counts = np.zeros(n, dtype=np.int64)
    near_counts = np.zeros(n, dtype=np.int64)
    sy = shape[2]
    sx = shape[1] * shape[2]
    rows_on = np.flatnonzero(row_mask)  # balanced threads (see operators.py)
    for slot in nb.prange(rows_on.shape[0]):
        i = rows_on[slot]
        c = cell[i]
        cx = c // sx
        cy = (c // sy) % shape[1]
        cz = c % sy
        k = 0
        kn = 0
        cap = capacity[i]
        base = start[i]
        near_cap = near_capacity[i]
        near_base = near_start[i]
        px = _is_periodic(period, 0)
        py = _is_periodic(period, 1)
        pz = _is_periodic(period, 2)
        x0, x1 = _cell_range(cx, shape[0], px)
        y0, y1 = _cell_range(cy, shape[1], py)
        z0, z1 = _cell_range(cz, shape[2], pz)
        for ox in range(x0, x1):
            ix = (ox + shape[0]) % shape[0] if px else ox
            for oy in range(y0, y1):
                iy = (oy + shape[1]) % shape[1] if py else oy
                for oz in range(z0, z1):
                    iz = (oz + shape[2]) % shape[2] if pz else oz
                    cc = (ix * shape[1] + iy) * shape[2] + iz
                    for s in range(cell_start[cc], cell_start[cc + 1]):
                        j = order[s]
                        if j == i:
                            continue
                        dx, dy, dz = displacement(position, i, j, period)
                        d2 = dx * dx + dy * dy + dz * dz
                        if d2 < cutoff2:
                            if k < cap:
                                buffer[base + k] = j
                            k += 1
                            if d2 < near2:
                                if kn < near_cap:
                                    near_buffer[near_base + kn] = j
                                kn += 1
        counts[i] = k
        near_counts[i] = kn
    return counts, near_counts


@nb.njit(parallel=True, cache=True)
def _compact(buffer, start, counts, indptr):
    indices = np.empty(indptr[-1], dtype=np.int32)
    for i in nb.prange(counts.shape[0]):
        a = start[i]
        b = indptr[i]
        for k in range(counts[i]):
            indices[b + k] = buffer[a + k]
    return indices


@nb.njit(parallel=True, cache=True)
def _near_counts(position, indptr, indices, cutoff2, period):
    n = indptr.shape[0] - 1
    counts = np.zeros(n, dtype=np.int64)
    for i in nb.prange(n):
        c = 0
        for k in range(indptr[i], indptr[i + 1]):
            dx, dy, dz = displacement(position, i, indices[k], period)
            if dx * dx + dy * dy + dz * dz < cutoff2:
                c += 1
        counts[i] = c
    return counts


@nb.njit(parallel=True, cache=True)
def _near_fill(position, indptr, indices, cutoff2, period, near_ptr):
    near = np.empty(near_ptr[-1], dtype=np.int32)
    for i in nb.prange(indptr.shape[0] - 1):
        q = near_ptr[i]
        for k in range(indptr[i], indptr[i + 1]):
            j = indices[k]
            dx, dy, dz = displacement(position, i, j, period)
            if dx * dx + dy * dy + dz * dz < cutoff2:
                near[q] = j
                q += 1
    return near


def filter_csr(position, indptr, indices, cutoff: float, period=None):
    """The pairs of a CSR neighbour list closer than ``cutoff``, rows in their order."""
    period = as_period(period)
    cutoff2 = cutoff * cutoff
    near_ptr = _offsets(_near_counts(position, indptr, indices, cutoff2, period))
    return near_ptr, _near_fill(position, indptr, indices, cutoff2, period, near_ptr)


def _periodic_arrays(period, lo):
    """(period, lo) normalised: period float64[3] (empty: nothing periodic), lo float64[3]."""
    period = as_period(period)
    lo = np.zeros(3) if lo is None else np.ascontiguousarray(lo, dtype=np.float64)
    if lo.shape != (3,):
        raise ValueError(f"periodic lo must have 3 components, got shape {lo.shape}")
    return period, lo


def cell_grid(position: np.ndarray, cell_size: float, period=None, lo=None):
    """Origin, cell sizes (3,) and shape (3,) of a grid of cells covering all positions.

    Off periodic axes the cells are cubes of ``cell_size`` from the smallest coordinate. On a
    periodic axis k (``period[k]`` = L > 0, box [lo[k], lo[k] + L)) the grid spans exactly the
    box with floor(L / cell_size) cells of size L / ncell >= cell_size; ncell >= 3 is required,
    since with fewer cells the neighbour cells c - 1 and c + 1 coincide and a pair would be
    found twice (and the minimum image would no longer be unique within the cutoff).
    """
    period, lo = _periodic_arrays(period, lo)
    if len(position):
        origin = position.min(axis=0)
        hi = position.max(axis=0)
    else:
        origin = np.zeros(3)
        hi = np.zeros(3)
    shape = np.maximum(np.floor((hi - origin) / cell_size).astype(np.int64) + 1, 1)
    size = np.full(3, float(cell_size))
    for k in np.flatnonzero(period > 0.0):
        ncell = int(np.floor(period[k] / cell_size))
        if ncell < 3:
            raise ValueError(
                f"periodic length {period[k]:g} m along axis {'xyz'[k]} is too short: it must "
                f"be at least 3 x (largest radius + skin) = {3 * cell_size:g} m, so that the "
                "cell grid has at least 3 cells along that axis")
        origin[k] = lo[k]
        shape[k] = ncell
        size[k] = period[k] / ncell
    # a guard against particles thrown far away, not a limit of the method: surface walls
    # leave a field track's snow and cover spread over kilometres (1e7 cells: 80 MB)
    if np.prod(shape.astype(np.float64)) > 8 * max(len(position), 1) + 1e7:
        raise ValueError(
            "particles spread over too large a region for a dense cell grid "
            f"({shape.tolist()} cells of {cell_size:g} m); check for particles far outside "
            "the domain"
        )
    return origin, size, shape


def cell_order(position: np.ndarray, cell_size: float, period=None, lo=None) -> np.ndarray:
    """Particle order sorted by cell (stable): used to reorder the state for locality.

    ``period`` / ``lo``: periodic box lengths and lower corner per axis (m), see
    :func:`build_neighbor_csr`."""
    period, lo = _periodic_arrays(period, lo)
    origin, size, shape = cell_grid(position, cell_size, period, lo)
    cell = _cell_coordinates(position, origin, size, shape, period)
    _, order = counting_sort(cell, int(np.prod(shape)))
    return order


def build_neighbor_csr(position: np.ndarray, cutoff: float, row_mask: np.ndarray | None = None,
                       capacity: np.ndarray | None = None, period=None, lo=None):
    """Full neighbour list as CSR arrays (indptr int64, indices int32), O(N).

    Row i lists every j != i with |r_j - r_i| < cutoff, in increasing cell order; rows with
    ``row_mask[i] == False`` are empty. With ``capacity`` (expected neighbours per row, e.g.
    the counts of the previous build) the list is filled in one pass over the cells and
    compacted; if any row overflows its capacity the build falls back to counting first.

    Periodic boundaries: ``period`` (float64[3], box length per axis in m, 0 = not periodic;
    ``None`` = nothing periodic) and ``lo`` (lower corner of the periodic box per axis, m;
    ``None`` = 0). On a periodic axis the grid spans [lo, lo + L) (:func:`cell_grid`), the
    neighbour cells wrap and |r_j - r_i| is the minimum-image distance.
    """
    return build_neighbor_lists(position, cutoff, 0.0, row_mask, capacity, None, period, lo)[:2]


@nb.njit(cache=True)
def _cells_within_reach(cell, seed, shape, reach, period):
    """Cells at most ``reach`` cells (per axis) from a cell holding a ``seed`` particle."""
    n_cells = shape[0] * shape[1] * shape[2]
    seeded = np.zeros(n_cells, dtype=np.bool_)
    for i in range(cell.shape[0]):
        if seed[i]:
            seeded[cell[i]] = True
    out = np.zeros(n_cells, dtype=np.bool_)
    sy = shape[2]
    sx = shape[1] * shape[2]
    for c in range(n_cells):
        if not seeded[c]:
            continue
        cx, cy, cz = c // sx, (c // sy) % shape[1], c % sy
        for ox in range(cx - reach, cx + reach + 1):
            ix = ox % shape[0] if _is_periodic(period, 0) else ox
            if ix < 0 or ix >= shape[0]:
                continue
            for oy in range(cy - reach, cy + reach + 1):
                iy = oy % shape[1] if _is_periodic(period, 1) else oy
                if iy < 0 or iy >= shape[1]:
                    continue
                for oz in range(cz - reach, cz + reach + 1):
                    iz = oz % shape[2] if _is_periodic(period, 2) else oz
                    if 0 <= iz < shape[2]:
                        out[(ix * shape[1] + iy) * shape[2] + iz] = True
    return out


def build_neighbor_lists(position, cutoff, near_cutoff, row_mask=None, capacity=None,
                         near_capacity=None, period=None, lo=None, seed=None, reach=0):
    """:func:`build_neighbor_csr` and, from the same pass, the near list of the pairs closer
    than ``near_cutoff`` (0: none), each row in the full list's order. Returns (indptr,
    indices, near_indptr, near_indices); capacities as in :func:`build_neighbor_csr`, the
    single pass needing both. With ``seed`` (a particle mask) only the rows of ``row_mask``
    that are seeds or lie within ``reach`` cells (of size >= cutoff) of a seed are filled;
    the others stay empty."""
    position = np.ascontiguousarray(position, dtype=np.float64)
    period, lo = _periodic_arrays(period, lo)
    n = position.shape[0]
    if row_mask is None:
        row_mask = np.ones(n, dtype=np.bool_)
    origin, size, shape = cell_grid(position, cutoff, period, lo)
    cell = _cell_coordinates(position, origin, size, shape, period)
    cell_start, order = counting_sort(cell, int(np.prod(shape)))
    if seed is not None:
        row_mask = row_mask & (seed | _cells_within_reach(cell, seed, shape, reach, period)[cell])
    cutoff2 = cutoff * cutoff
    near2 = near_cutoff * near_cutoff
    nothing = np.zeros(n, dtype=np.int64)
    if near_cutoff <= 0.0:
        near_capacity = nothing
    single_pass = all(c is not None and c.shape == (n,) for c in (capacity, near_capacity))
    if single_pass:
        # no room for rows that stay empty (capacities may give empty rows the largest count)
        capacity = np.where(row_mask, capacity, 0)
        near_capacity = np.where(row_mask, near_capacity, 0)
        start, near_start = _offsets(capacity), _offsets(near_capacity)
        buffer = np.empty(start[-1], dtype=np.int32)
        near_buffer = np.empty(near_start[-1], dtype=np.int32)
        counts, near_counts = _fill_pairs(position, row_mask, cell, cell_start, order, shape,
                                          cutoff2, start, capacity, buffer, near2, near_start,
                                          near_capacity, near_buffer, period)
        if (counts <= capacity).all():
            indptr = _offsets(counts)
            indices = _compact(buffer, start, counts, indptr)
            if (near_counts <= near_capacity).all():
                near_ptr = _offsets(near_counts)
                return (indptr, indices, near_ptr,
                        _compact(near_buffer, near_start, near_counts, near_ptr))
            # only the near list overflowed: filter it from the full one (one pass, not two)
            return (indptr, indices) + filter_csr(position, indptr, indices, near_cutoff, period)
    empty = np.empty(0, dtype=np.int32)
    counts, near_counts = _fill_pairs(position, row_mask, cell, cell_start, order, shape,
                                      cutoff2, nothing, nothing, empty, near2, nothing, nothing,
                                      empty, period)
    indptr, near_ptr = _offsets(counts), _offsets(near_counts)
    indices = np.empty(indptr[-1], dtype=np.int32)
    near_indices = np.empty(near_ptr[-1], dtype=np.int32)
    _fill_pairs(position, row_mask, cell, cell_start, order, shape, cutoff2, indptr, counts,
                indices, near2, near_ptr, near_counts, near_indices, period)
    return indptr, indices, near_ptr, near_indices


def _margin(counts: np.ndarray, least: int = 4, share: int = 8) -> np.ndarray:
    """Capacities for a single-pass fill from the previous build's row counts: each row gets
    ``least`` or 1/``share`` more, whichever is more (near rows change relatively more). A row
    that was empty may be one that joins the filled region (``seed``): it gets the largest
    previous count."""
    out = counts + np.maximum(least, counts // share)
    if len(counts):
        out[counts == 0] = out.max()
    return out


def _offsets(counts: np.ndarray) -> np.ndarray:
    """Row starts (length n + 1) for rows of the given lengths."""
    out = np.zeros(len(counts) + 1, dtype=np.int64)
    np.cumsum(counts, out=out[1:])
    return out


def brute_force_neighbors(position: np.ndarray, cutoff: float, period=None) -> list[set[int]]:
    """O(N^2) reference for tests; ``period`` (box length per axis, 0 = not periodic) applies
    the minimum image."""
    period = as_period(period)
    d = position[None, :, :] - position[:, None, :]
    if is_periodic(period):
        length = np.where(period > 0.0, period, 1.0)
        d = np.where(period > 0.0, d - length * np.floor(d / length + 0.5), d)
    d2 = (d**2).sum(axis=-1)
    np.fill_diagonal(d2, np.inf)
    return [set(np.nonzero(row < cutoff * cutoff)[0].tolist()) for row in d2]


@dataclass
class NeighborList:
    """A Verlet neighbour list with an explicit validity check.

    ``cutoff`` already includes the skin. ``needs_rebuild`` is the Verlet criterion: the list
    misses no pair within ``cutoff - skin`` while every particle has moved less than skin/2
    since the build.
    """

    indptr: np.ndarray
    indices: np.ndarray
    cutoff: float
    skin: float
    reference_position: np.ndarray
    builds: int = 0
    period: np.ndarray = field(default_factory=lambda: np.empty(0))  # m per axis; empty: open
    lo: np.ndarray = field(default_factory=lambda: np.zeros(3))  # periodic box corner, m
    near_radius: float = 0.0  # the near list holds the pairs within near_radius + skin
    near_indptr: np.ndarray | None = None  # None: no near list (within() gives the full one)
    near_indices: np.ndarray | None = None

    @classmethod
    def build(cls, position, radius, skin, row_mask=None, builds=0,
              previous: "NeighborList | None" = None, period=None,
              lo=None, near_radius: float | None = None, seed=None,
              reach: int = 0) -> "NeighborList":
        """Build the list; with ``previous`` (same particles, same order) its row counts plus
        a margin serve as capacities for a single-pass fill. ``period``/``lo``: the periodic
        box (see :func:`build_neighbor_csr`). ``near_radius`` (< radius): also keep the near
        list of the pairs within near_radius + skin (module docstring). ``seed``/``reach``:
        fill only the rows near the seeds (:func:`build_neighbor_lists`)."""
        period, lo = _periodic_arrays(period, lo)
        cutoff = radius + skin
        near = near_radius is not None and near_radius < radius
        capacity = near_capacity = None
        if previous is not None and len(previous.indptr) == len(position) + 1:
            capacity = _margin(np.diff(previous.indptr))
            if near and previous.near_indptr is not None:
                near_capacity = _margin(np.diff(previous.near_indptr), 8, 4)
        indptr, indices, near_ptr, near_idx = build_neighbor_lists(
            position, cutoff, near_radius + skin if near else 0.0, row_mask, capacity,
            near_capacity, period, lo, seed, reach)
        out = cls(indptr, indices, cutoff, skin, position.copy(), builds + 1, period, lo)
        if near:
            out.near_radius = float(near_radius)
            out.near_indptr, out.near_indices = near_ptr, near_idx
        return out

    def within(self, radius: float) -> tuple[np.ndarray, np.ndarray]:
        """(indptr, indices) of a list that holds every pair closer than ``radius`` while this
        list is valid: the near list if ``radius`` <= its radius, else the full list. For a
        kernel that skips pairs at or beyond ``radius`` both give the same sums, bit for bit.
        """
        if self.near_indptr is not None and radius <= self.near_radius:
            return self.near_indptr, self.near_indices
        if radius > self.cutoff - self.skin * (1.0 - 1e-12):
            raise ValueError(f"radius {radius:g} m is beyond the neighbour list's "
                             f"{self.cutoff - self.skin:g} m")
        return self.indptr, self.indices

    def needs_rebuild(self, position: np.ndarray) -> bool:
        """Verlet criterion; displacements are minimum images on periodic axes (a particle
        that wrapped from x = L - eps to x = eps has moved 2 eps, not L)."""
        if position.shape != self.reference_position.shape:
            return True
        if self.skin <= 0.0:
            return True
        return (_max_displacement(position, self.reference_position, self.period)
                > 0.5 * self.skin)

    @property
    def pair_count(self) -> int:
        return int(self.indptr[-1])


@nb.njit(cache=True)
def _max_displacement(a, b, period):
    m = 0.0
    for i in range(a.shape[0]):
        dx = a[i, 0] - b[i, 0]
        dy = a[i, 1] - b[i, 1]
        dz = a[i, 2] - b[i, 2]
        if period.shape[0] > 0:
            dx = wrap(dx, period[0])
            dy = wrap(dy, period[1])
            dz = wrap(dz, period[2])
        d = dx * dx + dy * dy + dz * dz
        if d > m:
            m = d
    return np.sqrt(m)
