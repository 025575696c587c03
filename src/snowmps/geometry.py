"""Particle placement on the l0 lattice: fluid blocks and tanks with layered walls.

Fluid particles sit at cell centres, (i + 1/2) l0 from the inner face of the container, so the
fluid of a block [0, L] occupies exactly L / l0 lattice cells and its "height" H is the block's.
Walls are further lattice layers beyond the inner faces (Saito et al. 2012, Fig. 2): the first
``inner_layers`` are inner-wall particles (pressure solved), the rest dummy walls.
"""

from __future__ import annotations

import numpy as np

from .state import Kind


def wall_layers_needed(radius_density: float, radius_laplacian: float, inner_layers: int) -> int:
    """Wall thickness (layers) so that no particle sees a truncated neighbourhood: the deepest
    inner-wall particle, at depth (inner - 1/2) l0, needs every layer within r_e for its
    number density (else it would pass for free surface), and fluid at l0/2 from the face
    needs every layer within r_e,lap for the viscous Laplacian."""
    deepest = inner_layers - 0.5 + radius_density
    return int(max(np.floor(deepest + 0.5 - 1e-9), np.floor(radius_laplacian - 1e-9)))


def inner_wall_layers_needed(radius_density: float) -> int:
    """Inner-wall layers so that fluid at l0/2 from the wall face sees no dummy particle within
    r_e: the pressure gradient (Eq. 4) then has a pressure on every neighbour. A dummy
    neighbour (no pressure) would be missing from Eq. 4 and leave a net force towards the
    wall that drives a spurious circulation in a still tank (measured: docs/numerics.md)."""
    return max(1, int(np.floor(radius_density - 0.5 + 0.5 - 1e-9)))


def wall_layout(discretisation) -> tuple[int, int]:
    """(inner layers, all layers) of particle walls for the kernel radii of
    ``discretisation`` (settings.Discretisation)."""
    inner = inner_wall_layers_needed(discretisation.radius_density)
    return inner, wall_layers_needed(discretisation.radius_density,
                                     discretisation.radius_laplacian, inner)


def _axis(lo: float, hi: float, spacing: float) -> np.ndarray:
    n = int(round((hi - lo) / spacing))
    return lo + (np.arange(n) + 0.5) * spacing


def lattice_block(lo, hi, spacing: float, dim: int) -> np.ndarray:
    """Lattice points filling the box [lo, hi) (x, y, z); in 2D the y range is ignored."""
    xs = _axis(lo[0], hi[0], spacing)
    zs = _axis(lo[2], hi[2], spacing)
    ys = _axis(lo[1], hi[1], spacing) if dim == 3 else np.array([0.0])
    g = np.meshgrid(xs, ys, zs, indexing="ij")
    return np.column_stack([c.ravel() for c in g])


def tank_walls(lo, hi, spacing: float, dim: int, layers: int, inner_layers: int = 1,
               open_top: bool = True, with_depth: bool = False, periodic_y: bool = False):
    """Walls around the box [lo, hi]: positions and kinds, ``layers`` thick.

    The top is open when ``open_top``: side walls then end at hi[2]. With ``with_depth`` a
    third array gives each wall particle's distance (m) to the box, the wall depth the
    mirrored no-slip condition needs (physics/viscosity.py). With ``periodic_y`` (3D) there
    are no walls across y: the walls span exactly [lo[1], hi[1]) in y and continue across a
    periodic boundary there, as the 2D walls do in their plane.
    """
    if not 1 <= inner_layers <= layers:
        raise ValueError("need 1 <= inner_layers <= layers")
    t = layers * spacing
    lo = np.asarray(lo, float)
    hi = np.asarray(hi, float)
    outer_lo = lo - t
    outer_hi = hi + t
    if open_top:
        outer_hi[2] = hi[2]
    no_y_walls = dim == 2 or periodic_y
    if no_y_walls:
        outer_lo[1], outer_hi[1] = lo[1], hi[1]
    pts = lattice_block(outer_lo, outer_hi, spacing, dim)
    # depth beyond the inner box in layers (Chebyshev distance, 0 inside)
    below = np.maximum(lo - pts, 0.0)
    above = np.maximum(pts - hi, 0.0)
    depth_axis = np.maximum(below, above) / spacing + 0.5
    if no_y_walls:
        depth_axis[:, 1] = 0.0
    depth = np.where(depth_axis > 0.5, np.round(depth_axis), 0).max(axis=1)
    keep = depth >= 1
    pts, depth = pts[keep], depth[keep]
    kind = np.where(depth <= inner_layers, Kind.INNER_WALL, Kind.DUMMY_WALL).astype(np.int8)
    if with_depth:
        gap = np.maximum(lo - pts, 0.0) + np.maximum(pts - hi, 0.0)
        if no_y_walls:
            gap[:, 1] = 0.0
        return pts, kind, np.sqrt((gap**2).sum(axis=1))
    return pts, kind


