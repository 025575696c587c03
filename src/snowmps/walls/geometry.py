"""Walls as geometry: solid bodies with a signed distance (the surface wall model).

A body is a solid; its signed distance phi(x) is the distance from x to the body's surface,
positive outside (in the snow), negative inside, and n(x) the unit normal pointing out of
the body at the nearest surface point. The walls of a case are a :class:`WallGeometry`: a list
of bodies whose union is the solid. Kinds of body (``KINDS``):

``half-space``   the solid behind a plane through p with outward normal n: phi = (x - p).n;
                 the faces of tanks and of the chute (back wall, slope, runout, end wall,
                 side walls) are half-spaces whose union is the container's solid.
``polytope``     a convex solid, the intersection of k half-spaces n_j.x <= c_j:
                 phi = max_j (n_j.x - c_j), exact inside and on the faces, a lower bound of
                 the distance outside near edges (the sign is exact everywhere): boxes,
                 boards and their segments between notches, wall and dam segments.
``cylinder``     a vertical capped cylinder of radius R from z0 to z1: stakes.
``height-field`` the solid under z = h(x, y), h bilinear on a grid (a DEM), phi the vertical
                 distance times the cosine of the local slope (first order in the
                 curvature), n from the bilinear interpolation of the grid's central
                 differences.
``grid``         phi sampled on a regular grid (trilinear), for triangle meshes (STL).

Each body carries a tag: the index of the named obstacle it belongs to (-1: the terrain or
the container). The arrays of :meth:`WallGeometry.arrays` are what the kernels take
(walls/stamps.py); :func:`body_distance` evaluates one body there.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numba as nb
import numpy as np

HALF_SPACE, POLYTOPE, CYLINDER, HEIGHT_FIELD, GRID = 0, 1, 2, 3, 4
KINDS = {"half-space": HALF_SPACE, "polytope": POLYTOPE, "cylinder": CYLINDER,
         "height-field": HEIGHT_FIELD, "grid": GRID}
PARAMS = 8  # floats of fixed parameters per body


@dataclass
class Body:
    kind: int
    params: np.ndarray  # (PARAMS,) float64, meaning per kind (see the constructors)
    planes: np.ndarray | None = None  # (k, 4) n_x, n_y, n_z, c of a polytope
    grid: tuple | None = None  # (origin (3,), spacing, values (nx, ny, nz)) or a DEM's
    tag: int = -1
    name: str = ""
    bounds: tuple | None = None  # (lo (3,), hi (3,)) of a finite body; None: unbounded
    thickness: float = np.inf  # m: a grid body's smallest side (the keep-out test's step)


def half_space(point, normal, tag: int = -1, name: str = "") -> Body:
    """The solid behind the plane through ``point`` (m) whose normal ``normal`` points out of
    the solid."""
    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    params = np.zeros(PARAMS)
    params[:3], params[3:6] = np.asarray(point, float), n
    return Body(HALF_SPACE, params, tag=tag, name=name)


def polytope(planes, tag: int = -1, name: str = "") -> Body:
    """The convex solid {x: n_j.x <= c_j for every j}, ``planes`` rows (n_x, n_y, n_z, c)
    (normals made unit here)."""
    p = np.array(planes, float)
    norm = np.linalg.norm(p[:, :3], axis=1)
    p /= norm[:, None]
    return Body(POLYTOPE, np.zeros(PARAMS), planes=p, tag=tag, name=name,
                bounds=_polytope_bounds(p))


def _polytope_bounds(planes):
    """The box around a bounded convex polytope (by linear programming on each axis)."""
    from scipy.optimize import linprog

    lo, hi = np.empty(3), np.empty(3)
    for k in range(3):
        c = np.zeros(3)
        c[k] = 1.0
        for sign, out in ((1.0, lo), (-1.0, hi)):
            res = linprog(sign * c, A_ub=planes[:, :3], b_ub=planes[:, 3], bounds=[(None, None)] * 3)
            out[k] = sign * res.fun if res.status == 0 else -sign * np.inf
    return lo, hi


def box(lo, hi, tag: int = -1, name: str = "", axes=None, centre=None) -> Body:
    """An axis-aligned box [lo, hi]; with ``axes`` (3 x 3, rows the box's unit axes) and
    ``centre`` a rotated one whose half-extents are (hi - lo) / 2."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    half = 0.5 * (hi - lo)
    c = 0.5 * (lo + hi) if centre is None else np.asarray(centre, float)
    a = np.eye(3) if axes is None else np.asarray(axes, float)
    planes = []
    for k in range(3):
        planes.append([*a[k], a[k] @ c + half[k]])
        planes.append([*(-a[k]), -(a[k] @ c) + half[k]])
    return polytope(planes, tag, name)


def cylinder(cx: float, cy: float, radius: float, z0: float, z1: float, tag: int = -1,
             name: str = "") -> Body:
    """A vertical capped cylinder (a stake)."""
    params = np.zeros(PARAMS)
    params[:5] = cx, cy, radius, z0, z1
    return Body(CYLINDER, params, tag=tag, name=name,
                bounds=(np.array([cx - radius, cy - radius, z0]),
                        np.array([cx + radius, cy + radius, z1])))


def height_field(x0: float, y0: float, cellsize: float, z: np.ndarray, tag: int = -1,
                 name: str = "terrain") -> Body:
    """The solid under a DEM: ``z`` (ny, nx) at the cell centres x0 + i cellsize,
    y0 + j cellsize (no NaN inside the region the snow reaches)."""
    z = np.ascontiguousarray(z, float)
    zy, zx = np.gradient(z, cellsize, cellsize)
    params = np.zeros(PARAMS)
    params[:3] = x0, y0, cellsize
    return Body(HEIGHT_FIELD, params, grid=(z, np.ascontiguousarray(zx),
                                            np.ascontiguousarray(zy)), tag=tag, name=name)


def distance_grid(origin, spacing: float, values: np.ndarray, tag: int = -1,
                  name: str = "") -> Body:
    """A solid given by its signed distance ``values`` (nx, ny, nz) sampled at
    origin + (i, j, k) spacing (outside the grid the body is taken as far away)."""
    params = np.zeros(PARAMS)
    params[:3], params[3] = np.asarray(origin, float), spacing
    v = np.ascontiguousarray(values, float)
    params[4:7] = v.shape
    return Body(GRID, params, grid=(v,), tag=tag, name=name)


@dataclass
class WallGeometry:
    """The walls of a case as bodies, the box outside which snow has left the domain
    (``domain``: (lo, hi), m; the sky is never a limit) and the names of the obstacles
    (a body's tag indexes them)."""

    bodies: list = field(default_factory=list)
    domain: tuple | None = None
    thinnest: float = np.inf  # m: the smallest thickness of any body (the leak test's step)

    def extent(self, tag: int, direction) -> tuple[float, float]:
        """(first, last) coordinate along ``direction`` of the bodies tagged ``tag`` (their
        bounding boxes' corners); (nan, nan) when there are none."""
        d = np.asarray(direction, float)
        values = []
        for b in self.bodies:
            if b.tag == tag and b.bounds is not None:
                lo, hi = b.bounds
                corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                                    for z in (lo[2], hi[2])])
                values.append(corners @ d)
        if not values:
            return np.nan, np.nan
        v = np.concatenate(values)
        return float(v.min()), float(v.max())

    def arrays(self):
        """(kinds, params, plane_ptr, planes, grid_ptr, grid_shape, grid_data, tags): every
        body in flat arrays for the kernels."""
        kinds = np.array([b.kind for b in self.bodies], np.int64)
        params = np.array([b.params for b in self.bodies], float).reshape(-1, PARAMS)
        plane_ptr = np.zeros(len(self.bodies) + 1, np.int64)
        planes, grids, grid_ptr, shapes = [], [], [0], []
        for k, b in enumerate(self.bodies):
            p = b.planes if b.planes is not None else np.zeros((0, 4))
            planes.append(p)
            plane_ptr[k + 1] = plane_ptr[k] + len(p)
            arrays = b.grid if b.grid is not None else ()
            shape = arrays[0].shape if arrays else (0, 0, 0)
            shapes.append(tuple(shape) + (0,) * (3 - len(shape)))
            flat = [a.ravel() for a in arrays]
            grids += flat
            grid_ptr.append(grid_ptr[-1] + sum(len(a) for a in flat))
        planes = np.vstack(planes) if planes else np.zeros((0, 4))
        data = np.concatenate(grids) if grids else np.zeros(0)
        return (kinds, np.ascontiguousarray(params), plane_ptr, np.ascontiguousarray(planes),
                np.array(grid_ptr, np.int64), np.array(shapes, np.int64).reshape(-1, 3),
                data, np.array([b.tag for b in self.bodies], np.int64))


