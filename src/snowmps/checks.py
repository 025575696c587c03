"""The callbacks a run has on by default, called after every step in this order
(docs/robustness.md):

``FiniteCheck``        a NaN or an infinity in the positions, velocities or pressures stops the
                       run, naming the step, the time and the field;
``SolveCheck``         a pressure or viscous solve that did not converge stops it (or is
                       counted, with ``allow_unconverged``);
``StepFractionCheck``  no particle may move more than ``max_step_fraction`` l0 in a step;
``EnergyCheck``        kinetic energy minus the work of gravity may only fall;
``ObstacleForces``     the force of the snow on each named obstacle and its peaks;
``PeakTracker``        the runout and the peak speed; ``PeakRasters`` the peak-value rasters;
``ParticleRemoval``    moving particles that left the domain are removed;
``MassCheck``          moving plus erodible snow stays the initial total (Eq. 23 relabels);
``AtRest``             with ``stop_at_rest``, the run ends once the snow has been at rest that
                       long (kinetic energy at most ``rest_fraction`` of its peak).

A check raises :class:`SimulationError`; the run then marks its summary failed and keeps its
last checkpoint.
"""

from __future__ import annotations

import numpy as np

from .diagnostics import kinetic_energy, max_speed, obstacle_retention
from .state import Kind


class SimulationError(RuntimeError):
    """The run cannot go on (non-finite values); the message names step, time and cause."""


def nonfinite(state) -> list[str]:
    """The state fields holding a NaN or an infinity."""
    return [name for name in ("position", "velocity", "pressure")
            if not np.isfinite(getattr(state, name)).all()]


class FiniteCheck:
    def __call__(self, sim, info) -> None:
        bad = nonfinite(sim.state)
        if bad:
            raise SimulationError(f"non-finite {', '.join(bad)} at step {sim.steps}, "
                                  f"t = {sim.time:.6g} s (dt = {info.dt:.3g} s)")


class SolveCheck:
    def __call__(self, sim, info) -> None:
        solves = [("pressure", info.solve)] + ([("viscous", info.viscous)] if info.viscous
                                               else [])
        for name, sol in solves:
            if sol.converged:
                continue
            if not sim.settings.allow_unconverged:
                raise SimulationError(
                    f"the {name} solve did not converge at step {sim.steps}, "
                    f"t = {sim.time:.6g} s (residual {sol.residual:.2e} after "
                    f"{sol.iterations} iterations); the last checkpoint is kept. "
                    "Pass --allow-unconverged to continue with a warning")
            sim.progress.unconverged_solves += 1


class StepFractionCheck:
    def __call__(self, sim, info) -> None:
        moved = max(sim.speed_before, max_speed(sim.state)) * info.dt
        limit = sim.settings.max_step_fraction
        if moved > limit * sim.model.spacing:
            raise SimulationError(
                f"particles moved {moved / sim.model.spacing:.2f} l0 in one step at step "
                f"{sim.steps}, t = {sim.time:.6g} s (limit {limit:g} l0): "
                "the run is blowing up; the last checkpoint is kept")


class EnergyCheck:
    """Energy growth without a source: E_k - W_g may only fall.

    W_g, the work of gravity on the moving particles, is summed as m dt sum(g . u^{n+1}):
    positions advance by u^{n+1} dt (Eqs. 11, 14), so this is the potential energy released,
    also along periodic axes where heights wrap. Viscosity, collisions, deposition and removal
    take energy out, nothing else puts it in; growth above ``energy_growth_fraction`` of the
    energy scale (:meth:`Simulation.energy_scale`) stops the run."""

    def __call__(self, sim, info) -> None:
        p, m = sim.progress, sim.model.particle_mass
        u = sim.state.velocity[sim.state.kind == Kind.MOVING]
        p.gravity_work += m * info.dt * float((u @ sim.model.gravity_vector).sum())
        ke = 0.5 * m * float((u * u).sum())
        p.peak_kinetic = max(p.peak_kinetic, ke)
        p.excess = ke - p.gravity_work
        p.excess_min = min(p.excess_min, p.excess)
        growth = p.excess - p.excess_min
        fraction = sim.settings.energy_growth_fraction
        if growth > fraction * sim.energy_scale():
            raise SimulationError(
                f"energy grew without a source at step {sim.steps}, t = {sim.time:.6g} s: "
                f"kinetic energy minus gravity work rose by {growth:.4g} J, more than "
                f"{fraction:g} x the energy scale {sim.energy_scale():.4g} J;"
                " the run is blowing up; the last checkpoint is kept")