def periodic_slab_walls(x_length: float, y_width: float, z_face: float, spacing: float, dim: int,
                        layers: int, inner_layers: int, below: bool = True):
    """Wall layers under (``below``) or over the plane z = ``z_face``, spanning exactly
    [0, x_length) x [0, y_width): a bed (or lid) that continues seamlessly across periodic
    boundaries in x (and y). Returns positions, kinds and depths below the face (m)."""
    t = layers * spacing
    lo = [0.0, 0.0, z_face - t] if below else [0.0, 0.0, z_face]
    hi = [x_length, y_width, z_face] if below else [x_length, y_width, z_face + t]
    pts = lattice_block(lo, hi, spacing, dim)
    depth = np.round(np.abs(pts[:, 2] - z_face) / spacing + 0.5)
    kind = np.where(depth <= inner_layers, Kind.INNER_WALL, Kind.DUMMY_WALL).astype(np.int8)
    return pts, kind, np.abs(pts[:, 2] - z_face)


def profile_surface_2d(xs, zs, spacing: float):
    """Points every l0 along a 2D polyline profile (starting l0/2 from its first vertex) and
    their unit normals, pointing to the left of the direction of travel (up for a profile
    running in +x). Returns (points (n, 2) as x, z; normals (n, 2))."""
    xs = np.asarray(xs, float)
    zs = np.asarray(zs, float)
    seg = np.diff(np.column_stack([xs, zs]), axis=0)
    seg_len = np.hypot(seg[:, 0], seg[:, 1])
    if (seg_len <= 0).any():
        raise ValueError("bed profile vertices must be distinct")
    cum = np.concatenate([[0.0], np.cumsum(seg_len)])
    s = np.arange(0.5 * spacing, cum[-1], spacing)
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
    t = seg[k] / seg_len[k, None]
    surface = np.column_stack([xs[k], zs[k]]) + t * (s - cum[k])[:, None]
    return surface, np.column_stack([-t[:, 1], t[:, 0]])


def offset_layers(surface, normal, offsets):
    """Copies of the surface points moved by each offset (m) along the normal, as 3D (y = 0)
    points with the offset of each; points closer than l0/2 to an earlier one are dropped
    (the crowded side of a bend)."""
    pts = np.vstack([surface + d * normal for d in offsets])
    off = np.repeat(np.asarray(offsets, float), len(surface))
    spacing = abs(offsets[1] - offsets[0]) if len(offsets) > 1 else 2 * abs(offsets[0])
    keep = thin_out(pts, 0.5 * spacing)
    return np.column_stack([pts[keep, 0], np.zeros(keep.sum()), pts[keep, 1]]), off[keep]


def profile_bed_2d(xs, zs, spacing: float, layers: int, inner_layers: int):
    """Wall layers under a 2D bed profile z(x) given as a polyline (x-z plane, y = 0).

    Surface points are spaced l0 along the profile (:func:`profile_surface_2d`); layer k
    (k = 0, 1, ...) lies (k + 1/2) l0 below the surface along the local normal, the first
    ``inner_layers`` as inner-wall particles, the rest dummy walls. Where layers of two
    segments crowd (a bend) particles closer than 0.5 l0 to an earlier one are dropped; on
    the other side of a bend the layers fan out. Returns positions, kinds and depths (m).
    """
    surface, normal = profile_surface_2d(xs, zs, spacing)
    pts, off = offset_layers(surface, normal, [-(k + 0.5) * spacing for k in range(layers)])
    depth = -off
    kind = np.where(depth < inner_layers * spacing, Kind.INNER_WALL,
                    Kind.DUMMY_WALL).astype(np.int8)
    return pts, kind, depth


