"""Obstacle particles from parameters: stakes, notched boards, boxes on the chute's runout;
and the solid obstacles placed over a ground (walls, meshes, boxes on a DEM).

Stakes, boards and boxes on the chute are solid wall particles on the chute's lattice (x, y,
z at (i + 1/2) l0 from the runout's bed z = 0): the outer ``inner`` layers (within inner l0 of
the obstacle's surface) are inner-wall particles, the rest dummy walls. ``wall_depth`` is the
distance to the surface (at least l0/2), for the mirrored no-slip condition. Every particle is
tagged with the obstacle's index, so results can report the force on each named obstacle.

Walls (scenario/wall.py), meshes (scenario/mesh.py) and, on DEM terrain, boxes are filled over
a ground (scenario/ground.py): the same kinds and depths, particles deeper than the wall
layers left out, their bases reaching into a DEM's terrain; :func:`place` builds one and
:func:`overlaps` says which other particles (terrain walls, cover, release) they displace.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from ..state import Kind
from .ground import finish, levels
from .errors import ScenarioError
from .paths import resolve_path


def _grid(lo, hi, spacing, dim):
    ax = [np.arange(np.floor(lo[k] / spacing), np.ceil(hi[k] / spacing)) * spacing + 0.5 * spacing
          for k in range(3)]
    if dim == 2:
        ax[1] = np.array([0.0])
    g = np.meshgrid(*ax, indexing="ij")
    return np.column_stack([c.ravel() for c in g])


def _kinds(depth, spacing, inner):
    return np.where(depth < inner * spacing, Kind.INNER_WALL, Kind.DUMMY_WALL).astype(np.int8)


def stakes(o, width, spacing, dim, inner):
    r = 0.5 * o.diameter_m
    pitch = o.diameter_m + o.gap_m
    n = int(np.floor((width - o.diameter_m) / pitch)) + 1
    centres = 0.5 * width + (np.arange(n) - 0.5 * (n - 1)) * pitch
    if dim == 2:
        centres = np.array([0.0])
    pts = _grid([o.position_x_m - r, -r if dim == 2 else 0.0, 0.0],
                [o.position_x_m + r, r if dim == 2 else width, o.height_m], spacing, dim)
    out, depth = [], []
    for c in centres:
        dy = 0.0 if dim == 2 else pts[:, 1] - c
        rho = np.sqrt((pts[:, 0] - o.position_x_m) ** 2 + dy**2)
        inside = rho <= r + 1e-12
        out.append(pts[inside])
        side = r - rho[inside]
        top = o.height_m - pts[inside, 2]
        depth.append(np.maximum(np.minimum(side, top), 0.5 * spacing))
    p, d = np.vstack(out), np.concatenate(depth)
    return p, _kinds(d, spacing, inner), d


def board(o, width, spacing, dim, inner):
    pts = _grid([o.position_x_m, 0.0, 0.0], [o.position_x_m + o.thickness_m, width, o.height_m],
                spacing, dim)
    keep = np.ones(len(pts), bool)
    if o.notch_width_m > 0 and o.notch_depth_m > 0 and dim == 3:
        n = int(np.floor(width / o.notch_spacing_m))
        centres = 0.5 * width + (np.arange(n) - 0.5 * (n - 1)) * o.notch_spacing_m
        in_notch = np.zeros(len(pts), bool)
        for c in centres:
            in_notch |= np.abs(pts[:, 1] - c) < 0.5 * o.notch_width_m
        keep &= ~(in_notch & (pts[:, 2] > o.height_m - o.notch_depth_m))
    pts = pts[keep]
    faces = np.minimum(pts[:, 0] - o.position_x_m, o.position_x_m + o.thickness_m - pts[:, 0])
    d = np.maximum(np.minimum(faces, o.height_m - pts[:, 2]), 0.5 * spacing)
    return pts, _kinds(d, spacing, inner), d


def box(o, width, spacing, dim, inner):
    pts = _grid(o.lo_m, o.hi_m, spacing, dim)
    lo, hi = np.asarray(o.lo_m), np.asarray(o.hi_m)
    axes = [0, 2] if dim == 2 else [0, 1, 2]
    faces = np.min(np.minimum(pts[:, axes] - lo[axes], hi[axes] - pts[:, axes]), axis=1)
    d = np.maximum(faces, 0.5 * spacing)
    return pts, _kinds(d, spacing, inner), d


BUILDERS = {"stakes": stakes, "board": board, "box": box}

BASE = -1.0  # m: a body on the chute reaches this deep into the bed (into the solid)


def stake_centres(o, width, dim):
    """y of each stake across the chute (the row centred in [0, width)); [0] in 2D."""
    pitch = o.diameter_m + o.gap_m
    n = int(np.floor((width - o.diameter_m) / pitch)) + 1
    return np.array([0.0]) if dim == 2 else 0.5 * width + (np.arange(n) - 0.5 * (n - 1)) * pitch


def chute_bodies(o, k, width, dim) -> list:
    """Obstacle ``k`` on the chute's runout as surface-wall bodies (walls/geometry.py) at its
    true size, tagged ``k``: stakes as cylinders of their diameter (in 2D a wall across the
    strip, the stake's section), a board as boxes around its notches, a box as itself."""
    from ..walls import geometry as g

    if o.type == "stakes":
        r = 0.5 * o.diameter_m
        if dim == 2:
            return [g.box([o.position_x_m - r, -1.0, BASE], [o.position_x_m + r, 1.0, o.height_m],
                          tag=k, name=o.name)]
        return [g.cylinder(o.position_x_m, c, r, BASE, o.height_m, tag=k, name=o.name)
                for c in stake_centres(o, width, dim)]
    if o.type == "board":
        x0, x1 = o.position_x_m, o.position_x_m + o.thickness_m
        y0, y1 = (-1.0, 1.0) if dim == 2 else (0.0, width)
        if not (o.notch_width_m > 0 and o.notch_depth_m > 0 and dim == 3):
            return [g.box([x0, y0, BASE], [x1, y1, o.height_m], tag=k, name=o.name)]
        cut = o.height_m - o.notch_depth_m
        n = int(np.floor(width / o.notch_spacing_m))
        centres = 0.5 * width + (np.arange(n) - 0.5 * (n - 1)) * o.notch_spacing_m
        edges = [y0] + [e for c in centres for e in (c - 0.5 * o.notch_width_m,
                                                      c + 0.5 * o.notch_width_m)] + [y1]
        bodies = [g.box([x0, y0, BASE], [x1, y1, cut], tag=k, name=o.name)]
        for a, b in zip(edges[::2], edges[1::2]):
            if b > a:
                bodies.append(g.box([x0, max(a, y0), cut], [x1, min(b, y1), o.height_m], tag=k,
                                    name=o.name))
        return bodies
    if o.type == "box":
        lo, hi = list(o.lo_m), list(o.hi_m)
        if dim == 2:
            lo[1], hi[1] = -1.0, 1.0
        return [g.box(lo, hi, tag=k, name=o.name)]
    raise ScenarioError(f"obstacles.{k} ({o.name}): {o.type} obstacles are not yet surfaces; "
                        "use [numerics] walls = \"particles\"")


def thinnest(obstacles, bodies=()) -> float:
    """The smallest thickness (m) of the obstacles' bodies, the step of the surface walls'
    swept keep-out test (walls/surface.py): a board's thickness, a stake's diameter, a wall's
    crest, a box's smallest side, a mesh's smallest bounding-box side (its ``bodies``, by
    tag: a plate-shaped mesh's thickness when it lies along the axes; a thin plate turned
    against them is thinner than that); inf without obstacles."""
    sizes = [np.inf]
    for k, o in enumerate(obstacles):
        if o.type == "mesh":
            sizes += [b.thickness for b in bodies if b.tag == k]
        if o.type == "board":
            sizes.append(o.thickness_m)
        elif o.type == "stakes":
            sizes.append(o.diameter_m)
        elif o.type == "wall":
            sizes.append(o.crest_thickness_m)
        elif o.type == "box":
            sizes.append(float(np.min(np.subtract(o.hi_m, o.lo_m))))
    return float(min(sizes))


class BoxOnGround:
    """A box on DEM terrain: x, y are map coordinates, z heights above the highest terrain
    point under its footprint (the lattice columns inside it). ``lo_m[2] = 0`` stands on the
    terrain and reaches down into it to the foundation depth (ground.py); ``lo_m[2] > 0``
    floats that high above it."""

    def __init__(self, o, ground, what):
        if o.lo_m[2] < 0:
            raise ScenarioError(f"{what}: lo_m[2] = {o.lo_m[2]:g}: on DEM terrain z is the "
                                "height above the terrain; use 0 to stand on it")
        self.lo, self.hi = np.asarray(o.lo_m, float), np.asarray(o.hi_m, float)
        self.ground, self.what = ground, what
        self.cols = ground.columns(self.lo[:2], self.hi[:2])
        if not len(self.cols):
            raise ScenarioError(f"{what}: smaller than one particle spacing ({ground.l0} m) "
                                "in plan; make it larger or the spacing finer")
        z0 = self.ground.elevation(self.cols, what).max()
        self.bottom, self.top = z0 + self.lo[2], z0 + self.hi[2]
        self.standing = self.lo[2] == 0

    def _floor(self, xy):
        if not self.standing:
            return np.full(len(xy), self.bottom)
        return self.ground.elevation(xy, self.what) - self.ground.foundation(xy)

    def inside(self, points):
        x, y, z = points.T
        plan = (x >= self.lo[0]) & (x <= self.hi[0]) & (y >= self.lo[1]) & (y <= self.hi[1])
        out = np.zeros(len(points), bool)
        out[plan] = (z[plan] <= self.top) & (z[plan] >= self._floor(points[plan, :2]))
        return out

    def bodies(self, tag: int, name: str, bottom: float) -> list:
        """The box as one surface-wall body: a standing box reaches down to ``bottom`` (below
        the ground; the terrain's body covers the part under it), a floating one is itself."""
        from ..walls import geometry as g

        z0 = bottom if self.standing else self.bottom
        return [g.box([self.lo[0], self.lo[1], z0], [self.hi[0], self.hi[1], self.top],
                      tag=tag, name=name)]

    def particles(self, l0, inner, layers):
        col, z = levels(self._floor(self.cols), np.full(len(self.cols), self.top), l0)
        pts = np.column_stack([self.cols[col], z])
        x, y = pts[:, 0], pts[:, 1]
        dist = [self.top - z, x - self.lo[0], self.hi[0] - x, y - self.lo[1], self.hi[1] - y]
        if not self.standing:
            dist.append(z - self.bottom)
        return finish(pts, np.min(dist, axis=0), self.ground, l0, inner, layers, self.what)


@dataclass(frozen=True)
class Placed:
    """A solid obstacle's particles, its body (for the particles it displaces) and its
    surface-wall bodies: ``bodies(tag, name, bottom)``, ``bottom`` a height under the ground
    beneath it (walls/geometry.py)."""

    points: np.ndarray
    kind: np.ndarray
    depth: np.ndarray
    inside: Callable[[np.ndarray], np.ndarray]
    bodies: Callable[[int, str, float], list]


PLACED_ON_CHUTE = ("wall", "mesh")  # the chute's own builders (BUILDERS) do the rest


def place(o, k, ground, l0, inner, layers, base_dir: Path | None) -> Placed:
    """Obstacle ``k`` over ``ground``: a wall, a mesh, or (on a DEM) a box."""
    from .mesh import MeshShape, read_stl

    what = f"obstacles.{k} ({o.name})"
    if o.type == "wall":
        shape = _wall(o, k, ground, base_dir, what)
    elif o.type == "mesh":
        corners = read_stl(resolve_path(o.path, base_dir, f"obstacles.{k}.path"),
                           f"obstacles.{k}.path", o.scale, o.offset_m)
        shape = MeshShape(corners, ground, o.on_terrain, what)
    elif o.type == "box":
        shape = BoxOnGround(o, ground, what)
    else:
        raise ScenarioError(f"{what}: {o.type} obstacles stand across the lab chute's width; "
                            "on DEM terrain use a wall, a box or a mesh")
    p, kind, depth = shape.particles(l0, inner, layers)
    return Placed(p, kind, depth, shape.inside, shape.bodies)


def surface_bodies(pl: Placed, k: int, name: str, bottom: float) -> list:
    """The surface-wall bodies of placed obstacle ``k``. Their bounds (what the obstacle's
    extent along the flow is taken from: retained and passed snow) are those of its particle
    shape, the solid above the ground and its foundation: the bodies themselves reach down to
    ``bottom``, and a sloping face continued that far would move the obstacle's face upstream.
    A mesh's distance grid keeps the mesh's own box (the particles' centres lie l0/2 inside
    its faces)."""
    from ..walls.geometry import GRID

    bodies = pl.bodies(k, name, bottom)
    if len(pl.points):
        bounds = (pl.points.min(axis=0), pl.points.max(axis=0))
        for b in bodies:
            if b.kind != GRID:  # a mesh's grid has the mesh's own box (it stays above bottom)
                b.bounds = bounds
    return bodies


def _wall(o, k, ground, base_dir, what):
    from .terrain import check_crs, sidecar_crs
    from .wall import Line, WallShape, check_vertices, face_slopes, read_line

    if o.points_m is not None:
        line = Line(np.asarray(o.points_m, float), None, None)
        check_vertices(line.xy, f"obstacles.{k}.points_m")
    else:
        where = resolve_path(o.path, base_dir, f"obstacles.{k}.path")
        line = read_line(where, f"obstacles.{k}.path")
        if ground.crs:
            check_crs(ground, sidecar_crs(where, f"obstacles.{k}.path"), where,
                       f"obstacles.{k}.path")
        if o.height_m is None and line.crest_z is None:
            raise ScenarioError(f"obstacles.{k}.height_m: required, since {where.name} has no "
                                "z (crest elevation)")
    up, down = face_slopes(o, line.slope_deg)
    return WallShape(line, o.height_m, o.crest_thickness_m, up, down, ground, what)


def overlaps(points, placed: list[Placed], l0) -> np.ndarray:
    """Which points lie in an obstacle's body or within l0/2 of one of its particles."""
    from scipy.spatial import cKDTree

    hit = np.zeros(len(points), bool)
    for pl in placed:  # one pass per obstacle, vectorised over the points
        lo, hi = pl.points.min(axis=0) - l0, pl.points.max(axis=0) + l0
        near = np.flatnonzero(((points >= lo) & (points <= hi)).all(axis=1))
        if not len(near):
            continue
        d, _ = cKDTree(pl.points).query(points[near], distance_upper_bound=0.5 * l0)
        hit[near] |= (d < 0.5 * l0) | pl.inside(points[near])
    return hit


def check_apart(points: list[np.ndarray], names: list[str], l0) -> None:
    """Two obstacles whose particles come closer than l0/2 overlap: an error naming both
    (their particles would double up, and the force on each would be ambiguous)."""
    from scipy.spatial import cKDTree

    for a in range(len(points)):
        tree = cKDTree(points[a])
        for b in range(a + 1, len(points)):  # a loop over pairs of obstacles
            d, _ = tree.query(points[b], distance_upper_bound=0.5 * l0)
            if (d < 0.5 * l0).any():
                raise ScenarioError(f"obstacles.{a} ({names[a]}) and obstacles.{b} "
                                    f"({names[b]}) overlap; move them apart or make them one")