@nb.njit(inline="always")
def _bilinear(data, start, nx, ny, fx, fy):
    i = min(max(int(np.floor(fx)), 0), nx - 2)
    j = min(max(int(np.floor(fy)), 0), ny - 2)
    tx = min(max(fx - i, 0.0), 1.0)
    ty = min(max(fy - j, 0.0), 1.0)
    a = data[start + j * nx + i]
    b = data[start + j * nx + i + 1]
    c = data[start + (j + 1) * nx + i]
    d = data[start + (j + 1) * nx + i + 1]
    return (a * (1 - tx) + b * tx) * (1 - ty) + (c * (1 - tx) + d * tx) * ty


@nb.njit(cache=True)
def body_distance(b, x, y, z, kinds, params, plane_ptr, planes, grid_ptr, grid_shape,
                  grid_data):
    """(phi, n_x, n_y, n_z) of body ``b`` at (x, y, z): signed distance (m, > 0 outside) and
    the outward unit normal of the nearest surface point (module docstring)."""
    kind = kinds[b]
    p = params[b]
    if kind == HALF_SPACE:
        nx, ny, nz = p[3], p[4], p[5]
        return (x - p[0]) * nx + (y - p[1]) * ny + (z - p[2]) * nz, nx, ny, nz
    if kind == POLYTOPE:
        best = -np.inf
        bx = by = bz = 0.0
        for k in range(plane_ptr[b], plane_ptr[b + 1]):
            d = planes[k, 0] * x + planes[k, 1] * y + planes[k, 2] * z - planes[k, 3]
            if d > best:
                best = d
                bx, by, bz = planes[k, 0], planes[k, 1], planes[k, 2]
        return best, bx, by, bz
    if kind == CYLINDER:
        dx, dy = x - p[0], y - p[1]
        rr = np.sqrt(dx * dx + dy * dy)
        radial = rr - p[2]
        axial = max(p[3] - z, z - p[4])
        ex = dx / rr if rr > 0 else 1.0
        ey = dy / rr if rr > 0 else 0.0
        ez = 1.0 if z > 0.5 * (p[3] + p[4]) else -1.0
        if radial <= 0.0 and axial <= 0.0:  # inside: the nearer of the side and the cap
            if radial > axial:
                return radial, ex, ey, 0.0
            return axial, 0.0, 0.0, ez
        if axial <= 0.0:
            return radial, ex, ey, 0.0
        if radial <= 0.0:
            return axial, 0.0, 0.0, ez
        d = np.sqrt(radial * radial + axial * axial)
        return d, ex * radial / d, ey * radial / d, ez * axial / d
    if kind == HEIGHT_FIELD:
        nxg, nyg = grid_shape[b, 1], grid_shape[b, 0]
        fx = (x - p[0]) / p[2]
        fy = (y - p[1]) / p[2]
        n_cells = nxg * nyg
        start = grid_ptr[b]
        h = _bilinear(grid_data, start, nxg, nyg, fx, fy)
        hx = _bilinear(grid_data, start + n_cells, nxg, nyg, fx, fy)
        hy = _bilinear(grid_data, start + 2 * n_cells, nxg, nyg, fx, fy)
        norm = np.sqrt(1.0 + hx * hx + hy * hy)
        return (z - h) / norm, -hx / norm, -hy / norm, 1.0 / norm
    # GRID: trilinear phi, its gradient for the normal
    nx_, ny_, nz_ = grid_shape[b, 0], grid_shape[b, 1], grid_shape[b, 2]
    h = p[3]
    fx, fy, fz = (x - p[0]) / h, (y - p[1]) / h, (z - p[2]) / h
    if fx < 0 or fy < 0 or fz < 0 or fx > nx_ - 1 or fy > ny_ - 1 or fz > nz_ - 1:
        return np.inf, 0.0, 0.0, 1.0
    i = min(int(fx), nx_ - 2)
    j = min(int(fy), ny_ - 2)
    k = min(int(fz), nz_ - 2)
    tx, ty, tz = fx - i, fy - j, fz - k
    start = grid_ptr[b]
    v = np.empty(8)
    for c in range(8):
        ci, cj, ck = i + (c >> 2), j + ((c >> 1) & 1), k + (c & 1)
        v[c] = grid_data[start + (ci * ny_ + cj) * nz_ + ck]
    wx = (1 - tx, tx)
    wy = (1 - ty, ty)
    wz = (1 - tz, tz)
    phi = gx = gy = gz = 0.0
    for c in range(8):
        a, bb, cc = c >> 2, (c >> 1) & 1, c & 1
        phi += v[c] * wx[a] * wy[bb] * wz[cc]
        sx = 1.0 if a else -1.0
        sy = 1.0 if bb else -1.0
        sz = 1.0 if cc else -1.0
        gx += v[c] * sx * wy[bb] * wz[cc]
        gy += v[c] * wx[a] * sy * wz[cc]
        gz += v[c] * wx[a] * wy[bb] * sz
    g = np.sqrt(gx * gx + gy * gy + gz * gz)
    if g == 0.0:
        return phi, 0.0, 0.0, 1.0
    return phi, gx / g, gy / g, gz / g