def profile_cover_2d(xs, zs, spacing: float, thickness: float, x_range=None):
    """An erodible snow cover ``thickness`` m thick (measured normal to the bed) on a 2D bed
    profile: layers (k + 1/2) l0 above the surface, k < round(thickness / l0), optionally only
    where ``x_range[0] <= x < x_range[1]``. Returns positions."""
    n = int(round(thickness / spacing))
    if n < 1:
        raise ValueError(f"cover thickness {thickness} m is less than one particle spacing "
                         f"({spacing} m)")
    surface, normal = profile_surface_2d(xs, zs, spacing)
    pts, _ = offset_layers(surface, normal, [(k + 0.5) * spacing for k in range(n)])
    if x_range is not None:
        pts = pts[(pts[:, 0] >= x_range[0]) & (pts[:, 0] < x_range[1])]
    return pts


def profile_layer_2d(xs, zs, spacing: float, offset: float):
    """One layer of points ``offset`` m above a 2D bed profile along its normal, in order along
    the bed (points crowding closer than l0/2 on the inside of a bend dropped). Returns
    positions (n, 3), y = 0."""
    surface, normal = profile_surface_2d(xs, zs, spacing)
    pts = surface + offset * normal
    keep = thin_out(pts, 0.5 * spacing)
    return np.column_stack([pts[keep, 0], np.zeros(keep.sum()), pts[keep, 1]])


def thin_out(points: np.ndarray, distance: float) -> np.ndarray:
    """Mask keeping each point unless it is closer than ``distance`` to an earlier kept one."""
    from scipy.spatial import cKDTree

    tree = cKDTree(points)
    keep = np.ones(len(points), dtype=bool)
    for i, j in sorted(tree.query_pairs(distance)):
        if keep[i] and keep[j]:
            keep[j] = False
    return keep


def rotated_block(origin, length: float, height: float, angle_deg: float, spacing: float):
    """2D lattice block ``length`` x ``height`` resting on a line through ``origin`` (x, z)
    inclined by ``angle_deg`` (descending in +x for a positive angle): particles at
    ((i + 1/2) l0, (k + 1/2) l0) in the slope's frame."""
    a = np.radians(angle_deg)
    t = np.array([np.cos(a), -np.sin(a)])
    n = np.array([np.sin(a), np.cos(a)])
    i = np.arange(int(round(length / spacing))) + 0.5
    k = np.arange(int(round(height / spacing))) + 0.5
    ii, kk = np.meshgrid(i, k, indexing="ij")
    p = np.asarray(origin, float)[None, :] + spacing * (ii.ravel()[:, None] * t
                                                         + kk.ravel()[:, None] * n)
    return np.column_stack([p[:, 0], np.zeros(len(p)), p[:, 1]])



