"""The lab chute of the scenarios: a slope with a flat runout, extruded across its width.

The bed profile (x-z plane) runs from a vertical back wall at x = 0 down the slope, along the
flat runout and up a vertical end wall (:func:`snowmps.geometry.profile_bed_2d`). In 3D it is
extruded over y in [0, W) and closed by side walls: the bed's profile sheet, from the deepest
bed layer up to the side-wall height, repeated at y = -(k + 1/2) l0 and W + (k + 1/2) l0.
"""

from __future__ import annotations

import numpy as np

from ..geometry import offset_layers, profile_bed_2d, profile_surface_2d
from ..state import Kind


def chute_profile(slope_deg, slope_length, runout_length, wall_height):
    a = np.radians(slope_deg)
    x1, z0 = slope_length * np.cos(a), slope_length * np.sin(a)
    xs = [0.0, 0.0, x1]
    zs = [z0 + wall_height, z0, 0.0]
    if runout_length > 0:
        xs.append(x1 + runout_length)
        zs.append(0.0)
    xs.append(xs[-1])
    zs.append(wall_height)
    return np.array(xs), np.array(zs)


def _across(points2d_or3d, width, spacing, dim):
    """Copies of x-z points at every lattice y across [0, width) (3D) or y = 0 (2D)."""
    if dim == 2:
        return points2d_or3d
    ys = (np.arange(int(round(width / spacing))) + 0.5) * spacing
    n = len(points2d_or3d)
    out = np.repeat(points2d_or3d, len(ys), axis=0)
    out[:, 1] = np.tile(ys, n)
    return out


def chute_walls(xs, zs, width, spacing, dim, layers, inner, wall_height):
    """Bed (and in 3D side) wall particles: positions, kinds, depths (m)."""
    bed, kind, depth = profile_bed_2d(xs, zs, spacing, layers, inner)
    reps = 1 if dim == 2 else int(round(width / spacing))
    pos = [_across(bed, width, spacing, dim)]
    kinds = [np.repeat(kind, reps)]
    depths = [np.repeat(depth, reps)]
    if dim == 3:
        surface, normal = profile_surface_2d(xs, zs, spacing)
        offsets = [-(k + 0.5) * spacing for k in range(layers)][::-1]
        offsets += [(k + 0.5) * spacing for k in range(int(np.ceil(wall_height / spacing)))]
        sheet, off = offset_layers(surface, normal, offsets)
        below = np.maximum(-off, 0.0)
        for k in range(layers):
            dy = (k + 0.5) * spacing
            d = np.sqrt(dy**2 + below**2)
            for y in (-dy, width + dy):
                p = sheet.copy()
                p[:, 1] = y
                pos.append(p)
                depths.append(d)
                kinds.append(np.where(np.maximum(dy, below) < inner * spacing, Kind.INNER_WALL,
                                      Kind.DUMMY_WALL).astype(np.int8))
    return np.vstack(pos), np.concatenate(kinds), np.concatenate(depths)


def chute_geometry(xs, zs, width, dim, margin):
    """The chute's walls as surfaces (walls/geometry.profile): the bed profile's segments and,
    in 3D, the side walls as half-spaces (they reach above the side-wall height: snow that
    would fly over the particle walls' top stays in)."""
    from ..walls.geometry import profile

    return profile(xs, zs, dim, width, margin)
