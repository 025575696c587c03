"""What the walls add to a particle's MPS sums, from the distance to the wall surface.

For a particle i within reach of a body, the wall is a lattice of virtual wall points stamped
under the body's surface, aligned with the particle (its foot point on the surface) and with
the local normal n: points at x_i + a l0 e1 + b l0 e2 - (phi_i + (c + 1/2) l0) n for integer
a, b and c >= 0 (b = 0 in 2D), the layers of the particle walls of the paper's Fig. 2 put
under the true surface wherever the particle is (grid-stamping on a polygon, G-StoP: Shin &
Park; the wall weight functions of Harada, Koshizuka & Shimazaki 2008 are its sums for a
plane). Each point counts with a volume share omega = clip(1/2 - phi(y)/l0, 0, 1): 1 for
points deep in the solid, fractional within l0/2 of a curved or finite surface (a stake's
side, a board's edge), so the sums change continuously as a particle moves. Where several
bodies are in reach (an inside corner, the foot of a stake), a point of one body's stamp is
kept only if that body *claims* it: among the bodies containing the point, the one whose
surface is nearest (if none contains it, the nearest body): every part of the solid is
counted once, by the stamp of the surface it belongs to.

The sums for one particle (:data:`COLUMNS`), with r = y - x_i, w_e of r_e (Eq. 3), w_l of
r_e,lap and w_s of the shear-rate radius:

=============  =====================================================  ====================
column         sum over the virtual points                            used by
=============  =====================================================  ====================
``n``          omega w_e                                              Eq. 7
``count``      omega [r < r_e], points not above the particle         Eq. 19's guard
``g``          omega w_e r / r^2                                      div u (wall at rest),
                                                                      bed direction, forces
``m``          omega w_e r r^T / r^2 (xx, xy, xz, yy, yz, zz)         corrected gradient
``hg``         omega w_e (p_k - p_i) r / r^2                          grad p (Eq. 4)
``hl``         omega w_l (p_k - p_i)                                  Eq. 18's wall term
``b``          omega w_l beta_k                                       no-slip viscous term
``s``          omega w_s beta_k r / r^2                               no-slip velocity
                                                                      gradient
``gap``        the distance to the nearest wall surface               no-slip, contacts
``normal``     its outward normal                                     contacts, erosion
=============  =====================================================  ====================

The wall's pressure is the particle's own, continued into the wall,
p_k = p_i + rho (g.n)(n.r) + G_t.r, so the walls add no unknown to the pressure equation
(a Neumann condition, as the hydrostatic wall pressure of Adami, Hu & Adams 2012). Across the
surface the gradient is the hydrostatic rho g.n; along it G_t = rho g_b,t, the tangential
part of the gravity normal to the bed, g_b = (g.n_b) n_b with n_b the normal of the nearest
surface that faces up (within 60 deg of -g; the vertical where none is in reach): the
pressure of a layer on a bed is hydrostatic along the bed's normal, whatever the slope,
since the shear carries the weight's component along the slope. So along a vertical tank
wall G_t = rho g, along the side walls of a chute G_t = rho g cos(theta) n_b, along the bed
itself G_t = 0. (A lagged G_t from the last pressure gradient was tried and let a corner
particle's gradient oscillate and grow; the projection's condition dp/dn = rho/dt u*.n
instead of the hydrostatic one made the floor pressure of a still tank swing step to step by
6 %: the second layer's own small velocity set the gradient at the wall.) The dynamic load of
snow driven into a wall comes instead from the divergence of the source term
(stages/pressure.py). The wall's velocity is the mirrored
no-slip velocity -(depth_k / gap_i) u_i of physics/walls.py, beta_k = min(beta_max,
1 + depth_k / gap_i) (Morris, Fox & Zhu 1997).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from ..operators import weight
from .geometry import body_distance

COLUMNS = {"n": 0, "count": 1, "g": slice(2, 5), "m": slice(5, 11), "hg": slice(11, 14),
           "hl": 14, "b": 15, "s": slice(16, 19), "gap": 19, "normal": slice(20, 23)}
WIDTH = 23
MAX_BODIES = 16  # bodies in reach of one particle


def wall_part(sums: np.ndarray | None, column: str):
    """One column (or block of columns, :data:`COLUMNS`) of the sums, contiguous; None when
    there are no sums (particle walls)."""
    if sums is None:
        return None
    return np.ascontiguousarray(sums[:, COLUMNS[column]])


def stamp_offsets(reach: float, spacing: float, dim: int) -> np.ndarray:
    """(a, b, c) of the half-lattice under a plane whose points can lie within ``reach`` of a
    particle above the plane (c >= 0; b = 0 in 2D)."""
    k = int(np.ceil(reach / spacing)) + 1
    side = np.arange(-k, k + 1)
    bs = side if dim == 3 else np.array([0])
    g = np.meshgrid(side, bs, np.arange(0, k + 1), indexing="ij")
    off = np.column_stack([a.ravel() for a in g]).astype(float)
    keep = off[:, 0] ** 2 + off[:, 1] ** 2 + (off[:, 2] + 0.5) ** 2 < (reach / spacing) ** 2
    return np.ascontiguousarray(off[keep])


@nb.njit(inline="always")
def _tangents(nx, ny, nz, dim):
    """Two unit vectors perpendicular to n (the first in the x-z plane in 2D), aligned with
    the lattice axes when n is."""
    if dim == 2:
        return nz, 0.0, -nx, 0.0, 0.0, 0.0
    ax, ay, az = abs(nx), abs(ny), abs(nz)
    if ax <= ay and ax <= az:
        ux, uy, uz = 1.0, 0.0, 0.0
    elif ay <= az:
        ux, uy, uz = 0.0, 1.0, 0.0
    else:
        ux, uy, uz = 0.0, 0.0, 1.0
    d = ux * nx + uy * ny + uz * nz
    ex, ey, ez = ux - d * nx, uy - d * ny, uz - d * nz
    e = np.sqrt(ex * ex + ey * ey + ez * ez)
    ex, ey, ez = ex / e, ey / e, ez / e
    return ex, ey, ez, ny * ez - nz * ey, nz * ex - nx * ez, nx * ey - ny * ex


@nb.njit(parallel=True, cache=True)
def wall_sums(position, rows, kinds, params, plane_ptr, planes, grid_ptr, grid_shape,
              grid_data, tags, offsets, spacing, dim, re_n, re_l, re_s, reach, rho,
              gravity, beta_max, tag_filter):
    """The sums of the module docstring for the particles in ``rows`` ((n, WIDTH); 0 and
    gap = inf for particles out of every body's reach). The wall's pressure is continued
    hydrostatically: rho g.n across the surface and rho times the tangential part of the
    bed-normal gravity along it; the sums hold p_k - p_i (the ``hg`` and ``hl`` columns), so
    p_i itself is added where they are used (module docstring).
    ``tag_filter`` >= -1 keeps only the points claimed by bodies of that tag (the forces on
    one obstacle); -2 keeps all."""
    n = position.shape[0]
    out = np.zeros((n, WIDTH))
    rows_on = np.flatnonzero(rows)
    floor = 1e-3 * spacing
    for slot in nb.prange(rows_on.shape[0]):
        _wall_row(rows_on[slot], out, position, kinds, params, plane_ptr, planes, grid_ptr,
                  grid_shape, grid_data, tags, offsets, spacing, dim, re_n, re_l, re_s, reach,
                  rho, gravity, beta_max, tag_filter, floor)
    return out


@nb.njit(cache=True)
def _wall_row(i, out, position, kinds, params, plane_ptr, planes, grid_ptr, grid_shape,
              grid_data, tags, offsets, spacing, dim, re_n, re_l, re_s, reach, rho, gravity,
              beta_max, tag_filter, floor):
    """Row i of :func:`wall_sums`: the threads' loop body as a plain function, which numba
    compiles once instead of twice (docs/performance.md, "Compile time")."""
    nb_bodies = kinds.shape[0]
    x, y, z = position[i, 0], position[i, 1], position[i, 2]
    near = np.empty(MAX_BODIES, np.int64)
    phis = np.empty(MAX_BODIES)
    normals = np.empty((MAX_BODIES, 3))
    m = 0
    gap = np.inf
    gnx = gny = 0.0
    gnz = 1.0
    for b in range(nb_bodies):
        phi, nx, ny, nz = body_distance(b, x, y, z, kinds, params, plane_ptr, planes,
                                        grid_ptr, grid_shape, grid_data)
        if phi < gap:
            gap, gnx, gny, gnz = phi, nx, ny, nz
        if phi < reach and m < MAX_BODIES:
            near[m] = b
            phis[m] = phi
            normals[m, 0], normals[m, 1], normals[m, 2] = nx, ny, nz
            m += 1
    out[i, 19] = gap
    out[i, 20], out[i, 21], out[i, 22] = gnx, gny, gnz
    if m == 0:
        return
    # the bed: the nearest surface in reach that faces up (within 60 deg of -g); the
    # pressure is hydrostatic along its normal. None: the vertical
    g2 = gravity[0] * gravity[0] + gravity[1] * gravity[1] + gravity[2] * gravity[2]
    gbx, gby, gbz = gravity[0], gravity[1], gravity[2]
    bed = -1
    for q in range(m):
        up = -(normals[q, 0] * gravity[0] + normals[q, 1] * gravity[1]
               + normals[q, 2] * gravity[2])
        if up * up >= 0.25 * g2 and up > 0.0 and (bed < 0 or phis[q] < phis[bed]):
            bed = q
    if bed >= 0:
        bx, by, bz = normals[bed, 0], normals[bed, 1], normals[bed, 2]
        c = gravity[0] * bx + gravity[1] * by + gravity[2] * bz
        gbx, gby, gbz = c * bx, c * by, c * bz
    acc = np.zeros(WIDTH)
    for q in range(m):
        b = near[q]
        nx, ny, nz = normals[q, 0], normals[q, 1], normals[q, 2]
        d_i = max(phis[q], floor)  # the particle's gap to this surface
        e1x, e1y, e1z, e2x, e2y, e2z = _tangents(nx, ny, nz, dim)
        gn = rho * (gravity[0] * nx + gravity[1] * ny + gravity[2] * nz)
        # along the surface: rho times the tangential part of the bed-normal gravity
        cn = gbx * nx + gby * ny + gbz * nz
        tx = rho * (gbx - cn * nx)
        ty = rho * (gby - cn * ny)
        tz = rho * (gbz - cn * nz)
        for o in range(offsets.shape[0]):
            a, bb, c = offsets[o, 0], offsets[o, 1], offsets[o, 2]
            depth = d_i + (c + 0.5) * spacing
            rx = (a * e1x + bb * e2x) * spacing - depth * nx
            ry = (a * e1y + bb * e2y) * spacing - depth * ny
            rz = (a * e1z + bb * e2z) * spacing - depth * nz
            r2 = rx * rx + ry * ry + rz * rz
            if r2 >= reach * reach or r2 == 0.0:
                continue
            px, py, pz = x + rx, y + ry, z + rz
            # the claim: the body whose surface is nearest among those containing the
            # point, else the nearest body
            own = -1
            own_phi = 0.0
            inside = False
            for qq in range(m):
                phi_c = body_distance(near[qq], px, py, pz, kinds, params, plane_ptr,
                                      planes, grid_ptr, grid_shape, grid_data)[0]
                if phi_c <= 0.0:
                    if not inside or phi_c > own_phi:
                        own, own_phi, inside = qq, phi_c, True
                elif not inside and (own < 0 or phi_c < own_phi):
                    own, own_phi = qq, phi_c
            if own != q:
                continue
            omega = min(max(0.5 - own_phi / spacing, 0.0), 1.0)
            if omega == 0.0:
                continue
            if tag_filter >= -1 and tags[b] != tag_filter:
                continue
            r = np.sqrt(r2)
            wn = weight(r, re_n) * omega
            wl = weight(r, re_l) * omega
            ws = weight(r, re_s) * omega
            beta = 1.0
            if own_phi < 0.0 and beta_max > 1.0:
                beta = min(beta_max, 1.0 - own_phi / d_i)
            dp = gn * (nx * rx + ny * ry + nz * rz) + tx * rx + ty * ry + tz * rz
            acc[0] += wn
            # the count of Eq. 19's guard: a wall above the particle does not stand in for
            # the snow that a free surface lacks
            if r < re_n and rx * gravity[0] + ry * gravity[1] + rz * gravity[2] >= 0.0:
                acc[1] += omega
            f = wn / r2
            acc[2] += f * rx
            acc[3] += f * ry
            acc[4] += f * rz
            acc[5] += f * rx * rx
            acc[6] += f * rx * ry
            acc[7] += f * rx * rz
            acc[8] += f * ry * ry
            acc[9] += f * ry * rz
            acc[10] += f * rz * rz
            acc[11] += f * dp * rx
            acc[12] += f * dp * ry
            acc[13] += f * dp * rz
            acc[14] += wl * dp
            acc[15] += wl * beta
            fs = ws * beta / r2
            acc[16] += fs * rx
            acc[17] += fs * ry
            acc[18] += fs * rz
    for k in range(19):
        out[i, k] = acc[k]