def refine_wall_face(state, spacing: float, dim: int, period_lo=None, period_length=None):
    """Saito et al. (2012), Fig. 3: wall particles placed closer to each other against leakage.

    The wall layer facing the snow (inner walls less than l0 deep) gets a particle midway
    between every two of its particles about l0 apart and, in 3D, one at the centre of every
    face square (the midpoint of its diagonals): the face is then the l0/2 lattice, with no gap
    a snow particle of the collision diameter (0.5 l0) could pass through.

    The added particles are *guards*: dummy-wall particles with no volume
    (``relative_volume`` 0), so they take part in the collision and dynamic-stabilisation
    pushes (which act on every neighbour) but in none of the MPS sums (Eqs. 4, 5, 7), and
    carry no pressure. Measured reasons (docs/numerics.md, "Dense wall face"): added particles
    with a full volume raise n beside the wall by ~30 % and a still tank blows up at once;
    with a volume of 2^-(d-1) each (the face's volume shared out) n is right to 0.2 % but
    Eq. 4 loses the lattice symmetry it relies on, and the water column beside a side wall
    slides up it (kinetic energy 20x the plain layout's after 1 s).

    A candidate point is kept only where a deeper wall particle lies within 1.3 l0 (so it is
    on the face, not across an inside corner of the container, where it would stand in the
    fluid), not on an existing particle, and once. On curved terrain, face squares with
    diagonals sheared beyond 1.5 l0 get no centre guard.

    Returns a new state with the guards appended (wall depth: the mean of the pair's, so the
    no-slip mirror sees the same face; obstacle tag: the pair's common tag, else none).
    """
    from scipy.spatial import cKDTree

    from .operators import wrap_positions
    from .state import PER_PARTICLE_SCALARS, ParticleState

    l0 = spacing
    depth = state.wall_depth
    face = (state.kind == Kind.INNER_WALL) & (depth > 0.0) & (depth < l0)
    deeper = np.isin(state.kind, (Kind.INNER_WALL, Kind.DUMMY_WALL)) & (depth >= l0)
    if not face.any():
        raise ValueError("wall refinement (Fig. 3) needs wall particles with a wall depth; "
                         "this case's walls have none")
    length = np.zeros(3) if period_length is None else np.asarray(period_length, float)
    lo = np.zeros(3) if period_lo is None else np.asarray(period_lo, float)
    periodic = length > 0
    safe = np.where(periodic, length, 1.0)
    pts = state.position

    def shift(p):  # into [0, L) on periodic axes, as cKDTree's box wants; open axes as they are
        q = np.ascontiguousarray(p - np.where(periodic, lo, 0.0))
        wrap_positions(q, np.zeros(3), length, np.ones(len(q), dtype=np.bool_))
        return q

    def tree(p):  # boxsize 0: that axis does not wrap
        return cKDTree(shift(p), boxsize=length)

    fp = pts[face]
    pairs = tree(fp).query_pairs(1.5 * l0, output_type="ndarray")
    d = fp[pairs[:, 1]] - fp[pairs[:, 0]]
    d = np.where(periodic, d - length * np.round(d / safe), d)  # minimum image
    r = np.linalg.norm(d, axis=1)
    use = (r > 0.75 * l0) & (r < (1.5 if dim == 3 else 1.2) * l0)
    pairs, d = pairs[use], d[use]
    cand = fp[pairs[:, 0]] + 0.5 * d
    # (np.mod can give lo + L for a hair below lo)
    wrap_positions(cand, lo, length, np.ones(len(cand), dtype=np.bool_))
    on_face = np.isfinite(tree(pts[deeper]).query(shift(cand),
                                                  distance_upper_bound=1.3 * l0)[0])
    free = ~np.isfinite(tree(pts).query(shift(cand), distance_upper_bound=0.25 * l0)[0])
    cand, pairs = cand[on_face & free], pairs[on_face & free]
    if len(cand):  # a square's two diagonals share their midpoint: keep the first
        first = np.ones(len(cand), dtype=bool)
        first[tree(cand).query_pairs(0.25 * l0, output_type="ndarray")[:, 1]] = False
        cand, pairs = cand[first], pairs[first]
    face_ids = np.flatnonzero(face)
    a, b = face_ids[pairs[:, 0]], face_ids[pairs[:, 1]]
    guards = ParticleState.from_positions(
        cand, np.full(len(cand), Kind.DUMMY_WALL, dtype=np.int8), 0.5 * (depth[a] + depth[b]))
    guards.particle_id += int(state.particle_id.max()) + 1
    guards.tag = np.where(state.tag[a] == state.tag[b], state.tag[a], -1).astype(np.int16)
    guards.relative_volume = np.zeros(len(cand))
    names = ("position", "velocity", "kind") + PER_PARTICLE_SCALARS
    return ParticleState(**{k: np.ascontiguousarray(np.concatenate([getattr(state, k),
                                                                    getattr(guards, k)]))
                            for k in names})
