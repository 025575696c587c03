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


def propagation_front(state: ParticleState, direction, origin: float = 0.0,
                      percentile: float = 99.0) -> float:
    """Propagation distance of the avalanche (m from ``origin`` along ``direction``): the
    ``percentile`` of the downslope coordinate of the avalanche's snow (moving particles and
    deposits, :func:`avalanche_snow`), i.e. the distance that all but (100 - percentile) %
    of the snow mass has not passed.

    Why a percentile (docs/results.md): every particle of that set only moves downslope
    while the snow advances, so each order statistic, and this front, rises monotonically,
    with no spray particle or thin sheet making it jump ahead or fall back; the leading
    edge (:func:`front_position`) is what the dam-break data measure.
    """
    snow = avalanche_snow(state)
    if not snow.any():
        return float("nan")
    s = state.position[snow] @ np.asarray(direction, float)
    return float(np.percentile(s, percentile) - origin)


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


def section_fronts(state: ParticleState, direction, across, width: float, origin: float = 0.0,
                   body: np.ndarray | None = None) -> np.ndarray:
    """Leading edge of each section of the flow (m from ``origin`` along ``direction``).

    The sections are slices ``width`` wide across the flow, along the unit vector ``across``
    (slice k holds the particles with k <= (x . across) / width < k + 1); each one's front
    is the largest coordinate of the avalanche's snow in it that belongs to ``body``
    (as :func:`front_position`). Sections without such a particle are left out. A 2D state
    (every particle at the same ``x . across``) is one section, whose front is
    :func:`front_position`."""
    snow = avalanche_snow(state)
    if body is not None:
        snow = snow & body
    if not snow.any():
        return np.empty(0)
    s = state.position[snow] @ np.asarray(direction, float)
    section = np.floor(state.position[snow] @ np.asarray(across, float) / width).astype(np.int64)
    _, which = np.unique(section, return_inverse=True)
    fronts = np.full(which.max() + 1, -np.inf)
    np.maximum.at(fronts, which, s)
    return fronts - origin


def plane_front(state: ParticleState, direction, across, width: float, origin: float = 0.0,
                body: np.ndarray | None = None) -> float:
    """Front of a flow that is plane on average (a dam break across a tank's width): the mean
    over the sections across the flow of each section's leading edge
    (:func:`section_fronts`), i.e. the mean position of the front line.

    It is the quantity a 2D run measures with its single section (a 2D flow is the average
    across the width of a plane one). The leading particle of the whole width
    (:func:`front_position`) is not: a section's edge is quantised by the particles, a toe
    particle about 1.5 l0 ahead of the sheet or none, and the largest edge takes the forward
    value as soon as one section of the width has it. The median of the sections is not
    either: with the two values it jumps from one to the other as the share of sections with
    a toe particle passes a half (docs/validation.md, "The front of a 3D surge")."""
    fronts = section_fronts(state, direction, across, width, origin, body)
    return float(np.mean(fronts)) if fronts.size else float("nan")


def obstacle_retention(state: ParticleState, n_obstacles: int, direction, particle_mass: float,
                       toe: float = -np.inf, extents=None) -> list[dict]:
    """Snow retained upstream of each tagged obstacle and snow that passed it (kg).

    Along ``direction`` (the case's flow direction) an obstacle spans [s_face, s_back], the
    extent of its particles. *Retained* is the avalanche's snow (:func:`avalanche_snow`)
    between the foot of the slope ``toe`` (the start of the runout, where obstacles stand)
    and the upstream face; snow still on the slope has not reached the structure and does not
    count. *Passed* is the avalanche's snow beyond the downstream face s_back
    (docs/results.md). The masses are per metre of width in 2D. ``extents``: (s_face, s_back)
    per obstacle where the obstacles are surfaces (walls/geometry.WallGeometry.extent); None:
    from the tagged particles.
    """
    d = np.asarray(direction, float)
    s_snow = state.position[avalanche_snow(state)] @ d
    out = []
    for k in range(n_obstacles):
        if extents is not None:  # surface walls: the obstacle's bodies
            face, back = extents[k]
        else:
            s_obs = state.position[state.tag == k] @ d
            face, back = (float(s_obs.min()), float(s_obs.max())) if len(s_obs) else (np.nan,
                                                                                      np.nan)
        out.append(retention_masses(s_snow, face, back, toe, particle_mass))
    return out


def retention_masses(s_snow: np.ndarray, face: float, back: float, toe: float,
                     particle_mass: float) -> dict:
    """Retained and passed snow of one obstacle spanning [face, back] along the flow, from
    the avalanche snow's coordinates ``s_snow`` along it (:func:`obstacle_retention`)."""
    if not np.isfinite(face):
        return dict(face_m=np.nan, retained_mass_kg=0.0, passed_mass_kg=0.0)
    retained = int(((s_snow >= toe) & (s_snow < face)).sum())
    passed = int((s_snow > back).sum())
    return dict(face_m=face, retained_mass_kg=retained * particle_mass,
                passed_mass_kg=passed * particle_mass)
