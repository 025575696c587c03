"""Frozen model parameters: the numbers the step needs, grouped by concern, with the lattice
constants resolved.

Defaults follow Saito et al. (2012) and Koshizuka & Oka (1996) unless stated; where this
project chose a value by measurement, docs/numerics.md says how. The groups and every
parameter's range are declared once in :mod:`snowmps.settings`.

``MPSModel(dim=2, spacing=0.01, courant=0.1)`` names options directly: each option name
belongs to one group (``settings.option_groups``) and goes there; groups can also be given
whole (``time=TimeStepping(courant=0.1)``), and an option named beside its group changes that
field of it. ``model.with_options(courant=0.05)`` is a copy with some options changed.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, fields, replace

import numpy as np

from .operators import LatticeConstants, lattice_constants
from .physics.erosion import ErosionDeposition
from .physics.pressure import DEFAULT_RELAXATION  # noqa: F401  (re-exported)
from .physics.rheology import Rheology
from .physics.viscosity import explicit_limit
from .settings import (Discretisation, Material, Performance, PressureScheme, Solvers,
                       TimeStepping, ViscousScheme, WallSettings)

# model field -> its group class (the settings groups)
GROUPS = {"material": Material, "discretisation": Discretisation, "pressure": PressureScheme,
          "viscous": ViscousScheme, "time": TimeStepping, "solvers": Solvers,
          "performance": Performance, "walls": WallSettings}
# option name -> model field of its group
_OPTION_FIELD = {f.name: group_field for group_field, cls in GROUPS.items()
                 for f in fields(cls)}


@dataclass(frozen=True, init=False)
class MPSModel:
    dim: int
    spacing: float  # l0, m
    material: Material
    rheology: Rheology  # eta' of Eq. 22 (physics/rheology.py)
    erosion: ErosionDeposition  # Eq. 23 (physics/erosion.py)
    discretisation: Discretisation
    pressure: PressureScheme
    viscous: ViscousScheme
    time: TimeStepping
    solvers: Solvers
    performance: Performance
    walls: WallSettings
    # Periodic boundaries (minimum image, docs/numerics.md), part of a case's geometry: along
    # axis k with periodic_length[k] = L > 0 (m) the domain is [periodic_lo[k],
    # periodic_lo[k] + L) and wraps; 0 = not periodic. L must be at least 3 x (largest
    # radius + skin).
    periodic_lo: tuple
    periodic_length: tuple
    lattice_density: LatticeConstants = field(init=False)
    lattice_laplacian: LatticeConstants = field(init=False)
    lattice_shear_rate: LatticeConstants = field(init=False)

    def __init__(self, dim: int, spacing: float, *, rheology: Rheology | None = None,
                 erosion: ErosionDeposition | None = None, periodic_lo=(0.0, 0.0, 0.0),
                 periodic_length=(0.0, 0.0, 0.0), **options) -> None:
        groups = {name: options.pop(name, None) for name in GROUPS}
        changes: dict = {name: {} for name in GROUPS}
        for name, value in options.items():
            if name not in _OPTION_FIELD:
                raise ValueError(f"unknown model option {name!r}; valid: "
                                 f"{', '.join(sorted(_OPTION_FIELD))}")
            changes[_OPTION_FIELD[name]][name] = value
        for name, cls in GROUPS.items():
            group = groups[name]
            if group is not None and not isinstance(group, cls):
                raise ValueError(f"{name} must be a {cls.__name__}, got {type(group).__name__}")
            group = cls(**changes[name]) if group is None else replace(group, **changes[name])
            object.__setattr__(self, name, group)
        rheology = Rheology() if rheology is None else rheology
        erosion = ErosionDeposition() if erosion is None else erosion
        if not isinstance(rheology, Rheology):
            raise ValueError(f"rheology must be a Rheology, got {type(rheology).__name__}")
        if not isinstance(erosion, ErosionDeposition):
            raise ValueError("erosion must be an ErosionDeposition, "
                             f"got {type(erosion).__name__}")
        object.__setattr__(self, "rheology", rheology)
        object.__setattr__(self, "erosion", erosion)
        if dim not in (2, 3):
            raise ValueError(f"dim must be 2 or 3, got {dim}")
        if not (isinstance(spacing, (int, float)) and spacing > 0 and np.isfinite(spacing)):
            raise ValueError(f"spacing must be a finite number > 0 m, got {spacing}")
        object.__setattr__(self, "dim", int(dim))
        object.__setattr__(self, "spacing", float(spacing))
        for name, value in (("periodic_lo", periodic_lo), ("periodic_length", periodic_length)):
            try:
                value = tuple(float(v) for v in value)
            except (TypeError, ValueError):
                raise ValueError(f"{name} must be 3 numbers (m per axis), got {value!r}") from None
            if len(value) != 3 or not all(np.isfinite(value)):
                raise ValueError(f"{name} must be 3 finite numbers (m per axis), got {value!r}")
            object.__setattr__(self, name, value)
        if any(length < 0.0 for length in self.periodic_length):
            raise ValueError("periodic_length must be >= 0 m on every axis (0 = not periodic), "
                             f"got {self.periodic_length}")
        cutoff = self.neighbor_radius + self.performance.skin * self.spacing
        for k, length in enumerate(self.periodic_length):
            if length > 0.0 and np.floor(length / cutoff) < 3:
                raise ValueError(
                    f"periodic_length[{k}] = {length:g} m is too short: a periodic length must "
                    f"be at least 3 x (largest radius + skin) = {3 * cutoff:g} m")
        for name, radius in (("lattice_density", self.re_density),
                             ("lattice_laplacian", self.re_laplacian),
                             ("lattice_shear_rate", self.re_shear_rate)):
            object.__setattr__(self, name, lattice_constants(self.spacing, radius, self.dim))

    def with_options(self, **options) -> "MPSModel":
        """A copy with the named options (or groups, rheology, erosion) changed."""
        return replace(self, **options)

    @property
    def neighbor_radius(self) -> float:
        """The neighbour list's radius (m, without the skin): the largest distance any kernel
        of the step looks at (r_e, r_e,lap, the shear-rate radius, the collision and
        stabilisation distances, and the erosion contact distance when erosion is on)."""
        k, p = self.discretisation, self.pressure
        reach = [k.radius_density, k.radius_laplacian, k.radius_shear_rate,
                 p.collision_distance, p.dynamic_stabilisation]
        if self.erosion.enabled:
            reach.append(self.erosion.contact_distance)
        return max(reach) * self.spacing

    @property
    def particle_stress(self) -> bool:
        """True when the step writes the yield part of eta' as a particle stress
        (``viscous_form = "stress"`` with a non-Newtonian law; physics/stress.py)."""
        return self.viscous.viscous_form == "stress" and not self.rheology.is_newtonian

    @property
    def re_density(self) -> float:
        return self.discretisation.radius_density * self.spacing

    @property
    def re_shear_rate(self) -> float:
        return self.discretisation.radius_shear_rate * self.spacing

    @property
    def re_laplacian(self) -> float:
        return self.discretisation.radius_laplacian * self.spacing

    @property
    def law_parameters(self) -> np.ndarray:
        """The rheology's kernel parameters (physics/rheology.law_viscosity), eta = rho nu."""
        return self.rheology.law_parameters(self.dynamic_viscosity)

    @property
    def dynamic_viscosity(self) -> float:
        """eta = rho nu (Pa s): the Newtonian or plastic viscosity of Eqs. 20-22."""
        return self.material.dynamic_viscosity

    @property
    def particle_volume(self) -> float:
        """l0^d: m^3 in 3D, m^2 (per metre of width) in 2D."""
        return self.spacing**self.dim

    @property
    def particle_mass(self) -> float:
        return self.material.density * self.particle_volume

    @property
    def gravity_vector(self) -> np.ndarray:
        return np.array(self.material.gravity)

    @property
    def period(self) -> np.ndarray:
        """Box length per axis (m) for the kernels' ``period`` argument; 0 = not periodic."""
        return np.array(self.periodic_length, float)

    @property
    def periodic_origin(self) -> np.ndarray:
        """Lower corner of the periodic box (m), as an array (``periodic_lo``)."""
        return np.array(self.periodic_lo, float)

    @property
    def is_periodic(self) -> bool:
        return any(length > 0.0 for length in self.periodic_length)

    def stable_dt(self, max_speed: float, max_viscosity: float | None = None) -> float:
        """Largest dt allowed by the Courant, gravity and viscous limits and max_dt.

        * Courant: a particle travels at most C l0 in a step, |u|max dt <= C l0 (C = courant).
        * Gravity: dt <= C_g sqrt(l0 / |g|) (C_g = gravity_courant). In a still or slowly
          moving flow this is the limit that acts; C_g = 0.03 keeps a still tank still,
          0.06 lets surface particles rise by 0.7 l0 within 1.5 s, and the Courant limit alone
          (up to max_dt) gives pressure oscillations of 70 % of rho g H (docs/numerics.md).
          Only the body force counts: pressure, collision and stabilisation accelerations
          scale with 1/dt themselves, and a limit built on them drives dt towards zero.
        * Viscous, only with ``viscous_scheme="explicit"``: dt <= D l0^2 / nu'_max, with
          nu'_max = ``max_viscosity / rho`` (default: the Newtonian nu). With "auto" the step
          switches to the implicit solve whenever dt exceeds that limit, so it does not cap
          dt; "implicit" never does.
        """
        t = self.time
        dt = t.max_dt
        if max_speed > 0:
            dt = min(dt, t.courant * self.spacing / max_speed)
        g = float(np.linalg.norm(self.material.gravity))
        if g > 0:
            dt = min(dt, t.gravity_courant * np.sqrt(self.spacing / g))
        if self.viscous.viscous_scheme == "explicit":
            eta = self.dynamic_viscosity if max_viscosity is None else max_viscosity
            dt = min(dt, explicit_limit(eta, self.material.density, self.spacing,
                                        t.diffusion_number))
        return float(dt)

    def as_dict(self) -> dict:
        """Plain data of every setting, by group (``summary.json``'s ``model``)."""
        d = {"dim": self.dim, "spacing": self.spacing}
        for name in ("material", "rheology", "erosion", *list(GROUPS)[1:]):
            d[name] = asdict(getattr(self, name))
        d["periodic_lo"], d["periodic_length"] = self.periodic_lo, self.periodic_length
        for name in ("lattice_density", "lattice_laplacian", "lattice_shear_rate"):
            d[name] = asdict(getattr(self, name))
        return d
