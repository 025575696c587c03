"""Whole-run figures computed from a state: energy, speed, the flow front."""

from __future__ import annotations

import numpy as np

from .state import Kind, ParticleState


def kinetic_energy(state: ParticleState, particle_mass: float) -> float:
    """0.5 m sum |u|^2 over moving particles (J; J per metre of width in 2D)."""
    u = state.velocity[state.kind == Kind.MOVING]
    return 0.5 * particle_mass * float((u * u).sum())


def max_speed(state: ParticleState) -> float:
    u = state.velocity[state.kind == Kind.MOVING]
    return float(np.sqrt((u * u).sum(axis=1).max())) if len(u) else 0.0


def avalanche_snow(state: ParticleState) -> np.ndarray:
    """The avalanche's snow: moving particles and deposits (erodible particles that have
    flowed, ``mobilised``), not the untouched erodible cover."""
    return (state.kind == Kind.MOVING) | ((state.kind == Kind.ERODIBLE) & state.mobilised)


def front_position(state: ParticleState, direction, origin: float = 0.0,
                   body: np.ndarray | None = None) -> float:
    """Front of the avalanche along ``direction`` (m from ``origin``).

    The front is the largest coordinate among the avalanche's snow (:func:`avalanche_snow`:
    moving particles and deposits) that belongs to the body of the flow (``body``; all of it
    if not given). :meth:`snowmps.simulation.Simulation.
    front` takes as body the particles with at least a quarter of the lattice neighbour count
    N0 of moving neighbours within r_e: a particle at the tip of a sheet one or two particles
    thick qualifies, a detached spray particle does not (docs/cases.md).
    """
    snow = avalanche_snow(state)
    if body is not None:
        snow = snow & body
    if not snow.any():
        return float("nan")
    s = state.position[snow] @ np.asarray(direction, float)
    return float(s.max() - origin)
