"""Solid obstacles from a closed triangle mesh (STL): reading, the closedness check, ray-parity
inside tests, and the particles that fill the mesh.

Reading. meshio reads ASCII or binary STL; the vertices are scaled about the origin and then
shifted, v' = scale v + offset_m (metres, in the terrain's frame: the chute's x, y, z or the
DEM's map coordinates and elevation). Vertices within 1e-9 of the mesh's size of each other
are one vertex; triangles with a repeated vertex are dropped. The mesh must be *closed*:
every edge shared by an even number of triangles (two, on an ordinary surface); this is the
condition under which the parity of ray crossings tells inside from outside, and a mesh with
a hole is an error naming an edge of the hole.

Inside test. A vertical line through each column (x, y) crosses the triangles at heights z;
a point is inside when an odd number of crossings lie below it. All (column, triangle) pairs
whose plan boxes meet are found at once by binning the columns on a grid of cells (no Python
loop over particles). Columns are shifted by 1e-7 of a cell in a fixed direction with an
irrational slope, so that no line passes exactly through an edge or a vertex shared by
several triangles, where a crossing would count twice or not at all (the lattice columns on
the diagonal of a cube's face would).

Filling. Lattice points between consecutive crossings of each column (inside intervals) are
the obstacle's candidates. With ``on_terrain`` the mesh is first moved vertically until its
lowest point over the lattice columns rests on the ground (the highest contact, as if
dropped), and each column is filled from the ground's foundation depth up to the mesh
(ground.py), so no gap opens under a mesh on a slope. A particle's distance to the exposed
surface is its distance to the nearest of points sampled on the triangles every l0/4, less
those facing the ground or the fill under the mesh (a sample is covered when the point l0/4
out along the triangle's outward normal is in the ground or the fill).
"""

from __future__ import annotations

import struct
import warnings
from pathlib import Path

import numba as nb
import numpy as np

from .ground import expand, finish, grid_columns, levels
from .errors import ScenarioError
from .terrain import READ_ERRORS

# the columns' shift, in cells: an irrational direction, tiny against a cell
_SHIFT = 1e-7 * np.array([0.7548776662466927, 0.5698402909980532])
_CHUNK = 200_000  # columns per batch of the crossing search (bounds its memory)


def read_stl(path: str | Path, what: str, scale: float = 1.0, offset=(0.0, 0.0, 0.0)):
    """Triangle corners (T, 3, 3) of a closed STL mesh, scaled then shifted."""
    import meshio

    path = Path(path)
    if path.suffix.lower() != ".stl":
        raise ScenarioError(f"{what}: {path.name}: expected an STL file (.stl)")
    if not path.is_file():
        raise ScenarioError(f"{what}: {path} not found")
    try:
        with warnings.catch_warnings():
            # meshio tells ASCII from binary by the size a binary file would have, computed
            # from the header's bytes: an overflow warning for ASCII files, not our concern
            warnings.simplefilter("ignore", RuntimeWarning)
            m = meshio.read(str(path), file_format="stl")
    except (*READ_ERRORS, meshio.ReadError, EOFError, struct.error) as e:
        raise ScenarioError(f"{what}: {path.name}: not a readable STL file "
                            f"({type(e).__name__}: {str(e)[:120]})") from None
    tri = m.cells_dict.get("triangle")
    if tri is None or not len(tri) or not np.isfinite(m.points).all():
        raise ScenarioError(f"{what}: {path.name}: no triangles with finite coordinates")
    points = np.asarray(m.points, float) * scale + np.asarray(offset, float)
    return closed_corners(points, np.asarray(tri, np.int64), f"{what}: {path.name}")


