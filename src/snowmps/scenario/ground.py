"""What a solid obstacle (wall, mesh, box on a DEM) stands on: the chute's runout or a DEM.

An obstacle is filled with lattice particles column by column: columns at the ground's lattice
(x, y) positions, particles at heights z = (k + 1/2) l0. Two grounds:

* :class:`ChuteGround`: the flat runout, bed z = 0, x, y at (i + 1/2) l0 from the chute's
  origin (the lattice of the other chute obstacles). The bed's wall layers stay under the
  obstacle, so obstacles start at z > 0; they are clipped to the clear width 0 < y < W (the
  side walls take over beyond) and must stand on the runout, x1 <= x < x_end.
* :class:`DemGround`: the DEM's bilinear surface; columns on the lattice of the terrain's
  extent (xmin + (i + 1/2) l0, continued beyond it). Obstacles reach down into the terrain
  to the wall-layer depth (``layers`` l0 along the normal, ``layers`` l0 / n_z vertically),
  replacing the terrain's wall particles under them, so that no gap opens between the
  Cartesian obstacle and the terrain-following walls. They must lie inside the extent, where
  the terrain has walls.

A particle's *depth* is its distance to the surface the snow can touch: above the ground, its
distance to the obstacle's own exposed surface; below the ground, its depth under it along the
normal, (z_ground - z) n_z. Below the ground that is a lower bound (every exposed point, of the
ground or of the obstacle, lies at or above the ground's plane), exact beside the obstacle's
foot, and the depth the terrain's wall layers it replaces would have had.
"""

from __future__ import annotations

import numpy as np

from ..state import Kind
from .errors import ScenarioError


def _axis(lo, hi, origin, l0):
    """Lattice positions origin + (i + 1/2) l0 in [lo, hi]."""
    i0 = np.ceil((lo - origin) / l0 - 0.5 - 1e-9)
    i1 = np.floor((hi - origin) / l0 - 0.5 + 1e-9)
    return origin + (np.arange(i0, i1 + 1) + 0.5) * l0


def grid_columns(xs, ys):
    """The (x, y) of a grid of columns, x-major (the grid's shape is (len(xs), len(ys)))."""
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    return np.column_stack([gx.ravel(), gy.ravel()])


def expand(counts):
    """For ranges of the given lengths laid end to end: (range index, offset in range)."""
    which = np.repeat(np.arange(len(counts)), counts)
    return which, np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)


def levels(zlo, zhi, l0):
    """Lattice heights (k + 1/2) l0 within [zlo, zhi] of each column: (column index, z)."""
    k0 = np.ceil(np.asarray(zlo) / l0 - 0.5 - 1e-9)
    k1 = np.floor(np.asarray(zhi) / l0 - 0.5 + 1e-9)
    n = np.where(np.isfinite(k0) & np.isfinite(k1), np.maximum(k1 - k0 + 1, 0), 0).astype(np.int64)
    col, offset = expand(n)
    return col, (k0[col] + offset + 0.5) * l0


class ChuteGround:
    """The chute's flat runout as the ground of obstacles (see the module docstring)."""

    def __init__(self, width, x1, x_end, l0):
        self.width, self.x1, self.x_end, self.l0 = width, x1, x_end, l0
        self.crs = None

    def axes(self, lo, hi):
        return _axis(lo[0], hi[0], 0.0, self.l0), _axis(lo[1], hi[1], 0.0, self.l0)

    def columns(self, lo, hi):
        return grid_columns(*self.axes(lo, hi))

    def elevation(self, xy, what):
        return np.zeros(len(xy))

    def foundation(self, xy):
        return np.zeros(len(xy))  # the bed's own wall layers carry the obstacle

    def depth_below(self, points):
        return np.full(len(points), np.inf)

    def solid(self, points):
        """Points in a wall: under the bed, beside the channel or beyond the end wall."""
        x, y, z = points.T
        return (z < 0) | (y < 0) | (y > self.width) | (x >= self.x_end)

    def allowed(self, points):
        return (points[:, 2] > 0) & (points[:, 1] > 0) & (points[:, 1] < self.width)

    def check(self, points, what):
        x = points[:, 0]
        if x.min() < self.x1 or x.max() >= self.x_end:
            raise ScenarioError(f"{what}: reaches x = {x.min():.4g} to {x.max():.4g} m, but "
                                f"must stand on the runout, in [{self.x1:.4g}, "
                                f"{self.x_end:.4g}) m")


