"""A wall or dam along a polyline in plan: its cross-section, and reading it from a line
shapefile.

Geometry. The polyline (x, y) is the centre line of the crest. At a point of the plan, the
nearest point of the line gives its signed offset o (positive on the left of the line, walking
from its first point to its last: AvaFrame's side of the dam wall, the upstream face) and the
crest elevation z_c there: the terrain's elevation on the line plus ``height_m``, or, from a
PolyLineZ, its z linearly interpolated along the line. The crest is ``crest_thickness_m`` = 2c
wide; a face with slope beta falls from the crest's edge, so the top of the wall is

    z_top = z_c - max(|o| - c, 0) tan(beta)          (beta = 90 deg: a vertical face)

and the wall is everything between the ground (minus the foundation depth, ground.py) and
z_top, wherever z_top is above the ground. Joins at bends are round on their outer side (the
nearest point is the vertex), the two ends are cut square at the end points. A particle's
distance to the wall's exposed surface is, as for any convex cross-section, the smallest
distance to the planes of its faces: the crest z_c - z, each face
(z_c - z) cos(beta) - (+-o - c) sin(beta), and each end (the distance along the line) unless
that end stands against a wall of the ground (the chute's side walls).

Shapefiles (pyshp): one PolyLine, PolyLineZ or PolyLineM with a single part. A PolyLineZ's z is
the crest elevation (terrain + dam height), AvaFrame's convention for dam lines
(AvaFrame docs, "Dam tool com1DFA" and com1DFA "Dam input"); where the crest is not above the
ground, there is no wall. A numeric ``slope`` attribute (AvaFrame: the dam wall's angle from
the horizontal, degrees) is the slope of both faces unless the scenario gives them.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .ground import finish, levels
from .errors import ScenarioError
from .terrain import READ_ERRORS

_VERTICAL_DEG = 90.0 - 1e-9


@dataclass(frozen=True)
class Line:
    xy: np.ndarray  # (n, 2) vertices of the crest's centre line
    crest_z: np.ndarray | None  # (n,) crest elevations (PolyLineZ), or None
    slope_deg: float | None  # the file's 'slope' attribute


def read_line(path: str | Path, what: str) -> Line:
    """The single line of a line shapefile (see the module docstring)."""
    import struct

    import shapefile

    path = Path(path)
    if path.suffix.lower() != ".shp":
        raise ScenarioError(f"{what}: {path.name}: expected a line shapefile (.shp)")
    if not path.is_file():
        raise ScenarioError(f"{what}: {path} not found")
    try:
        r = shapefile.Reader(str(path))
        shapes, records = r.shapes(), r.records()
        names = [f[0].lower() for f in r.fields[1:]]
    except (*READ_ERRORS, struct.error, shapefile.ShapefileException) as e:
        raise ScenarioError(f"{what}: {path.name}: not a readable shapefile "
                            f"({type(e).__name__}: {str(e)[:120]})") from None
    if len(shapes) != 1 or shapes[0].shapeType not in (3, 13, 23) or len(shapes[0].parts) != 1:
        raise ScenarioError(f"{what}: {path.name}: expected exactly one line (PolyLine or "
                            f"PolyLineZ with one part), found {len(shapes)} shape(s); give "
                            "each line its own obstacle")
    s = shapes[0]
    xy = np.asarray(s.points, float)[:, :2]
    z = np.asarray(s.z, float) if s.shapeType == 13 else None
    slope = None
    if "slope" in names:
        slope = records[0][names.index("slope")]
        if slope is not None and not (isinstance(slope, (int, float)) and 0 < slope <= 90):
            raise ScenarioError(f"{what}: {path.name}: the 'slope' attribute must be a number "
                                f"in (0, 90] degrees, not {slope!r}")
    line = Line(xy, z, None if slope is None else float(slope))
    check_vertices(line.xy, what)
    if z is not None and not np.isfinite(z).all():
        raise ScenarioError(f"{what}: {path.name}: the z (crest elevation) must be finite")
    return line


def face_slopes(o, file_slope):
    """The faces' slopes (upstream, downstream) of wall obstacle ``o``: its own, else the
    file's 'slope' attribute, else 90 (vertical)."""
    slope = file_slope if file_slope is not None else 90.0
    return (o.upstream_slope_deg if o.upstream_slope_deg is not None else slope,
            o.downstream_slope_deg if o.downstream_slope_deg is not None else slope)


