"""Coulomb friction at the bed (``[snow] bed_friction = "coulomb"``; docs/rheology.md, "Thin
snow").

With the default ``"yield"`` the bed is a no-slip wall (the mirrored wall velocity of
physics/walls.py) and the snow's resistance there is its own yield stress, tau0 = c +
sigma tan(delta) in the first layer (Eq. 22 with the bed friction angle delta). That stress
acts through the regularised viscosity tau0 / gdot, with gdot taken from Eq. 4's smoothed
gradient, and on thin snow it neither holds a sheet below the friction angle nor lets a block
above it slide at the Coulomb rate (docs/rheology.md gives the measurements).

``"coulomb"`` takes the bed's resistance out of the viscous term and writes it as the
friction law of a block on a plane, as depth-averaged models do at their base (Savage &
Hutter 1989; RAMMS and AvaFrame's Coulomb term) and as SPH landslide models do at their
boundary particles:

* the walls are free slip in the viscous term and in Eq. 4's gradient: their particles
  (those with a wall depth) and the surface walls contribute nothing to the viscous pairs,
  the particle stress or the shear rate of any moving particle (``wall_factor`` is 0,
  physics/walls.py); erodible particles stay no-slip neighbours. Only the first layer
  touches the wall, but the wall's pairs reach 3 l0 into the snow, and a plug's viscosity on
  them would hold the second and third layers back;
* instead the wall pulls on each particle within l0 of a wall face (the **bed rows**) with
  the Coulomb friction |f| = tan(delta) sigma_b per unit of bed area, against its velocity,
  where sigma_b = max(p, p_ob) + rho (g . -n) l0/2 is the normal stress on the wall face:
  the larger of the solved pressure and the overburden of the snow above
  (physics/overburden.py), plus the half layer between the particle's centre and the face;
* per unit volume of a particle (its volume is l0 times its bed area) that is the
  deceleration tan(delta) sigma_b / (rho l0), applied implicitly in the backward-Euler
  viscous step as a drag k_i u_i with k_i = tan(delta) sigma_b / (rho l0 max(|u_i|, u_reg))
  (|u_i| the speed it enters the step with). It is the regularised Coulomb law, as Eq. 22
  regularises Bingham's: a particle faster than u_reg feels the full friction against its
  motion; a slower one is held by a drag that grows to tan(delta) sigma_b m / (rho l0^2) at
  rest, u_reg = l0 / m with m the Bingham law's stress growth coefficient (1000 s: 10 um/s
  at l0 = 1 cm). Being in the same implicit system as the snow above, the friction holds the
  whole column, not only the particle that touches the wall.

The drag k u uses the speed the particle enters the solve with, and so spends only
k |u_new| dt = tan(delta) sigma_b dt / (rho l0) |u_new| / |u| of the friction's impulse:
lagged, it lets a slab below its friction angle creep at a few g sin(theta) dt (measured: a
single layer on 20 deg with delta = 24 deg at a steady 0.02 m/s). What is left of the
impulse is spent after the solve on the particle itself, as the return mapping of a block on
a plane: a bed particle slower than what is left stops, a faster one loses that much speed
(:func:`spend_friction`). For a lone particle the two together are the exact backward-Euler
Coulomb step, u_new = u - min(|u|, tan(delta) sigma_b dt / (rho l0)) u / |u|.

**Stick and slip.** The bed rows are solved together with the snow above them, and a lagged
drag holds a row only partly within the solve: the row moves with the snow that pulls it,
and its left-over impulse then stops it after the solve, when the snow above has already
seen it moving. Measured on a sheet 3 layers thick, periodic along a 16 deg slope (delta =
phi = 24 deg, surface walls): the layers above slid over the stopped bed row at a steady
4 mm/s, resisted by 0.65 tau0 instead of the yield stress, because within the solve the bed
row moved at 0.35 of their speed. So the step makes the stick-slip decision of a Coulomb
contact for the coupled system (an active set): after the first solve, the bed rows that
their friction can stop (:func:`stuck_rows`) are held by the drag of a row at rest,
tan(delta) sigma_b / (rho u_reg), and the system is solved again; a held row that the snow
pulls faster than u_reg, so harder than tan(delta) sigma_b, slips for the rest of the step
(:func:`holds`). At most :data:`STICK_PASSES` extra solves; the matrix is assembled once.

The friction opposes the particle's whole velocity; a bed particle's velocity normal to the
bed is the pressure's (no penetration) and about zero. Erodible snow under the avalanche
keeps the yield stress: bed rows are those within l0 of a wall.
"""