def closed_corners(points, triangles, what):
    """Merge coincident vertices, drop degenerate triangles, require a closed surface."""
    size = float(np.ptp(points, axis=0).max()) or 1.0
    _, index, inverse = np.unique(np.round(points / (1e-9 * size)), axis=0, return_index=True,
                                  return_inverse=True)
    tri = inverse.reshape(-1)[triangles]
    tri = tri[(tri[:, 0] != tri[:, 1]) & (tri[:, 1] != tri[:, 2]) & (tri[:, 0] != tri[:, 2])]
    if not len(tri):
        raise ScenarioError(f"{what}: every triangle is degenerate")
    edges = np.sort(np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]]), axis=1)
    unique, counts = np.unique(edges, axis=0, return_counts=True)
    odd = unique[counts % 2 == 1]
    if len(odd):
        at = points[index[odd[0, 0]]]
        raise ScenarioError(f"{what}: the mesh is not closed (watertight): {len(odd)} edge(s) "
                            f"belong to an odd number of triangles, e.g. at x = {at[0]:.4g}, "
                            f"y = {at[1]:.4g}, z = {at[2]:.4g}; close its holes (e.g. with "
                            "MeshLab or Blender's 3D-Print toolbox)")
    return points[index][tri]


def crossings(corners, xy, cell):
    """Where the vertical lines through ``xy`` cross the triangles: (column index, z), sorted
    by column, then z (see the module docstring)."""
    cols, zs = [], []
    for start in range(0, len(xy), _CHUNK):
        c, z = _crossings(corners, xy[start:start + _CHUNK], cell)
        cols.append(c + start)
        zs.append(z)
    if not cols:
        return np.zeros(0, np.int64), np.zeros(0)
    return np.concatenate(cols), np.concatenate(zs)


def _crossings(corners, xy, cell):
    origin = xy.min(axis=0)
    p = xy - origin + _SHIFT * cell
    a, b, c = (corners[:, k, :2] - origin for k in range(3))
    e1, e2 = b - a, c - a
    area2 = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    # a vertical (edge-on) triangle is never crossed by a vertical line off its edges
    flat = np.abs(area2) > 1e-14 * np.hypot(*e1.T) * np.hypot(*e2.T)
    ij = np.floor(p / cell).astype(np.int64)
    n = ij.max(axis=0) + 1
    key = ij[:, 0] * n[1] + ij[:, 1]
    order = np.argsort(key, kind="stable")
    skey = key[order]
    lo = np.floor(np.minimum(np.minimum(a, b), c) / cell).astype(np.int64)
    hi = np.floor(np.maximum(np.maximum(a, b), c) / cell).astype(np.int64)
    meets = flat & (hi >= 0).all(axis=1) & (lo < n).all(axis=1)
    tri = np.flatnonzero(meets)
    lo, hi = np.maximum(lo[tri], 0), np.minimum(hi[tri], n - 1)
    span = hi - lo + 1
    t_of, k = expand(span[:, 0] * span[:, 1])
    ci = lo[t_of, 0] + k // span[t_of, 1]
    cj = lo[t_of, 1] + k % span[t_of, 1]
    cell_key = ci * n[1] + cj
    first = np.searchsorted(skey, cell_key, "left")
    count = np.searchsorted(skey, cell_key, "right") - first
    pair, k = expand(count)
    column = order[first[pair] + k]
    t = tri[t_of[pair]]
    q = p[column] - a[t]
    wb = (q[:, 0] * e2[t, 1] - q[:, 1] * e2[t, 0]) / area2[t]
    wc = (e1[t, 0] * q[:, 1] - e1[t, 1] * q[:, 0]) / area2[t]
    wa = 1.0 - wb - wc
    hit = (wa > 0) & (wb > 0) & (wc > 0)
    t, column = t[hit], column[hit]
    z = (wa[hit] * corners[t, 0, 2] + wb[hit] * corners[t, 1, 2] + wc[hit] * corners[t, 2, 2])
    o = np.lexsort((z, column))
    return column[o], z[o]


def _lowest(col, z, n):
    low = np.full(n, np.inf)
    np.minimum.at(low, col, z)
    return low


def _odd_below(col, z, points):
    """Whether an odd number of the crossings (col, z) of each point's column lie below it."""
    below = z < points[col, 2]
    return np.bincount(col[below], minlength=len(points)) % 2 == 1


def inside_mesh(corners, points, cell):
    """Whether points lie inside the closed mesh (odd number of crossings below them)."""
    return _odd_below(*crossings(corners, points[:, :2], cell), points)