class DemGround:
    """A DEM's surface as the ground of obstacles (see the module docstring)."""

    def __init__(self, surface, extent, l0, layers, crs=None):
        self.surface, self.extent, self.l0, self.layers = surface, extent, l0, layers
        self.crs = crs

    def axes(self, lo, hi):
        xmin, _, ymin, _ = self.extent
        return _axis(lo[0], hi[0], xmin, self.l0), _axis(lo[1], hi[1], ymin, self.l0)

    def columns(self, lo, hi):
        return grid_columns(*self.axes(lo, hi))

    def elevation(self, xy, what):
        z = self.surface.elevation(xy[:, 0], xy[:, 1])
        if np.isnan(z).any():
            bad = xy[np.flatnonzero(np.isnan(z))[0]]
            raise ScenarioError(f"{what}: the DEM has no elevation at x = {bad[0]:.2f}, "
                                f"y = {bad[1]:.2f} m (outside the grid or a nodata hole)")
        return z

    def _nz(self, xy):
        nz = self.surface.normal(xy[:, 0], xy[:, 1], 0.5 * self.l0)[:, 2]
        return np.where(np.isfinite(nz), nz, 1.0)  # at the DEM's edge: as if flat

    def foundation(self, xy):
        """How far (vertically) bases reach below the surface: the wall layers' depth."""
        return self.layers * self.l0 / self._nz(xy)

    def depth_below(self, points):
        z = self.surface.elevation(points[:, 0], points[:, 1])
        d = (z - points[:, 2]) * self._nz(points[:, :2])
        return np.where(np.isfinite(d) & (d > 0), d, np.inf)

    def solid(self, points):
        z = self.surface.elevation(points[:, 0], points[:, 1])
        return np.isfinite(z) & (points[:, 2] < z)

    def allowed(self, points):
        return np.ones(len(points), bool)

    def check(self, points, what):
        xmin, xmax, ymin, ymax = self.extent
        lo, hi = points[:, :2].min(axis=0), points[:, :2].max(axis=0)
        if lo[0] < xmin or hi[0] > xmax or lo[1] < ymin or hi[1] > ymax:
            raise ScenarioError(f"{what}: reaches x = [{lo[0]:.1f}, {hi[0]:.1f}], y = "
                                f"[{lo[1]:.1f}, {hi[1]:.1f}] m, outside terrain.extent_m "
                                f"{list(self.extent)}, where the terrain has no walls; "
                                "enlarge the extent")


def finish(points, d_own, ground, l0, inner, layers, what):
    """Obstacle particles from lattice points inside it and their distance to its own exposed
    surface: the depth of the module docstring; particles at least ``layers`` l0 deep are
    dropped (no snow particle can see them: the layers in front of them complete every
    neighbourhood, geometry.wall_layers_needed); the first ``inner`` l0 are inner walls.
    Returns positions, kinds and wall depths (at least l0/2, for the mirrored no-slip walls)."""
    below = ground.depth_below(points)
    depth = np.where(np.isfinite(below), below, d_own)
    keep = (depth < layers * l0 - 1e-9) & ground.allowed(points)
    p, depth = points[keep], depth[keep]
    if not len(p):
        raise ScenarioError(f"{what}: smaller than one particle spacing ({l0} m) above the "
                            "ground; make it larger or the spacing finer")
    ground.check(p, what)
    kind = np.where(depth < inner * l0, Kind.INNER_WALL, Kind.DUMMY_WALL).astype(np.int8)
    return p, kind, np.maximum(depth, 0.5 * l0)