# -- the walls of the built-in shapes --------------------------------------------------------

def tank(lo, hi, dim: int, open_top: bool = True, periodic_y: bool = False,
         margin: float = 0.0) -> WallGeometry:
    """The walls of the box [lo, hi] as half-spaces: floor, the end walls across x, in 3D the
    side walls across y (none with ``periodic_y``), and a lid unless ``open_top``. The domain
    is the box grown by ``margin``."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    bodies = [half_space(lo, [1, 0, 0], name="wall x-"), half_space(hi, [-1, 0, 0],
                                                                     name="wall x+"),
              half_space(lo, [0, 0, 1], name="floor")]
    if dim == 3 and not periodic_y:
        bodies += [half_space(lo, [0, 1, 0], name="wall y-"),
                   half_space(hi, [0, -1, 0], name="wall y+")]
    if not open_top:
        bodies.append(half_space(hi, [0, 0, -1], name="lid"))
    return WallGeometry(bodies, (lo - margin, hi + margin))


def slabs(z_bed: float, z_lid: float | None, margin: float) -> WallGeometry:
    """A bed z < ``z_bed`` (and a lid z > ``z_lid``) under a layer periodic along x and y."""
    bodies = [half_space([0, 0, z_bed], [0, 0, 1], name="bed")]
    top = np.inf
    if z_lid is not None:
        bodies.append(half_space([0, 0, z_lid], [0, 0, -1], name="lid"))
        top = z_lid + margin
    return WallGeometry(bodies, (np.array([-np.inf, -np.inf, z_bed - margin]),
                                 np.array([np.inf, np.inf, top])))


def profile(xs, zs, dim: int, width: float = 0.0, margin: float = 0.0) -> WallGeometry:
    """The walls of a bed profile (x-z polyline, the solid to the right of the direction of
    travel, e.g. a back wall, a slope, a runout and an end wall; concave, so the solid is the
    union of the half-spaces of its segments), extruded across y in [0, width) between side
    walls in 3D."""
    xs, zs = np.asarray(xs, float), np.asarray(zs, float)
    bodies = []
    for k in range(len(xs) - 1):
        t = np.array([xs[k + 1] - xs[k], zs[k + 1] - zs[k]])
        t /= np.linalg.norm(t)
        bodies.append(half_space([xs[k], 0.0, zs[k]], [-t[1], 0.0, t[0]],
                                 name=f"bed segment {k}"))
    if dim == 3:
        bodies += [half_space([0, 0, 0], [0, 1, 0], name="side wall y-"),
                   half_space([0, width, 0], [0, -1, 0], name="side wall y+")]
    lo = np.array([xs.min(), 0.0, zs.min()]) - margin
    hi = np.array([xs.max(), width, zs.max()]) + margin
    return WallGeometry(bodies, (lo, hi))


def tank_turned(width: float, depth: float, top: float, axes, dim: int,
                margin: float) -> WallGeometry:
    """The open tank [0, width] x [0, depth] x [0, top] of the frame whose axes (rows of
    ``axes``) are turned against the lattice's: floor, the end walls and, in 3D, the side
    walls as half-spaces."""
    a = np.asarray(axes, float)
    bodies = [half_space([0, 0, 0], a[0], name="wall x-"),
              half_space(width * a[0], -a[0], name="wall x+"),
              half_space([0, 0, 0], a[2], name="floor")]
    if dim == 3:
        bodies += [half_space([0, 0, 0], a[1], name="wall y-"),
                   half_space(depth * a[1], -a[1], name="wall y+")]
    corners = np.array([[u, v, w] for u in (0, width) for v in (0, depth) for w in (0, top)]) @ a
    return WallGeometry(bodies, (corners.min(axis=0) - margin, corners.max(axis=0) + margin))


# -- the walls as triangles (for drawing: output/vtu.write_surface) -----------------------

def _box_corners(lo, hi):
    return np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1])
                     for z in (lo[2], hi[2])])


_BOX_EDGES = [(0, 1), (2, 3), (4, 5), (6, 7), (0, 2), (1, 3), (4, 6), (5, 7), (0, 4), (1, 5),
              (2, 6), (3, 7)]


def _fan(points, normal):
    """Triangles of the convex polygon through ``points`` (in any order), facing ``normal``."""
    if len(points) < 3:
        return np.zeros((0, 3, 3))
    c = points.mean(axis=0)
    n = normal / np.linalg.norm(normal)
    a = points[0] - c
    a = a - (a @ n) * n
    a /= max(np.linalg.norm(a), 1e-300)
    b = np.cross(n, a)
    order = np.argsort(np.arctan2((points - c) @ b, (points - c) @ a))
    p = points[order]
    return np.array([[c, p[k], p[(k + 1) % len(p)]] for k in range(len(p))])


def _plane_in_box(point, normal, lo, hi):
    """The polygon where a plane cuts the box [lo, hi]."""
    corners = _box_corners(lo, hi)
    d = (corners - point) @ normal
    pts = []
    for a, b in _BOX_EDGES:
        if (d[a] < 0) != (d[b] < 0):
            t = d[a] / (d[a] - d[b])
            pts.append(corners[a] + t * (corners[b] - corners[a]))
    return np.array(pts).reshape(-1, 3)


def _polytope_faces(planes, lo, hi):
    """Triangles of each face of a convex polytope, clipped to the box [lo, hi]."""
    box = [[1, 0, 0, hi[0]], [-1, 0, 0, -lo[0]], [0, 1, 0, hi[1]], [0, -1, 0, -lo[1]],
           [0, 0, 1, hi[2]], [0, 0, -1, -lo[2]]]
    allp = np.vstack([planes, box])
    out = []
    for j in range(len(planes)):
        verts = []
        for k in range(len(allp)):
            for m in range(k + 1, len(allp)):
                if j in (k, m):
                    continue
                a = allp[[j, k, m], :3]
                if abs(np.linalg.det(a)) < 1e-12:
                    continue
                x = np.linalg.solve(a, allp[[j, k, m], 3])
                if (allp[:, :3] @ x - allp[:, 3] <= 1e-9).all():
                    verts.append(x)
        if len(verts) >= 3:
            out.append(_fan(np.unique(np.round(verts, 12), axis=0), planes[j, :3]))
    return np.vstack(out) if out else np.zeros((0, 3, 3))


def triangles(geometry: WallGeometry, lo, hi, segments: int = 24):
    """(triangles (n, 3, 3), tag per triangle) of every body, clipped to the box [lo, hi]."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    tris, tags = [], []
    for b in geometry.bodies:
        p = b.params
        if b.kind == HALF_SPACE:
            t = _fan(_plane_in_box(p[:3], p[3:6], lo, hi), p[3:6])
        elif b.kind == POLYTOPE:
            t = _polytope_faces(b.planes, lo, hi)
        elif b.kind == CYLINDER:
            cx, cy, r, z0, z1 = p[:5]
            z0 = max(z0, lo[2])
            a = np.linspace(0, 2 * np.pi, segments + 1)
            ring = np.column_stack([cx + r * np.cos(a), cy + r * np.sin(a)])
            t = []
            for k in range(segments):
                q0, q1 = ring[k], ring[k + 1]
                v = [[*q0, z0], [*q1, z0], [*q1, z1], [*q0, z1]]
                t += [[v[0], v[1], v[2]], [v[0], v[2], v[3]]]
                t.append([[cx, cy, z1], [*q0, z1], [*q1, z1]])
            t = np.array(t)
        elif b.kind == HEIGHT_FIELD:
            z, _, _ = b.grid
            x = p[0] + np.arange(z.shape[1]) * p[2]
            y = p[1] + np.arange(z.shape[0]) * p[2]
            ix = np.flatnonzero((x >= lo[0] - p[2]) & (x <= hi[0] + p[2]))
            iy = np.flatnonzero((y >= lo[1] - p[2]) & (y <= hi[1] + p[2]))
            t = []
            for j in iy[:-1]:
                for i in ix[:-1]:
                    v = [[x[i], y[j], z[j, i]], [x[i + 1], y[j], z[j, i + 1]],
                         [x[i + 1], y[j + 1], z[j + 1, i + 1]], [x[i], y[j + 1], z[j + 1, i]]]
                    t += [[v[0], v[1], v[2]], [v[0], v[2], v[3]]]
            t = np.array(t).reshape(-1, 3, 3)
        else:
            t = np.zeros((0, 3, 3))
        tris.append(np.asarray(t, float).reshape(-1, 3, 3))
        tags.append(np.full(len(tris[-1]), b.tag, np.int32))
    return np.vstack(tris), np.concatenate(tags)