def surface_samples(corners, spacing):
    """Points on every triangle at most ``spacing`` apart (a barycentric grid per triangle,
    one batch per subdivision count) and the index of their triangle."""
    a, b, c = corners[:, 0], corners[:, 1], corners[:, 2]
    longest = np.max([np.linalg.norm(b - a, axis=1), np.linalg.norm(c - b, axis=1),
                      np.linalg.norm(a - c, axis=1)], axis=0)
    parts = np.maximum(1, np.ceil(longest / spacing)).astype(np.int64)
    pts, owner = [], []
    for m in np.unique(parts):
        sel = np.flatnonzero(parts == m)
        i, j = np.meshgrid(np.arange(m + 1), np.arange(m + 1), indexing="ij")
        keep = (i + j) <= m
        u, v = i[keep] / m, j[keep] / m
        p = (a[sel, None, :] + u[None, :, None] * (b - a)[sel, None, :]
             + v[None, :, None] * (c - a)[sel, None, :])
        pts.append(p.reshape(-1, 3))
        owner.append(np.repeat(sel, len(u)))
    return np.vstack(pts), np.concatenate(owner)


def outward_normals(corners, cell):
    """Unit normals pointing out of the closed mesh, whatever the triangles' orientation: a
    normal whose point just off the triangle's centre is inside is flipped."""
    n = np.cross(corners[:, 1] - corners[:, 0], corners[:, 2] - corners[:, 0])
    n /= np.linalg.norm(n, axis=1)[:, None]
    size = np.linalg.norm(corners[:, 1] - corners[:, 0], axis=1)
    probe = corners.mean(axis=1) + 1e-4 * np.minimum(size, cell)[:, None] * n
    return np.where(inside_mesh(corners, probe, cell)[:, None], -n, n)


# the mesh as a surface (MeshShape.bodies): a distance grid every GRID_STEP l0 reaching
# GRID_MARGIN l0 beyond the mesh (beyond r_e,lap = 3.1 l0, the farthest a particle that sees
# the wall can be), at most GRID_NODES_MAX points (8 bytes each)
GRID_STEP, GRID_MARGIN, GRID_NODES_MAX = 0.5, 4.0, 40_000_000


@nb.njit(cache=True)
def _triangle_distance_sq(px, py, pz, t):
    """Squared distance from p to triangle t (3, 3): the closest point found by the
    triangle's Voronoi regions (Ericson 2005, Real-Time Collision Detection, 5.1.5)."""
    ax, ay, az = t[0, 0], t[0, 1], t[0, 2]
    abx, aby, abz = t[1, 0] - ax, t[1, 1] - ay, t[1, 2] - az
    acx, acy, acz = t[2, 0] - ax, t[2, 1] - ay, t[2, 2] - az
    apx, apy, apz = px - ax, py - ay, pz - az
    d1 = abx * apx + aby * apy + abz * apz
    d2 = acx * apx + acy * apy + acz * apz
    if d1 <= 0.0 and d2 <= 0.0:  # vertex a
        return apx * apx + apy * apy + apz * apz
    bpx, bpy, bpz = px - t[1, 0], py - t[1, 1], pz - t[1, 2]
    d3 = abx * bpx + aby * bpy + abz * bpz
    d4 = acx * bpx + acy * bpy + acz * bpz
    if d3 >= 0.0 and d4 <= d3:  # vertex b
        return bpx * bpx + bpy * bpy + bpz * bpz
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:  # edge ab
        v = d1 / (d1 - d3)
        qx, qy, qz = apx - v * abx, apy - v * aby, apz - v * abz
        return qx * qx + qy * qy + qz * qz
    cpx, cpy, cpz = px - t[2, 0], py - t[2, 1], pz - t[2, 2]
    d5 = abx * cpx + aby * cpy + abz * cpz
    d6 = acx * cpx + acy * cpy + acz * cpz
    if d6 >= 0.0 and d5 <= d6:  # vertex c
        return cpx * cpx + cpy * cpy + cpz * cpz
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:  # edge ac
        w = d2 / (d2 - d6)
        qx, qy, qz = apx - w * acx, apy - w * acy, apz - w * acz
        return qx * qx + qy * qy + qz * qz
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and d4 - d3 >= 0.0 and d5 - d6 >= 0.0:  # edge bc
        w = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        qx = bpx - w * (t[2, 0] - t[1, 0])
        qy = bpy - w * (t[2, 1] - t[1, 1])
        qz = bpz - w * (t[2, 2] - t[1, 2])
        return qx * qx + qy * qy + qz * qz
    denom = 1.0 / (va + vb + vc)  # the face
    v, w = vb * denom, vc * denom
    qx = apx - v * abx - w * acx
    qy = apy - v * aby - w * acy
    qz = apz - v * abz - w * acz
    return qx * qx + qy * qy + qz * qz


