"""Snow rheology: the effective viscosity eta' of Saito et al. (2012), Eqs. 20-22 and Fig. 4.

Named models (``Rheology.name``):

``newtonian``
    eta' = eta (water; the engine's validation cases).
``bingham``
    The "Bingham-only" model of the paper: the regularised Bingham law of Eq. 22's first
    branch, eta' = eta + tau0 (1 - exp(-m gdot)) / gdot, for every shear rate gdot. The
    stress eta' gdot tends to eta gdot + tau0 (Eq. 20) once m gdot >> 1, and eta' stays
    finite, eta + m tau0, at gdot = 0 (Papanastasiou 1987 regularisation).
``bingham_dilatant``
    Eq. 22: the regularised Bingham law up to the switching shear rate gdot0, and the
    dilatant law tau = k gdot^2 (Eq. 21), i.e. eta' = k gdot, above it. The paper gives no k;
    by default k is chosen per particle so that the stress is continuous at gdot0,
    k = (eta gdot0 + tau0 (1 - exp(-m gdot0))) / gdot0^2 (then eta' is continuous too).

The critical stress is the Mohr-Coulomb reading of "adhesive force" and "inner friction
angle" (docs/rheology.md): tau0 = c + max(p, 0) tan(phi), with p the particle's pressure.

The shear rate is the second invariant gdot = sqrt(2 D:D) of the strain rate
D = (grad u + grad u^T) / 2, with grad u from Eq. 4 applied to each velocity component; in
simple shear u_x = G z it gives gdot = |G|.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from ..operators import displacement, given, share, weight
from ..params import Settings, param
from .bed import BED_FRICTIONS
from .walls import wall_factor

RHEOLOGIES = ("newtonian", "bingham", "bingham_dilatant")
NORMAL_STRESSES = ("pressure", "overburden")


@dataclass(frozen=True)
class Rheology(Settings):
    """A constitutive law by name with its parameters (SI units).

    The plastic (or Newtonian) viscosity eta is the model's ``density * kinematic_viscosity``.
    """

    name: str = param("newtonian", "constitutive law: 'bingham' is the paper's Bingham-only "
                      "model, 'bingham_dilatant' Eq. 22", choices=RHEOLOGIES, key="rheology",
                      label="rheology")
    adhesive_force: float = param(0.0, "adhesive force c in tau0 = c + p tan(phi)", unit="Pa",
                                  lo=0.0, key="adhesive_force_pa")
    friction_angle_deg: float = param(0.0, "inner friction angle phi", unit="degrees", lo=0.0,
                                      hi=90.0, hi_open=True)
    # m of Eq. 22 (docs/rheology.md: creep rate <~ 1/m)
    stress_growth: float = param(1000.0, "stress growth coefficient m of Eq. 22", unit="s",
                                 lo=0.0, lo_open=True, key="stress_growth_s")
    switching_shear_rate: float = param(10.0, "switching shear rate gdot0 of Eqs. 21-22 (not "
                                        "given by the paper)", unit="1/s", lo=0.0,
                                        lo_open=True, key="switching_shear_rate_1_s")
    dilatant_coefficient: float | None = param(None, "k of Eq. 21; omitted: continuous stress "
                                               "at the switch", unit="Pa s^2", lo=0.0,
                                               lo_open=True, optional=True,
                                               key="dilatant_coefficient_pa_s2")
    normal_stress: str = param("pressure", "normal stress sigma in tau0 = c + sigma tan(phi): "
                               "'pressure' the solved pressure (the paper), 'overburden' at "
                               "least the weight of the snow above (physics/overburden.py)",
                               choices=NORMAL_STRESSES)
    bed_friction_angle_deg: float | None = param(None, "friction angle delta of the snow in "
                                                 "contact with a wall (within l0 of it); "
                                                 "omitted: phi", unit="degrees", lo=0.0,
                                                 hi=90.0, hi_open=True, optional=True)
    bed_friction: str = param("yield", "the bed's resistance: 'yield' the snow's own yield "
                              "stress at a no-slip wall, 'coulomb' a Coulomb friction "
                              "tan(delta) sigma_b at a free-slip wall (physics/bed.py)",
                              choices=BED_FRICTIONS)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.friction_angle_deg == 0 and self.bed_friction_angle_deg not in (None, 0.0):
            raise ValueError("bed_friction_angle_deg: a bed friction angle other than the inner "
                             "one needs friction_angle_deg > 0 (the bed scales tan(phi))")

    @property
    def tan_delta(self) -> float:
        """tan of the bed friction angle delta (phi when omitted)."""
        delta = self.bed_friction_angle_deg
        return self.tan_phi if delta is None else math.tan(math.radians(delta))

    @property
    def bed_ratio(self) -> float:
        """tan(delta) / tan(phi): the factor on sigma for snow in contact with a wall."""
        delta = self.bed_friction_angle_deg
        if delta is None or delta == self.friction_angle_deg:
            return 1.0
        return math.tan(math.radians(delta)) / self.tan_phi

    @property
    def is_newtonian(self) -> bool:
        """True when eta' = eta everywhere (also a Bingham law with c = 0 and phi = 0 and no
        dilatant branch)."""
        return self.name == "newtonian" or (
            self.name == "bingham" and self.adhesive_force == 0.0
            and self.friction_angle_deg == 0.0)

    @property
    def tan_phi(self) -> float:
        return math.tan(math.radians(self.friction_angle_deg))

    def viscosity(self, shear_rate, pressure, eta: float) -> np.ndarray:
        """eta' (Pa s) for arrays of shear rate (1/s) and pressure (Pa)."""
        shear_rate = np.ascontiguousarray(shear_rate, dtype=np.float64)
        pressure = np.ascontiguousarray(pressure, dtype=np.float64)
        if self.name == "newtonian":
            return np.full(shear_rate.shape, float(eta))
        return effective_viscosity(shear_rate, pressure, self.law_parameters(eta))

    def law_parameters(self, eta: float) -> np.ndarray:
        """(eta, c, tan phi, m, gdot0, k) for the kernels: gdot0 = inf without a dilatant
        branch, k = -1 when derived from continuity; c = phi = 0 for ``newtonian``."""
        if self.name == "newtonian":
            return np.array([float(eta), 0.0, 0.0, 1.0, np.inf, -1.0])
        gdot0 = self.switching_shear_rate if self.name == "bingham_dilatant" else np.inf
        k = -1.0 if self.dilatant_coefficient is None else float(self.dilatant_coefficient)
        return np.array([float(eta), self.adhesive_force, self.tan_phi, self.stress_growth,
                         gdot0, k])

    def stress(self, shear_rate, pressure, eta: float) -> np.ndarray:
        """tau = eta' gdot (Pa): the constitutive law of Fig. 4."""
        return self.viscosity(shear_rate, pressure, eta) * np.asarray(shear_rate, float)