def check_vertices(xy, what):
    if len(xy) < 2 or not np.isfinite(xy).all():
        raise ScenarioError(f"{what}: a wall needs at least 2 points with finite coordinates")
    if (np.hypot(*np.diff(xy, axis=0).T) <= 0).any():
        raise ScenarioError(f"{what}: two consecutive points of the wall's line coincide")


class WallShape:
    """The wall of the module docstring over a ground (ground.py)."""

    def __init__(self, line: Line, height, crest_thickness, upstream_deg, downstream_deg,
                 ground, what):
        self.xy, self.ground, self.what = line.xy, ground, what
        self.height = height
        self.crest_z = None if height is not None else line.crest_z
        self.c = 0.5 * crest_thickness
        self.beta = np.radians([upstream_deg, downstream_deg])  # left, right
        self.vertical = np.array([upstream_deg, downstream_deg]) >= _VERTICAL_DEG
        seg = np.diff(self.xy, axis=0)
        self.seg_len = np.hypot(seg[:, 0], seg[:, 1])
        self.t = seg / self.seg_len[:, None]
        self.s0 = np.concatenate([[0.0], np.cumsum(self.seg_len)])  # arclength at vertices

    def frame(self, xy):
        """Signed offset from the line, arclength of the nearest point, crest elevation there,
        and whether the point is beside the line (not beyond its square ends)."""
        best = np.full(len(xy), np.inf)
        seg = np.zeros(len(xy), np.int64)
        along = np.zeros(len(xy))
        side = np.zeros(len(xy))
        for i in range(len(self.seg_len)):  # a loop over segments, vectorised over points
            rel = xy - self.xy[i]
            u = rel @ self.t[i]
            uc = np.clip(u, 0.0, self.seg_len[i])
            d = np.hypot(rel[:, 0] - uc * self.t[i, 0], rel[:, 1] - uc * self.t[i, 1])
            better = d < best
            best[better], seg[better], along[better] = d[better], i, u[better]
            side[better] = (rel[better] @ np.array([-self.t[i, 1], self.t[i, 0]]))
        last = len(self.seg_len) - 1
        beside = ~(((seg == 0) & (along < 0)) | ((seg == last) & (along > self.seg_len[last])))
        uc = np.clip(along, 0.0, self.seg_len[seg])
        s = self.s0[seg] + uc
        offset = np.where(side < 0, -best, best)
        if self.crest_z is not None:
            zc = np.interp(s, self.s0, self.crest_z)
        else:
            foot = self.xy[seg] + uc[:, None] * self.t[seg]
            zc = self.ground.elevation(foot, self.what) + self.height
        return offset, s, zc, beside

    def top(self, offset, zc, beside):
        excess = np.maximum(np.abs(offset) - self.c, 0.0)
        left = offset > 0
        vertical = np.where(left, self.vertical[0], self.vertical[1])
        tan = np.tan(np.where(left, self.beta[0], self.beta[1]))
        drop = np.where(vertical, np.where(excess > 0, np.inf, 0.0), excess * tan)
        return np.where(beside, zc - drop, -np.inf)

    def inside(self, points):
        """Whether points lie in the wall's body (its foundation included)."""
        xy = points[:, :2]
        offset, _, zc, beside = self.frame(xy)
        top = self.top(offset, zc, beside)
        zg = self.ground.elevation(xy, self.what)
        z = points[:, 2]
        return (top > zg) & (z <= top) & (z >= zg - self.ground.foundation(xy))

    def _half_width_bound(self):
        """A first guess of how far from the line the wall's foot can lie."""
        zg = self.ground.elevation(self.xy, self.what)
        rise = (self.height if self.crest_z is None else float(np.max(self.crest_z - zg)))
        l0 = self.ground.l0
        if self.vertical.all():
            return self.c + 2 * l0
        shallowest = min(np.tan(b) for b, v in zip(self.beta, self.vertical) if not v)
        return self.c + 2 * l0 + 2 * max(rise, l0) / shallowest

    def _open_ends(self):
        """Whether each end face (first, last point) is exposed: not against the ground's
        walls (on the chute, a wall reaching a side wall ends in it)."""
        h = 0.25 * self.ground.l0
        ends = np.array([self.xy[0] - h * self.t[0], self.xy[-1] + h * self.t[-1]])
        probe = np.column_stack([ends, self.ground.elevation(ends, self.what) + h])
        return ~self.ground.solid(probe)

    def particles(self, l0, inner, layers):
        reach = self._half_width_bound()
        for _ in range(12):  # widen the search until the foot lies inside it
            lo, hi = self.xy.min(axis=0) - reach, self.xy.max(axis=0) + reach
            cols = self.ground.columns(lo, hi)
            offset, s, zc, beside = self.frame(cols)
            near = beside & (np.abs(offset) <= reach)
            cols, offset, s, zc, beside = cols[near], offset[near], s[near], zc[near], beside[near]
            top = self.top(offset, zc, beside)
            zg = self.ground.elevation(cols, self.what)
            up = top > zg
            if not (up & (np.abs(offset) > reach - 1.5 * l0)).any():
                break
            reach *= 2
        if not up.any():
            raise ScenarioError(f"{self.what}: the crest is nowhere above the ground (is z the "
                                "crest elevation, and in the DEM's system?)")
        cols, offset, s, zc, top, zg = cols[up], offset[up], s[up], zc[up], top[up], zg[up]
        col, z = levels(zg - self.ground.foundation(cols), top, l0)
        pts = np.column_stack([cols[col], z])
        o, zc = offset[col], zc[col]
        ends = zip((s[col], self.s0[-1] - s[col]), self._open_ends())
        dist = [zc - z] + [d for d, exposed in ends if exposed]
        for sign, beta in ((1.0, self.beta[0]), (-1.0, self.beta[1])):
            dist.append((zc - z) * np.cos(beta) - (sign * o - self.c) * np.sin(beta))
        return finish(pts, np.min(dist, axis=0), self.ground, l0, inner, layers, self.what)

    # -- as surface-wall bodies (walls/geometry.py)
    def _crest_at(self, s):
        """Crest elevation at arclength ``s`` along the line."""
        if self.crest_z is not None:
            return np.interp(s, self.s0, self.crest_z)
        seg = np.clip(np.searchsorted(self.s0, s, side="right") - 1, 0, len(self.seg_len) - 1)
        foot = self.xy[seg] + (s - self.s0[seg])[:, None] * self.t[seg]
        return self.ground.elevation(foot, self.what) + self.height

    def _pieces(self, i, tolerance):
        """Arclengths that split segment ``i`` into pieces along which the crest is straight
        to within ``tolerance`` (a PolyLineZ's crest is straight between its vertices; a
        crest at height_m above the terrain follows the terrain)."""
        a, b = self.s0[i], self.s0[i + 1]
        if self.crest_z is not None:
            return [a, b]
        cuts = [a, b]
        for _ in range(10):  # bisect the pieces whose crest bends more than the tolerance
            new = [cuts[0]]
            for lo, hi in zip(cuts[:-1], cuts[1:]):
                s = np.linspace(lo, hi, max(3, int(np.ceil((hi - lo) / tolerance)) + 1))
                z = self._crest_at(s)
                straight = z[0] + (z[-1] - z[0]) * (s - lo) / (hi - lo)
                if np.abs(z - straight).max() > tolerance and hi - lo > 2 * tolerance:
                    new.append(0.5 * (lo + hi))
                new.append(hi)
            if len(new) == len(cuts):
                break
            cuts = new
        return cuts

    def bodies(self, tag: int, name: str, bottom: float) -> list:
        """The wall as convex polytopes (the surface wall model): one per straight piece of
        the crest, under the crest plane, behind the two face planes (module docstring:
        (z_c - z) cos(beta) >= (+-o - c) sin(beta), with z_c linear along the piece),
        between the piece's ends and above ``bottom`` (m, below the ground under the wall:
        the union with the terrain's body hides what lies under the ground); and one at each
        bend (:meth:`_joint`). The line's own two ends are cut square."""
        from ..walls.geometry import polytope

        out = []
        for i in range(len(self.seg_len)):
            t = self.t[i]
            left = np.array([-t[1], t[0]])
            cuts = self._pieces(i, 0.25 * self.ground.l0)
            zc = self._crest_at(np.array(cuts))
            for j, (s_lo, s_hi) in enumerate(zip(cuts[:-1], cuts[1:])):
                a = self.xy[i] + (s_lo - self.s0[i]) * t  # the piece's start on the line
                length = s_hi - s_lo
                slope = (zc[j + 1] - zc[j]) / length
                # local frame: s = (x - a).t, o = (x - a).left; rows (n_x, n_y, n_z, c)
                planes = [[-slope * t[0], -slope * t[1], 1.0, zc[j] - slope * (a @ t)],
                          [-t[0], -t[1], 0.0, -(a @ t)],
                          [t[0], t[1], 0.0, length + a @ t],
                          [0.0, 0.0, -1.0, -bottom]]
                for side, beta in ((left, self.beta[0]), (-left, self.beta[1])):
                    planes.append(self._face(side, beta, slope, t, a, zc[j]))
                out.append(polytope(planes, tag, name))
        for v in range(1, len(self.seg_len)):
            joint = self._joint(v, bottom)
            if joint is not None:
                out.append(polytope(joint, tag, name))
        return out

    def _face(self, side, beta, slope, t, a, za):
        """The plane (n_x, n_y, n_z, c) of the face on ``side`` (a unit vector across the
        line) of a piece starting at ``a`` with crest za + slope s along ``t``."""
        sb, cb = np.sin(beta), np.cos(beta)
        nxy = sb * side - slope * cb * t
        return [nxy[0], nxy[1], cb, self.c * sb + za * cb + nxy @ a]

    def _joint(self, vertex: int, bottom: float):
        """The planes of the body that closes the outer side of the bend at ``vertex``: the
        wedge beyond the end of the piece before it and before the start of the piece after
        it, under the vertex's crest elevation (level) and behind both outer faces. The
        particle model's join there is round (the nearest point of the line is the vertex);
        this one is mitred, a little more solid near the tip. None where the line is
        straight."""
        ta, tb = self.t[vertex - 1], self.t[vertex]
        turn = ta[0] * tb[1] - ta[1] * tb[0]  # > 0: the line bends to the left
        if abs(turn) < 1e-9 and ta @ tb > 0:
            return None
        v = self.xy[vertex]
        zv = float(self._crest_at(np.array([self.s0[vertex]]))[0])
        outer, beta = (-1.0, self.beta[1]) if turn > 0 else (1.0, self.beta[0])
        planes = [[-ta[0], -ta[1], 0.0, -(ta @ v)], [tb[0], tb[1], 0.0, tb @ v],
                  [0.0, 0.0, 1.0, zv], [0.0, 0.0, -1.0, -bottom]]
        for t in (ta, tb):
            side = outer * np.array([-t[1], t[0]])
            planes.append(self._face(side, beta, 0.0, t, v, zv))
        return planes