class ObstacleForces:
    """Per named obstacle: the pressure force of the snow on it and its peak pressure this
    step (the wall model's: physics/forces.py for particle walls), as rows for
    obstacle_forces.csv, and the peaks of the run."""

    def __init__(self):
        self.rows: list[dict] = []

    def __call__(self, sim, info) -> None:
        names = sim.case.obstacles
        f, peak = sim.work.walls.obstacle_forces(sim.state, sim.work.neighbors, sim.model,
                                                 sim.work.period, len(names))
        self.rows = [dict(step=sim.steps, time_s=sim.time, obstacle=name, Fx_N=f[k, 0],
                          Fy_N=f[k, 1], Fz_N=f[k, 2], F_N=float(np.linalg.norm(f[k])),
                          peak_pressure_Pa=peak[k]) for k, name in enumerate(names)]
        for row in self.rows:
            top = sim.progress.obstacle_peaks[row["obstacle"]]
            top["peak_force_N"] = max(top["peak_force_N"], row["F_N"])
            top["peak_pressure_Pa"] = max(top["peak_pressure_Pa"],
                                          float(row["peak_pressure_Pa"]))


def obstacle_results(sim) -> dict:
    """Per named obstacle: peak force and pressure so far, snow retained upstream of it and
    snow that passed it (diagnostics.obstacle_retention)."""
    c = sim.case
    masses = obstacle_retention(sim.state, len(c.obstacles), c.flow_direction,
                                sim.model.particle_mass, c.runout_start_x,
                                sim.work.walls.obstacle_extents(len(c.obstacles),
                                                                c.flow_direction))
    return {name: {**sim.progress.obstacle_peaks[name], **masses[k]}
            for k, name in enumerate(c.obstacles)}


class PeakTracker:
    """Runout (largest propagation distance) and peak speed so far."""

    def __call__(self, sim, info) -> None:
        front, speed = sim.front_and_speed()
        p = sim.progress
        p.max_front = float(np.fmax(p.max_front, front))  # NaN (no snow) is skipped
        p.peak_speed = max(p.peak_speed, speed)


class PeakRasters:
    """The running peak flow depth, speed and pressures per raster cell (output/rasters.py);
    written at the end of the run."""

    def __call__(self, sim, info) -> None:
        if sim.progress.peaks is not None:
            sim.progress.peaks.update(sim.state)


class ParticleRemoval:
    """Moving particles outside the domain box (beyond the walls' bounding box by r_e,lap,
    sideways or below; upwards they come back) are removed."""

    def __call__(self, sim, info) -> None:
        p = sim.progress
        p.removed_step = 0
        if p.domain is None:
            return
        lo, hi = p.domain
        pos = sim.state.position
        out = (sim.state.kind == Kind.MOVING) & ((pos < lo) | (pos > hi)).any(axis=1)
        n = int(out.sum())
        if n:
            sim.state.permute(~out)
            sim.work.forget_neighbors()
            p.removed_total["moving"] += n
        p.removed_step = n


class MassCheck:
    """Moving + erodible snow stays the initial total exactly (Eq. 23 only relabels)."""

    def __call__(self, sim, info) -> None:
        p, state = sim.progress, sim.state
        snow = state.snow + p.removed_total["moving"]
        if snow != p.initial_moving + p.initial_erodible:
            raise SimulationError(f"snow particle count {snow} != initial "
                                  f"{p.initial_moving + p.initial_erodible} at step "
                                  f"{sim.steps}, t = {sim.time:.6g} s")
        moving = state.count(Kind.MOVING)
        if moving != (p.initial_moving - p.deposited_total + p.eroded_total
                      - p.removed_total["moving"]):
            raise SimulationError(f"moving count {moving} does not match the transitions "
                                  f"at step {sim.steps}")


class AtRest:
    """Ends the run (``progress.stopped = "at rest"``) once the moving snow's kinetic energy has
    stayed at or below ``rest_fraction`` of its peak (``progress.peak_kinetic``, EnergyCheck)
    for ``stop_at_rest`` seconds of simulated time. Only after the snow has moved at all: a
    release at rest has zero energy and zero peak. When no moving snow is left because it has
    left the domain (ParticleRemoval), the run ends at once with ``"left the domain"``: zero
    energy there is not rest."""

    def __call__(self, sim, info) -> None:
        s, p = sim.settings, sim.progress
        if s.stop_at_rest is None or p.peak_kinetic <= 0.0:
            return
        if p.removed_total["moving"] > 0 and not (sim.state.kind == Kind.MOVING).any():
            p.stopped = "left the domain"
            return
        ke = kinetic_energy(sim.state, sim.model.particle_mass)
        if ke > s.rest_fraction * p.peak_kinetic:
            p.at_rest_since = None
        elif p.at_rest_since is None:
            p.at_rest_since = sim.time
        elif sim.time - p.at_rest_since >= s.stop_at_rest - 1e-12:
            p.stopped = "at rest"


def default_callbacks(case) -> list:
    """The callbacks on by default, in their order (module docstring)."""
    out = [FiniteCheck(), SolveCheck(), StepFractionCheck(), EnergyCheck()]
    if case.obstacles:
        out.append(ObstacleForces())
    return out + [PeakTracker(), PeakRasters(), ParticleRemoval(), MassCheck(), AtRest()]
