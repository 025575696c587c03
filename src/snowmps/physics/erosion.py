"""Erosion and deposition: the transitions of Saito et al. (2012), Eq. 23 and Fig. 5.

Because gravity is explicit, MPS snow never comes to rest by itself; a moving particle that
satisfies the deposition condition becomes an erodible particle (fixed, in the pressure
solve like an inner wall), and an erodible particle that satisfies the erosion condition
becomes a moving particle again (with zero velocity: it is entrained from rest).

Eq. 23 compares "the particle pressure p" with the critical stress tau0. Read literally with
the rheology's tau0 = c + p tan(phi) it is self-referential (p > c / (1 - tan phi): a 0.25 m
cover at 320 kg/m^3 would erode under its own weight, and with c = 0 only free-surface
particles could deposit). Nor can the constitutive stress eta' gdot stand for p: in a yielded
Bingham element it equals that element's own tau0 plus eta gdot, never the driving stress, and
in slow snow it is dominated by particle-scale velocity noise (measured: median gdot 7.8 1/s at
a median speed of 0.08 m/s in a spreading deposit). The reading used here is Mohr-Coulomb
with p as the load (docs/erosion.md): the snow above a bed particle presses on it with p and
shears it with p tan(theta), theta the local bed slope, against the strength
tau0 = c + p tan(phi), p at least the weight of half a particle layer (the Dirichlet p = 0 of
a free-surface particle understates its load):

erosion     an erodible particle in contact with flowing snow (a moving neighbour within
            ``contact_distance`` at least ``erosion_speed`` fast, 0.1 m/s: snow creeping over a
            deposit does not tear it apart, which made deposits and erosion alternate every
            step on the flanks of a resting pile, 40,000 transitions in 4 s; the deposition
            speed itself is too high, since the basal layer of an avalanche moves slower than
            0.5 m/s against the no-slip cover) is entrained when p (tan(theta) - tan(phi)) > c, with p its own
            pressure. The load includes the flow's dynamic pressure, so a faster or
            thicker avalanche erodes more ("entrained mass grows with the flowing mass's
            pressure"); a cover under resting snow on a slope flatter than the Mohr-Coulomb
            threshold is never eroded.
deposition  a moving particle deposits when
            * it is slow: |u| < ``deposition_speed`` (0.5 m/s, Eq. 23);
            * it could rest there: p (tan(theta) - tan(phi)) <= c (snow without cohesion
              never deposits on a slope steeper than phi);
            * it rests on the bed: a wall or erodible particle within ``contact_distance``
              lies below it (within ``support_cone_deg`` of gravity) -- the paper's erodible
              particles "which deposit on the inner-wall particles"; a deposit grows layer
              by layer, each resting on the one below;
            * it has flowed: it has moved faster than the deposition speed since the start
              (``ParticleState.mobilised``), so snow that is merely slow at the moment of
              release does not freeze in place.

``rule = "paper"`` (``[erosion] rule``) is Eq. 23 as printed instead, for comparison: a moving
particle deposits when |u| < ``deposition_speed`` and p <= tau0, an erodible particle erodes
when p > tau0, tau0 = c + p tan(phi) from its solved pressure p; no support, contact, flowing
history, bed slope or minimum load (docs/erosion.md gives what each rule does on the
validations).

The local slope theta comes from the bed direction b = sum_k w(r_ik) (r_k - r_i) / r_ik^2 over
the fixed neighbours k (walls and erodible particles) within r_e: cos(theta) = b.g / (|b| |g|).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from ..operators import displacement, given
from ..params import Settings, flag, param
from ..state import Kind

RULES = ("paper", "supported")  # Eq. 23 as printed; the reading above (the default)

MOVING = int(Kind.MOVING)  # plain ints: compile-time constants in the kernel
INNER_WALL = int(Kind.INNER_WALL)
ERODIBLE = int(Kind.ERODIBLE)


@dataclass(frozen=True)
class ErosionDeposition(Settings):
    """The switch and thresholds of Eq. 23 (the strength comes from the rheology's c, phi)."""

    enabled: bool = flag(False, "false: the paper's model without erosion-deposition")
    rule: str = param("supported", "'supported': Mohr-Coulomb load with support, contact and "
                      "flowing history (docs/erosion.md); 'paper': Eq. 23 as printed, p > tau0 "
                      "erodes, p <= tau0 below the deposition speed deposits",
                      choices=RULES)
    deposition_speed: float = param(0.5, "Eq. 23's speed below which snow deposits", unit="m/s",
                                    lo=0.0, lo_open=True, key="deposition_speed_m_s")
    erosion_speed: float = param(0.1, "speed of the snow in contact needed to erode",
                                 unit="m/s", lo=0.0, key="erosion_speed_m_s")
    contact_distance: float = param(1.5, "neighbours closer than this are in contact",
                                    unit="l0", lo=1.0, hi=3.0, key="contact_distance_l0")
    support_cone_deg: float = param(60.0, "half-angle around gravity in which a deposit's "
                                    "support must lie", unit="degrees", lo=0.0, lo_open=True,
                                    hi=90.0)


@nb.njit(inline="always")
def _slope_tangent(position, kind, indptr, indices, i, down, re, period, wall_bed):
    """tan(theta) of the bed under particle i from its fixed neighbours within re and the
    surface walls' ``wall_bed`` (inf for an overhang or a vertical wall, -1 without either)."""
    bx = by = bz = 0.0
    if given(wall_bed):
        bx, by, bz = wall_bed[i, 0], wall_bed[i, 1], wall_bed[i, 2]
    for kk in range(indptr[i], indptr[i + 1]):
        j = indices[kk]
        if kind[j] == MOVING:
            continue
        dx, dy, dz = displacement(position, i, j, period)
        r2 = dx * dx + dy * dy + dz * dz
        r = math.sqrt(r2)
        if r < re:
            f = (re / r - 1.0) / r2
            bx += f * dx
            by += f * dy
            bz += f * dz
    b = math.sqrt(bx * bx + by * by + bz * bz)
    if b == 0.0:
        return -1.0
    c = (bx * down[0] + by * down[1] + bz * down[2]) / b
    if c <= 1e-12:
        return np.inf
    return math.sqrt(max(0.0, 1.0 - c * c)) / c


@nb.njit(parallel=True, cache=True)
def transitions(position, velocity, kind, pressure, mobilised, indptr, indices, down, re,
                contact, cos_cone, cohesion, tan_phi, deposition_speed, erosion_speed, min_load,
                period, wall_support, wall_bed, as_printed):
    """Masks (deposit, erode) of Eq. 23 for this step (see the module docstring).

    ``down`` is the unit vector of gravity, ``re`` the radius for the bed direction (m),
    ``contact`` the contact distance (m), ``cos_cone`` the cosine of the support cone,
    ``min_load`` the smallest load p counted (Pa): rho |g| l0 / 2, the weight of half a
    particle layer, which a free-surface particle's Dirichlet p = 0 leaves out.
    ``wall_support`` (bool) and ``wall_bed`` ((n, 3), sum w r / r^2): what the surface walls
    add to the support and to the bed direction (walls/surface.py); empty
    (operators.absent): particle walls.
    ``as_printed``: Eq. 23 as printed (``rule = "paper"``), p against c + p tan(phi) alone."""
    n = position.shape[0]
    deposit = np.zeros(n, dtype=np.bool_)
    erode = np.zeros(n, dtype=np.bool_)
    v2 = deposition_speed * deposition_speed
    e2 = erosion_speed * erosion_speed
    for i in nb.prange(n):
        k = kind[i]
        if as_printed:
            p = pressure[i]
            strong = p <= cohesion + p * tan_phi
            if k == MOVING:
                speed2 = velocity[i, 0] ** 2 + velocity[i, 1] ** 2 + velocity[i, 2] ** 2
                deposit[i] = strong and speed2 < v2
            elif k == ERODIBLE:
                erode[i] = not strong
            continue
        if k == MOVING:
            speed2 = velocity[i, 0] ** 2 + velocity[i, 1] ** 2 + velocity[i, 2] ** 2
            if not mobilised[i] or speed2 >= v2:
                continue
            supported = False
            if given(wall_support):
                supported = wall_support[i]
            for kk in range(indptr[i], indptr[i + 1]):
                j = indices[kk]
                if kind[j] != INNER_WALL and kind[j] != ERODIBLE:
                    continue
                dx, dy, dz = displacement(position, i, j, period)
                r = math.sqrt(dx * dx + dy * dy + dz * dz)
                if r < contact and dx * down[0] + dy * down[1] + dz * down[2] > cos_cone * r:
                    supported = True
                    break
            if not supported:
                continue
            t = _slope_tangent(position, kind, indptr, indices, i, down, re, period, wall_bed)
            if max(pressure[i], min_load) * (t - tan_phi) <= cohesion:
                deposit[i] = True
        elif k == ERODIBLE:
            touched = False
            for kk in range(indptr[i], indptr[i + 1]):
                j = indices[kk]
                if kind[j] != MOVING:
                    continue
                sj = velocity[j, 0] ** 2 + velocity[j, 1] ** 2 + velocity[j, 2] ** 2
                if sj < e2:
                    continue
                dx, dy, dz = displacement(position, i, j, period)
                if dx * dx + dy * dy + dz * dz < contact * contact:
                    touched = True
                    break
            if not touched:
                continue
            t = _slope_tangent(position, kind, indptr, indices, i, down, re, period, wall_bed)
            if max(pressure[i], min_load) * (t - tan_phi) > cohesion:
                erode[i] = True
    return deposit, erode


def apply_transitions(state, deposit: np.ndarray, erode: np.ndarray) -> None:
    """Moving -> erodible (at rest) and erodible -> moving (from rest), in place."""
    state.kind[deposit] = ERODIBLE
    state.velocity[deposit] = 0.0
    state.kind[erode] = MOVING
    state.velocity[erode] = 0.0
