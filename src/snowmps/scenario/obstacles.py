"""Obstacle particles from parameters: stakes, notched boards, boxes (on the flat runout).

Obstacles are solid wall particles on the chute's lattice (x, y, z at (i + 1/2) l0 from the
runout's bed z = 0): the outer ``inner`` layers (within inner l0 of the obstacle's surface)
are inner-wall particles, the rest dummy walls. ``wall_depth`` is the distance to the surface
(at least l0/2), for the mirrored no-slip condition. Every particle is tagged with the
obstacle's index, so results can report the force on each named obstacle.
"""

from __future__ import annotations

import numpy as np

from ..state import Kind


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