@nb.njit(parallel=True, cache=True)
def _nearest_triangles(points, corners, lo, hi, band):
    out = np.full(points.shape[0], band)
    for i in nb.prange(points.shape[0]):
        x, y, z = points[i, 0], points[i, 1], points[i, 2]
        best = band * band
        for t in range(corners.shape[0]):
            # the triangle's box farther than the best so far: skip it
            gx = max(lo[t, 0] - x, 0.0, x - hi[t, 0])
            gy = max(lo[t, 1] - y, 0.0, y - hi[t, 1])
            gz = max(lo[t, 2] - z, 0.0, z - hi[t, 2])
            if gx * gx + gy * gy + gz * gz >= best:
                continue
            d = _triangle_distance_sq(x, y, z, corners[t])
            if d < best:
                best = d
        out[i] = np.sqrt(best)
    return out


def mesh_distance(points, corners, band: float) -> np.ndarray:
    """Distance from each point to the nearest triangle of ``corners`` (T, 3, 3), exact up to
    ``band`` and ``band`` beyond it (every point against every triangle whose bounding box is
    nearer than the best distance so far)."""
    return _nearest_triangles(np.ascontiguousarray(points, float), corners,
                              corners.min(axis=1), corners.max(axis=1), float(band))


class MeshShape:
    """A closed mesh standing on (or placed over) a ground (ground.py)."""

    def __init__(self, corners, ground, on_terrain, what):
        self.corners, self.ground, self.on_terrain, self.what = corners, ground, on_terrain, what
        self.l0 = ground.l0
        if on_terrain:
            self.corners = self._dropped()

    def bodies(self, tag: int, name: str, bottom: float) -> list:
        """The mesh as one surface-wall body: its signed distance (positive outside, in the
        snow) sampled every GRID_STEP l0 on a grid that reaches GRID_MARGIN l0 beyond the
        mesh (walls/geometry.distance_grid: trilinear in between, far away outside the grid).
        Its size is the exact distance to the nearest triangle (mesh_distance), its sign the
        ray-parity inside test of the particle model. A mesh dropped onto the terrain
        (``on_terrain``) stands on the fill under it, which has no triangles: refused for
        now in one line (place the mesh into the ground with ``offset_m`` instead: the
        terrain's body hides the part under the ground)."""
        from ..walls import geometry as g

        if self.on_terrain:
            raise ScenarioError(f"{self.what}: on_terrain meshes are not yet surfaces (the fill "
                                "under them is not a mesh); set on_terrain = false with an "
                                "offset_m that sinks the mesh into the ground, or use "
                                "[numerics] walls = \"particles\"")
        h = GRID_STEP * self.l0
        flat = self.corners.reshape(-1, 3)
        lo = flat.min(axis=0) - GRID_MARGIN * self.l0
        shape = np.ceil((flat.max(axis=0) + GRID_MARGIN * self.l0 - lo) / h).astype(int) + 1
        if np.prod(shape, dtype=float) > GRID_NODES_MAX:
            raise ScenarioError(f"{self.what}: as a surface the mesh needs a distance grid of "
                                f"{int(np.prod(shape, dtype=float)):,} points at l0 = {self.l0} m "
                                f"(at most {GRID_NODES_MAX:,}); use [numerics] walls = "
                                "\"particles\" or a coarser spacing")
        axes = [lo[d] + h * np.arange(shape[d]) for d in range(3)]
        nodes = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, 3)
        band = (GRID_MARGIN + 2 * GRID_STEP) * self.l0
        size = mesh_distance(nodes, np.ascontiguousarray(self.corners, float), band)
        phi = np.where(self.inside(nodes), -size, size).reshape(tuple(shape))
        body = g.distance_grid(lo, h, phi, tag=tag, name=name)
        body.thickness = float(np.ptp(flat, axis=0).min())
        body.bounds = (flat.min(axis=0), flat.max(axis=0))  # kept by surface_bodies
        return [body]

    def _axes(self):
        lo, hi = self.corners.reshape(-1, 3).min(axis=0), self.corners.reshape(-1, 3).max(axis=0)
        return self.ground.axes(lo[:2] - self.l0, hi[:2] + self.l0)

    def _columns(self):
        xs, ys = self._axes()
        return grid_columns(xs, ys)

    def _dropped(self):
        cols = self._columns()
        col, z = crossings(self.corners, cols, self.l0)
        if not len(col):
            raise ScenarioError(f"{self.what}: the mesh is narrower than one particle spacing "
                                f"({self.l0} m) in plan")
        low = _lowest(col, z, len(cols))
        hit = np.isfinite(low)
        clearance = low[hit] - self.ground.elevation(cols[hit], self.what)
        moved = self.corners.copy()
        moved[:, :, 2] -= clearance.min()
        return moved

    def _fill_under(self, xy, z, low):
        """Whether points (xy, z) are in the fill between the ground's foundation depth and
        the mesh's lowest crossing ``low`` of their column."""
        if not self.on_terrain:
            return np.zeros(len(z), bool)
        zg = self.ground.elevation(xy, self.what)
        return np.isfinite(low) & (z < low) & (z >= zg - self.ground.foundation(xy))

    def inside(self, points):
        """Whether points lie in the obstacle: the mesh or the fill under it."""
        col, z = crossings(self.corners, points[:, :2], self.l0)
        low = _lowest(col, z, len(points))
        return _odd_below(col, z, points) | self._fill_under(points[:, :2], points[:, 2], low)

    def _exposed_samples(self, spacing):
        pts, owner = surface_samples(self.corners, spacing)
        n = outward_normals(self.corners, self.l0)[owner]
        probe = pts + spacing * n
        covered = self.ground.solid(probe)
        if self.on_terrain:
            col, z = crossings(self.corners, probe[:, :2], self.l0)
            covered |= self._fill_under(probe[:, :2], probe[:, 2], _lowest(col, z, len(probe)))
        return pts[~covered]

    def particles(self, l0, inner, layers):
        from scipy.spatial import cKDTree

        cols = self._columns()
        col, z = crossings(self.corners, cols, l0)
        if not len(col):
            raise ScenarioError(f"{self.what}: the mesh is narrower than one particle spacing "
                                f"({l0} m) in plan, or not over the terrain's lattice")
        # consecutive crossings of a column bound its inside intervals
        first_of = np.searchsorted(col, col, "left")
        rank = np.arange(len(col)) - first_of
        enter = np.flatnonzero((rank % 2 == 0)[:-1] & (col[1:] == col[:-1]))
        c, z_in, z_out = col[enter], z[enter].copy(), z[enter + 1]
        if self.on_terrain:  # the lowest interval reaches down into the ground
            lowest = rank[enter] == 0
            xy = cols[c[lowest]]
            z_in[lowest] = self.ground.elevation(xy, self.what) - self.ground.foundation(xy)
        k, zz = levels(z_in, z_out, l0)
        pts = np.column_stack([cols[c[k]], zz])
        if not len(pts):
            raise ScenarioError(f"{self.what}: the mesh holds no lattice point; make it larger "
                                f"or the spacing ({l0} m) finer")
        h = 0.25 * l0
        exposed = self._exposed_samples(h)
        if not len(exposed):
            raise ScenarioError(f"{self.what}: the mesh is entirely inside the ground "
                                "(check offset_m)")
        d_own, _ = cKDTree(exposed).query(pts, distance_upper_bound=layers * l0 + h)
        if self.on_terrain:
            # the fill's sides stand vertically under the mesh's outline, and carry no
            # samples: their distance is the horizontal one to the nearest column outside
            # the outline (within l0/2; exact for an outline on the lattice's cell faces)
            from scipy.ndimage import distance_transform_edt

            xs, ys = self._axes()
            outline = np.zeros(len(cols), bool)
            outline[col] = True
            side = distance_transform_edt(outline.reshape(len(xs), len(ys))).ravel() * l0
            fill = zz < _lowest(col, z, len(cols))[c[k]]
            d_own[fill] = np.minimum(d_own[fill], side[c[k]][fill] - 0.5 * l0)
        return finish(pts, d_own, self.ground, l0, inner, layers, self.what)
