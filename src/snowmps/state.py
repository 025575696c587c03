"""Particle kinds and the particle state (structure of arrays, float64).

Saito et al. (2012), section "Erosion and deposition", define four particle kinds:

- ``MOVING``: snow (or water) that moves with the momentum equation (Eq. 9);
- ``INNER_WALL``: fixed wall particles whose pressure is solved with the fluid (Fig. 2);
- ``DUMMY_WALL``: fixed outer wall layers that only complete the number density (Fig. 2);
- ``ERODIBLE``: fixed snow particles, treated like inner-wall particles until they are eroded
  (Eq. 23); their transitions arrive with erosion-deposition.

Positions and velocities always have three components. A 2D run keeps ``y = 0`` and uses the
x-z plane, so the same kernels serve both dimensions (only ``d`` in Eqs. 4-5 and the lattice
constants differ).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np


class Kind(IntEnum):
    MOVING = 0
    INNER_WALL = 1
    DUMMY_WALL = 2
    ERODIBLE = 3


KIND_NAMES = {k: k.name.lower() for k in Kind}
PER_PARTICLE_SCALARS = ("pressure", "number_density", "particle_id", "free_surface",
                        "shear_rate", "viscosity", "wall_depth", "mobilised", "tag",
                        "relative_volume")


@dataclass
class ParticleState:
    """Per-particle arrays; row ``i`` of every array belongs to the same particle.

    ``particle_id`` is the particle's identity: the arrays are reordered by cell now and then
    for memory locality, and the id lets outputs follow a particle across snapshots.
    """

    position: np.ndarray  # (N, 3) m
    velocity: np.ndarray  # (N, 3) m/s
    pressure: np.ndarray  # (N,) Pa
    number_density: np.ndarray  # (N,) dimensionless, Eq. 7
    kind: np.ndarray  # (N,) int8, values of Kind
    particle_id: np.ndarray  # (N,) int64
    free_surface: np.ndarray = field(default=None)  # (N,) bool, Eq. 19 (+ neighbour count)
    shear_rate: np.ndarray = field(default=None)  # (N,) 1/s, sqrt(2 D:D) of the last step
    viscosity: np.ndarray = field(default=None)  # (N,) Pa s, eta' of Eq. 22 of the last step
    wall_depth: np.ndarray = field(default=None)  # (N,) m, wall particle's depth below the
    # wall face (0 = unknown or not a wall): the mirrored no-slip condition uses it
    mobilised: np.ndarray = field(default=None)  # (N,) bool: has moved faster than the
    # deposition speed since the start (physics/erosion.py)
    tag: np.ndarray = field(default=None)  # (N,) int16: obstacle index (-1: none)
    # (N,) particle volume in units of l0^d, omega of the operators' sums: 1, except the
    # volume-less guards of a dense wall face (Fig. 3, geometry.refine_wall_face): 0
    relative_volume: np.ndarray = field(default=None)

    def __post_init__(self) -> None:
        n = len(self.kind)
        if self.free_surface is None:
            self.free_surface = np.zeros(n, dtype=np.bool_)
        if self.shear_rate is None:
            self.shear_rate = np.zeros(n)
        if self.viscosity is None:
            self.viscosity = np.zeros(n)
        if self.wall_depth is None:
            self.wall_depth = np.zeros(n)
        if self.mobilised is None:
            self.mobilised = np.zeros(n, dtype=np.bool_)
        if self.tag is None:
            self.tag = np.full(n, -1, dtype=np.int16)
        if self.relative_volume is None:
            self.relative_volume = np.ones(n)
        for name in ("position", "velocity"):
            if getattr(self, name).shape != (n, 3):
                raise ValueError(f"{name} must have shape ({n}, 3)")
        for name in PER_PARTICLE_SCALARS:
            if getattr(self, name).shape != (n,):
                raise ValueError(f"{name} must have shape ({n},)")

    @classmethod
    def from_positions(cls, position: np.ndarray, kind: np.ndarray,
                       wall_depth: np.ndarray | None = None) -> "ParticleState":
        position = np.ascontiguousarray(position, dtype=np.float64)
        n = position.shape[0]
        return cls(
            wall_depth=None if wall_depth is None else np.ascontiguousarray(wall_depth, float),
            position=position,
            velocity=np.zeros((n, 3)),
            pressure=np.zeros(n),
            number_density=np.zeros(n),
            kind=np.ascontiguousarray(kind, dtype=np.int8),
            particle_id=np.arange(n, dtype=np.int64),
        )

    @property
    def size(self) -> int:
        return len(self.kind)

    def count(self, kind: Kind) -> int:
        return int(np.count_nonzero(self.kind == kind))

    @property
    def snow(self) -> int:
        """Snow particles: moving plus erodible (constant under erosion-deposition)."""
        return self.count(Kind.MOVING) + self.count(Kind.ERODIBLE)

    def counts(self) -> dict[str, int]:
        return {KIND_NAMES[k]: self.count(k) for k in Kind}

    def permute(self, order: np.ndarray) -> None:
        """Reorder every array by ``order`` (new row i = old row order[i]); a boolean mask
        keeps only the particles where it is true (removal)."""
        for name in ("position", "velocity", "kind") + PER_PARTICLE_SCALARS:
            setattr(self, name, np.ascontiguousarray(getattr(self, name)[order]))

    def __setstate__(self, data: dict) -> None:
        # checkpoints written before relative_volume existed (every particle then had 1)
        self.__dict__.update(data)
        if self.__dict__.get("relative_volume") is None:
            self.relative_volume = np.ones(len(self.kind))

    @property
    def volumes(self) -> np.ndarray:
        """``relative_volume`` for the kernels, or an empty array when every particle has 1
        (the kernels then skip reading it; results are bit-identical either way)."""
        v = self.relative_volume
        return np.empty(0) if bool(np.all(v == 1.0)) else v

    def copy(self) -> "ParticleState":
        return ParticleState(**{k: v.copy() for k, v in self.__dict__.items()})