@nb.njit(inline="always")
def _bingham(gdot, eta, tau0, m):
    """Eq. 22, first branch; (1 - exp(-m gdot)) / gdot -> m as gdot -> 0 (expm1 keeps it
    exact for small m gdot)."""
    if gdot * m < 1e-12:
        return eta + tau0 * m
    return eta - tau0 * math.expm1(-m * gdot) / gdot


@nb.njit(inline="always")
def law_viscosity(gdot, pressure, law):
    """Eq. 22 for one state, with tau0 = c + max(p, 0) tan(phi); ``law`` is
    :meth:`Rheology.law_parameters`: (eta, c, tan phi, m, gdot0, k). ``gdot0 = inf`` gives the
    Bingham-only law; ``k < 0`` derives k from continuity of the stress at gdot0."""
    eta, cohesion, tan_phi, m, gdot0, k = law[0], law[1], law[2], law[3], law[4], law[5]
    tau0 = cohesion + max(pressure, 0.0) * tan_phi
    g = abs(gdot)
    if g <= gdot0:
        return _bingham(g, eta, tau0, m)
    if k < 0.0:
        k = _bingham(gdot0, eta, tau0, m) / gdot0
    return k * g


@nb.njit(parallel=True, cache=True)
def effective_viscosity(shear_rate, pressure, law):
    """Eq. 22 per particle (``law`` as in :func:`law_viscosity`)."""
    n = shear_rate.shape[0]
    out = np.empty(n)
    for i in nb.prange(n):
        out[i] = law_viscosity(shear_rate[i], pressure[i], law)
    return out


@nb.njit(parallel=True, cache=True)
def shear_rate(position, velocity, indptr, indices, rows, re, n0, dim, wall_depth, gap,
               beta_max, period, volume, wall_s):
    """gdot_i = sqrt(2 D:D) with grad u from Eq. 4 (every neighbour within r_e counts; wall
    particles with a depth carry the mirrored no-slip velocity of physics/viscosity.py, others
    their own, normally zero, velocity). ``wall_s`` (n, 3): the surface walls' sum
    sum_k omega beta_k w r / r^2 (walls/stamps.py), whose velocity -(beta_k - 1) u_i gives
    grad u_a its part -u_i,a wall_s (empty, operators.absent: no surface walls)."""
    n = position.shape[0]
    out = np.zeros(n)
    rows_on = np.flatnonzero(rows)  # balanced threads (see operators.py)
    for slot in nb.prange(rows_on.shape[0]):
        i = rows_on[slot]
        # g_ab = d u_a / d x_b (Eq. 4 per velocity component), scaled by d/n0 below
        gxx = gxy = gxz = gyx = gyy = gyz = gzx = gzy = gzz = 0.0
        for kk in range(indptr[i], indptr[i + 1]):
            j = indices[kk]
            dx, dy, dz = displacement(position, i, j, period)
            r2 = dx * dx + dy * dy + dz * dz
            r = np.sqrt(r2)
            if r >= re:
                continue
            f = weight(r, re) * share(volume, j) / r2
            b = wall_factor(gap[i], wall_depth[j], beta_max)
            ux = (velocity[j, 0] - b * velocity[i, 0]) * f
            uy = (velocity[j, 1] - b * velocity[i, 1]) * f
            uz = (velocity[j, 2] - b * velocity[i, 2]) * f
            gxx += ux * dx
            gxy += ux * dy
            gxz += ux * dz
            gyx += uy * dx
            gyy += uy * dy
            gyz += uy * dz
            gzx += uz * dx
            gzy += uz * dy
            gzz += uz * dz
        if given(wall_s):
            sx, sy, sz = wall_s[i, 0], wall_s[i, 1], wall_s[i, 2]
            ux, uy, uz = velocity[i, 0], velocity[i, 1], velocity[i, 2]
            gxx -= ux * sx
            gxy -= ux * sy
            gxz -= ux * sz
            gyx -= uy * sx
            gyy -= uy * sy
            gyz -= uy * sz
            gzx -= uz * sx
            gzy -= uz * sy
            gzz -= uz * sz
        c = dim / n0
        dxy = 0.5 * (gxy + gyx)
        dxz = 0.5 * (gxz + gzx)
        dyz = 0.5 * (gyz + gzy)
        dd = gxx * gxx + gyy * gyy + gzz * gzz + 2.0 * (dxy * dxy + dxz * dxz + dyz * dyz)
        out[i] = c * np.sqrt(2.0 * dd)
    return out
