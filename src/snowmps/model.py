"""Frozen model parameters: the numbers the step needs, with the lattice constants resolved.

Defaults follow Saito et al. (2012) and Koshizuka & Oka (1996) unless stated; where this
project chose a value by measurement, docs/numerics.md says how.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from .operators import LatticeConstants, lattice_constants
from .physics.pressure import GRADIENTS, SOURCE_TERMS, SURFACE_PRESSURES
from .physics.erosion import ErosionDeposition
from .physics.rheology import Rheology
from .physics.viscosity import PAIR_MEANS, VISCOUS_FORMS, VISCOUS_SCHEMES, explicit_limit
from .solvers.linear import SOLVERS


# the relaxation coefficient of each source term, as measured (docs/numerics.md, step 5)
DEFAULT_RELAXATION = {"tanaka-masunaga": 0.01, "koshizuka-oka": 0.2}

# (field, lowest, lowest allowed?, highest, highest allowed?, unit or meaning) for the numbers
# whose range a typing mistake could leave silently wrong; checked in MPSModel.__post_init__
_RANGES = (
    ("density", 0.0, False, np.inf, False, "kg/m^3"),
    ("courant", 0.0, False, 1.0, True, "(u dt / l0)"),
    ("gravity_courant", 0.0, False, 1.0, True, "(C_g)"),
    ("diffusion_number", 0.0, False, 0.5, True, "(D)"),
    ("max_dt", 0.0, False, np.inf, False, "s"),
    ("surface_beta", 0.0, False, 1.0, False, "(beta of Eq. 19)"),
    ("surface_beta_count", 0.0, False, 1.0, True, "(share of n0's neighbour count)"),
    ("source_relaxation", 0.0, True, 1.0, True, "(gamma or alpha)"),
    ("compressibility", 0.0, True, np.inf, False, "1/Pa"),
    ("collision_distance", 0.0, True, 1.0, False, "l0"),
    ("restitution", 0.0, True, 1.0, True, "(coefficient of restitution)"),
    ("solver_rtol", 0.0, False, 1.0, False, "(relative residual)"),
    ("viscous_rtol", 0.0, False, 1.0, False, "(relative residual)"),
    ("solver_maxiter", 1, True, np.inf, False, "iterations"),
    ("skin", 0.0, True, 2.0, True, "l0"),
    ("resort_interval", 1, True, np.inf, False, "list builds"),
)


def _check_range(name, value, lo, lo_ok, hi, hi_ok, unit) -> None:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a number, got {value!r}") from None
    inside = (v >= lo if lo_ok else v > lo) and (v <= hi if hi_ok else v < hi)
    if not inside:  # NaN fails both comparisons
        low = f"[{lo:g}" if lo_ok else f"({lo:g}"
        high = "inf)" if np.isinf(hi) else (f"{hi:g}]" if hi_ok else f"{hi:g})")
        raise ValueError(f"{name} must be in {low}, {high} {unit}, got {value!r}")


@dataclass(frozen=True)
class MPSModel:
    dim: int
    spacing: float  # l0, m
    density: float = 1000.0  # rho, kg/m^3
    kinematic_viscosity: float = 1.0e-6  # nu, m^2/s; rho nu is eta (plastic viscosity)
    rheology: Rheology = field(default_factory=Rheology)  # eta' of Eq. 22 (physics/rheology)
    erosion: ErosionDeposition = field(default_factory=ErosionDeposition)  # Eq. 23
    # explicit, implicit, or auto: explicit while dt <= D l0^2 / nu'_max, else implicit
    viscous_scheme: str = "auto"
    # pair viscosity eta_ij of the pairwise form (physics/viscosity.py; the stress form's pairs
    # use the harmonic mean)
    viscosity_mean: str = "midpoint"
    # "stress": the pairs carry the plastic viscosity eta (+ yield_pair_fraction of the rest),
    # the rest of eta' is a particle stress (physics/stress.py; sharp plug edges, measured in
    # docs/rheology.md); "pairwise": all of eta' on the pairs (physics/viscosity.py)
    viscous_form: str = "stress"
    # with "stress": the share theta of eta_y = eta' - eta left on the pairs, which damps the
    # null mode of Eq. 4 (a deposit otherwise keeps jittering; physics/stress.py)
    yield_pair_fraction: float = 0.05
    # mirrored no-slip walls (Morris et al. 1997): cap of beta = 1 + d_wall / d_fluid; 1 = off
    wall_mirror_beta_max: float = 6.0
    viscous_solver: str = "jacobi-cg"  # measured faster than amg-cg (docs/performance.md)
    viscous_rtol: float = 1e-8
    gravity: tuple = (0.0, 0.0, -9.81)  # m/s^2
    radius_density: float = 2.1  # r_e for Eq. 7 and Eq. 4, in units of l0
    radius_laplacian: float = 3.1  # r_e for Eq. 5, in units of l0
    radius_shear_rate: float = 2.1  # r_e for the velocity gradient (Eq. 4 on u), in l0
    surface_beta: float = 0.97  # beta of Eq. 19
    surface_beta_count: float = 0.85  # neighbour-count guard (Tanaka & Masunaga 2010)
    source_term: str = "tanaka-masunaga"
    # gamma (tanaka-masunaga) or alpha (koshizuka-oka); None = the measured default of the
    # chosen source term, DEFAULT_RELAXATION (docs/numerics.md, step 5)
    source_relaxation: float | None = None
    compressibility: float = 0.0  # kappa, 1/Pa (Ikeda et al. 2001); 0 = incompressible
    # Eq. 4 as printed ("plain"), with p_min ("koshizuka-oka"), or with the gradient correction
    # ("corrected", exact for a linear p; Khayyer & Gotoh 2011); physics/pressure.py
    pressure_gradient: str = "plain"
    # p at the free-surface particles: "zero" (the p = 0 of Eq. 18's surface particles) or
    # "half-layer", the pressure l0/2 below the surface of the particle volumes
    # ((l0/2)|grad p| of the last pressure). The water cases (cases/tanks.py, WATER) use
    # "corrected" + "half-layer"; snow keeps "plain" + "zero", with which the erosion and
    # deposition model was built (docs/validation.md, "The half-layer surface pressure")
    surface_pressure: str = "zero"
    # Dynamic stabilisation (Tsuruta, Khayyer & Gotoh 2013), physics/pressure.py: pairs closer
    # than this distance (in l0; 0 = off) are pushed apart, momentum-conserving. Needed with
    # pressure_gradient="plain" (alone it blows up a still tank within 0.2 s) and with
    # "corrected" (without it the water validations blow up; docs/numerics.md).
    dynamic_stabilisation: float = 1.0
    ds_relaxation: float = 0.15  # fraction of (d - r)/dt restored per step (1 = original DS)
    clip_negative_pressure: bool = True
    collision_distance: float = 0.5  # in units of l0
    restitution: float = 0.2
    courant: float = 0.2
    gravity_courant: float = 0.03  # C_g in dt <= C_g sqrt(l0 / |g|)
    diffusion_number: float = 0.1  # dt <= D l0^2 / nu while viscosity is explicit
    max_dt: float = 0.01  # s (the paper's maximum time step)
    solver: str = "amg-cg"
    # r_e (in l0) of the PPE that amg-cg builds its hierarchy on: the sparser 2.1 l0 matrix
    # preconditions the 3.1 l0 system at half the cost (docs/performance.md); the system
    # solved is unchanged. >= radius_laplacian: the system's own matrix.
    preconditioner_radius: float = 2.1
    solver_rtol: float = 1e-8
    solver_maxiter: int = 2000
    # Fig. 3 (Saito et al. 2012): 2 = the wall layer facing the snow completed to l0/2 along
    # the wall against leakage by volume-less guards (geometry.refine_wall_face); 1 = the
    # plain layout of Fig. 2. Applied when a Case is built.
    wall_refinement: int = 1
    # inner walls take part in the pressure equation only where the snow can reach them
    active_walls_only: bool = True
    skin: float = 0.3  # Verlet skin of the neighbour list, in units of l0
    resort_interval: int = 20  # reorder particles by cell every this many list builds
    # Periodic boundaries (minimum image, docs/numerics.md): along axis k with
    # periodic_length[k] = L > 0 (m) the domain is [periodic_lo[k], periodic_lo[k] + L) and
    # wraps; 0 = not periodic. L must be at least 3 x (largest radius + skin).
    periodic_lo: tuple = (0.0, 0.0, 0.0)  # m
    periodic_length: tuple = (0.0, 0.0, 0.0)  # m
    lattice_density: LatticeConstants = field(init=False)
    lattice_laplacian: LatticeConstants = field(init=False)
    lattice_shear_rate: LatticeConstants = field(init=False)

    def __post_init__(self) -> None:
        if self.dim not in (2, 3):
            raise ValueError(f"dim must be 2 or 3, got {self.dim}")
        if not (self.spacing > 0 and np.isfinite(self.spacing)):
            raise ValueError(f"spacing must be a finite number > 0 m, got {self.spacing}")
        if self.source_term not in SOURCE_TERMS:
            raise ValueError(f"source_term must be one of {SOURCE_TERMS}, got {self.source_term!r}")
        if self.pressure_gradient not in GRADIENTS:
            raise ValueError(f"pressure_gradient must be one of {GRADIENTS}, "
                             f"got {self.pressure_gradient!r}")
        if self.surface_pressure not in SURFACE_PRESSURES:
            raise ValueError("surface_pressure must be "
                             f"{' or '.join(map(repr, SURFACE_PRESSURES))}, "
                             f"got {self.surface_pressure!r}")
        if not isinstance(self.erosion, ErosionDeposition):
            raise ValueError("erosion must be an ErosionDeposition, "
                             f"got {type(self.erosion).__name__}")
        if not isinstance(self.rheology, Rheology):
            raise ValueError(f"rheology must be a Rheology, got {type(self.rheology).__name__}")
        if self.viscous_scheme not in VISCOUS_SCHEMES:
            raise ValueError(f"viscous_scheme must be one of {VISCOUS_SCHEMES}, "
                             f"got {self.viscous_scheme!r}")
        if self.viscous_form not in VISCOUS_FORMS:
            raise ValueError(f"viscous_form must be one of {VISCOUS_FORMS}, "
                             f"got {self.viscous_form!r}")
        if not 0.0 <= self.yield_pair_fraction <= 1.0:
            raise ValueError("yield_pair_fraction must be in [0, 1] (0: all of eta' - eta as a "
                             f"particle stress), got {self.yield_pair_fraction}")
        if self.wall_refinement not in (1, 2):
            raise ValueError("wall_refinement must be 1 (plain walls, Fig. 2) or 2 (face layer "
                             f"at l0/2 against leakage, Fig. 3), got {self.wall_refinement!r}")
        if not self.wall_mirror_beta_max >= 1.0:
            raise ValueError("wall_mirror_beta_max must be >= 1 (1 = plain zero-velocity walls), "
                             f"got {self.wall_mirror_beta_max}")
        if self.viscosity_mean not in PAIR_MEANS:
            raise ValueError(f"viscosity_mean must be one of {PAIR_MEANS}, "
                             f"got {self.viscosity_mean!r}")
        for name in ("solver", "viscous_solver"):
            if getattr(self, name) not in SOLVERS:
                raise ValueError(f"{name} must be one of {SOLVERS}, got {getattr(self, name)!r}")
        if not (self.kinematic_viscosity >= 0.0 and np.isfinite(self.kinematic_viscosity)):
            raise ValueError(f"kinematic_viscosity must be >= 0 m^2/s, "
                             f"got {self.kinematic_viscosity}")
        if self.dynamic_stabilisation < 0.0 or not 0.0 < self.ds_relaxation <= 1.0:
            raise ValueError("dynamic_stabilisation must be >= 0 l0 and ds_relaxation in (0, 1], "
                             f"got {self.dynamic_stabilisation}, {self.ds_relaxation}")
        for name in ("radius_density", "radius_laplacian", "radius_shear_rate",
                     "preconditioner_radius"):
            if not 1.0 < getattr(self, name) <= 5.0:
                raise ValueError(f"{name} must be in (1, 5] l0, got {getattr(self, name)}")
        if self.source_relaxation is None:
            object.__setattr__(self, "source_relaxation", DEFAULT_RELAXATION[self.source_term])
        for check in _RANGES:
            _check_range(check[0], getattr(self, check[0]), *check[1:])
        try:
            gravity = tuple(float(g) for g in self.gravity)
        except (TypeError, ValueError):
            raise ValueError(f"gravity must be 3 numbers (m/s^2), got {self.gravity!r}") from None
        if len(gravity) != 3 or not all(np.isfinite(gravity)):
            raise ValueError(f"gravity must be 3 finite numbers (m/s^2), got {self.gravity!r}")
        object.__setattr__(self, "gravity", gravity)
        for name in ("periodic_lo", "periodic_length"):
            value = getattr(self, name)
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
        cutoff = self.neighbor_radius + self.skin * self.spacing
        for k, length in enumerate(self.periodic_length):
            if length > 0.0 and np.floor(length / cutoff) < 3:
                raise ValueError(
                    f"periodic_length[{k}] = {length:g} m is too short: a periodic length must "
                    f"be at least 3 x (largest radius + skin) = {3 * cutoff:g} m")
        object.__setattr__(self, "lattice_density",
                           lattice_constants(self.spacing, self.re_density, self.dim))
        object.__setattr__(self, "lattice_laplacian",
                           lattice_constants(self.spacing, self.re_laplacian, self.dim))
        object.__setattr__(self, "lattice_shear_rate",
                           lattice_constants(self.spacing, self.re_shear_rate, self.dim))

    @property
    def neighbor_radius(self) -> float:
        """The neighbour list's radius (m, without the skin): the largest distance any kernel
        of the step looks at (r_e, r_e,lap, the shear-rate radius, the collision and
        stabilisation distances, and the erosion contact distance when erosion is on)."""
        reach = [self.radius_density, self.radius_laplacian, self.radius_shear_rate,
                 self.collision_distance, self.dynamic_stabilisation]
        if self.erosion.enabled:
            reach.append(self.erosion.contact_distance)
        return max(reach) * self.spacing

    @property
    def particle_stress(self) -> bool:
        """True when the step writes the yield part of eta' as a particle stress
        (``viscous_form = "stress"`` with a non-Newtonian law; physics/stress.py)."""
        return self.viscous_form == "stress" and not self.rheology.is_newtonian

    @property
    def re_density(self) -> float:
        return self.radius_density * self.spacing

    @property
    def re_shear_rate(self) -> float:
        return self.radius_shear_rate * self.spacing

    @property
    def re_laplacian(self) -> float:
        return self.radius_laplacian * self.spacing

    @property
    def law_parameters(self) -> np.ndarray:
        """The rheology's kernel parameters (physics/rheology.law_viscosity), eta = rho nu."""
        return self.rheology.law_parameters(self.dynamic_viscosity)

    @property
    def dynamic_viscosity(self) -> float:
        """eta = rho nu (Pa s): the Newtonian or plastic viscosity of Eqs. 20-22."""
        return self.density * self.kinematic_viscosity

    @property
    def particle_volume(self) -> float:
        """l0^d: m^3 in 3D, m^2 (per metre of width) in 2D."""
        return self.spacing**self.dim

    @property
    def particle_mass(self) -> float:
        return self.density * self.particle_volume

    @property
    def gravity_vector(self) -> np.ndarray:
        return np.array(self.gravity)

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
        dt = self.max_dt
        if max_speed > 0:
            dt = min(dt, self.courant * self.spacing / max_speed)
        g = float(np.linalg.norm(self.gravity))
        if g > 0:
            dt = min(dt, self.gravity_courant * np.sqrt(self.spacing / g))
        if self.viscous_scheme == "explicit":
            eta = self.dynamic_viscosity if max_viscosity is None else max_viscosity
            dt = min(dt, explicit_limit(eta, self.density, self.spacing, self.diffusion_number))
        return float(dt)

    def as_dict(self) -> dict:
        d = asdict(self)
        d["rheology"] = asdict(self.rheology)
        d["erosion"] = asdict(self.erosion)
        d["lattice_density"] = asdict(self.lattice_density)
        d["lattice_laplacian"] = asdict(self.lattice_laplacian)
        d["lattice_shear_rate"] = asdict(self.lattice_shear_rate)
        return d