from __future__ import annotations

import numpy as np

BED_FRICTIONS = ("yield", "coulomb")
STICK_PASSES = 3  # solves after the first one for the stick-slip decision (docstring)


def bed_rows(moving: np.ndarray, gap: np.ndarray, spacing: float) -> np.ndarray:
    """The moving particles whose centre lies within l0 of a wall face."""
    return moving & (gap < spacing)


def slip_gap(gap: np.ndarray, rows: np.ndarray) -> np.ndarray:
    """The wall gaps with ``rows`` marked free slip (-inf: ``wall_factor`` gives 0)."""
    return np.where(rows, -np.inf, gap)


def bed_load(pressure, overburden, normal_gravity, density: float, spacing: float):
    """sigma_b (Pa): the normal stress on the wall face under each particle (docstring)."""
    return np.maximum(pressure, overburden) + 0.5 * density * normal_gravity * spacing


def friction_deceleration(load, tan_delta: float, density: float, spacing: float):
    """tan(delta) sigma_b / (rho l0) (m/s^2): the friction per unit mass of a bed particle."""
    return tan_delta * load / (density * spacing)


def regularising_speed(spacing: float, stress_growth: float) -> float:
    """u_reg = l0 / m (m/s): below it the friction is a drag that vanishes with the speed."""
    return spacing / stress_growth


def friction_rate(deceleration, speed, spacing: float, stress_growth: float) -> np.ndarray:
    """k (1/s) of the implicit drag k u: tan(delta) sigma_b / (rho l0 max(|u|, u_reg)), from
    ``deceleration`` = :func:`friction_deceleration`."""
    return deceleration / np.maximum(speed, regularising_speed(spacing, stress_growth))


def spend_friction(velocity, bed, drag_rate, deceleration, dt: float) -> np.ndarray:
    """The velocity after the friction impulse left over by the implicit drag (docstring):
    per bed particle, ``deceleration * dt`` less the drag's ``drag_rate * |u| * dt`` is taken
    off its speed, down to zero. ``deceleration`` (m/s^2): tan(delta) sigma_b / (rho l0)."""
    out = velocity.copy()
    rows = np.flatnonzero(bed)
    u = velocity[rows]
    speed = np.linalg.norm(u, axis=1)
    left = np.maximum(deceleration[rows] * dt - drag_rate[rows] * speed * dt, 0.0)
    keep = np.where(speed > left, 1.0 - left / np.maximum(speed, 1e-300), 0.0)
    out[rows] = u * keep[:, None]
    return out


def stuck_rows(velocity, bed, drag_rate, deceleration, dt: float) -> np.ndarray:
    """The bed rows that :func:`spend_friction` would stop: speed at most what the friction's
    impulse leaves after the drag ``drag_rate`` of the solve."""
    speed = np.linalg.norm(velocity, axis=1)
    left = np.maximum(deceleration * dt - drag_rate * speed * dt, 0.0)
    return bed & (speed <= left)


def holds(velocity, spacing: float, stress_growth: float) -> np.ndarray:
    """Whether the drag of a row at rest, k = tan(delta) sigma_b / (rho u_reg), holds a row
    with at most its friction: speed at most u_reg (:func:`regularising_speed`)."""
    return np.linalg.norm(velocity, axis=1) <= regularising_speed(spacing, stress_growth)
