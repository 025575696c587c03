"""A run's output writers, each on its schedule (schedules.py; after Oceananigans' output
writers). A writer has a ``name``, a ``schedule``, ``start(sim)`` before the first step,
``write(sim, info)`` when its schedule is due, ``flush()`` and ``finish(sim)`` at the end.

=================  ======================================  ==================================
writer             writes                                  schedule
=================  ======================================  ==================================
Timeseries         ``timeseries.csv``, one row per step    every step
Forces             ``obstacle_forces.csv``                 every step (named obstacles only)
Snapshots          ``particles_NNNNN.vtu``, ``.pvd``       every ``output_interval`` of
                                                           simulated time, and the end state
Rasters            ``rasters/`` peak values and deposit    at the end
WallSurface        ``walls.vtp``: the walls as triangles   once, at the start (walls given
                                                           as geometry, Case.walls)
FinalState         ``final_state.npz``                     at the end
Checkpoints        ``checkpoints/checkpoint_*.pkl``        every ``checkpoint_interval`` of
                                                           simulated time, every
                                                           ``checkpoint_wall_interval`` of
                                                           wall time, and on Ctrl-C
=================  ======================================  ==================================

Every file but the two CSV logs is written atomically (output/atomic.py).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..schedules import AtEnd, EveryStep, TimeInterval, WallTimeInterval
from ..state import PER_PARTICLE_SCALARS
from .atomic import atomic_path
from .checkpoint import save_checkpoint
from .timeseries import COLUMNS, FORCE_COLUMNS, TimeseriesWriter, timeseries_row
from .vtu import SnapshotSeries


class Writer:
    name = "writer"
    schedule = EveryStep()

    def start(self, sim) -> None:
        pass

    def write(self, sim, info) -> None:
        pass

    def flush(self) -> None:
        pass

    def finish(self, sim) -> None:
        pass

    def close(self) -> None:
        """Release files, also when the run failed."""


class Timeseries(Writer):
    name = "timeseries"

    def __init__(self, folder: Path):
        self.path = Path(folder) / "timeseries.csv"
        self.log = None

    def start(self, sim) -> None:
        self.log = TimeseriesWriter(self.path,
                                    resume_after_step=sim.steps if sim.resumed else None,
                                    columns=COLUMNS)

    def write(self, sim, info) -> None:
        self.log.write(timeseries_row(sim, info, time.perf_counter() - sim.step_started))

    def flush(self) -> None:
        self.log.flush()

    def close(self) -> None:
        if self.log is not None:
            self.log.close()


class Forces(Timeseries):
    """``obstacle_forces.csv``: the rows of the ObstacleForces callback (checks.py)."""

    name = "forces"

    def __init__(self, folder: Path, forces):
        self.path = Path(folder) / "obstacle_forces.csv"
        self.forces = forces
        self.log = None

    def start(self, sim) -> None:
        self.log = TimeseriesWriter(self.path,
                                    resume_after_step=sim.steps if sim.resumed else None,
                                    columns=FORCE_COLUMNS)

    def write(self, sim, info) -> None:
        for row in self.forces.rows:
            self.log.write(row)


class Snapshots(Writer):
    """VTU snapshots: the initial state, one every ``output_interval`` and the end state
    (also off the schedule). Writing one also syncs the CSV logs to disk."""

    name = "snapshots"

    def __init__(self, folder: Path, interval: float, logs: list):
        self.series = SnapshotSeries(folder)
        self.schedule = TimeInterval(interval)
        self.logs = logs

    def start(self, sim) -> None:
        self.series.entries = list(sim.progress.snapshot_entries)
        if not sim.resumed:
            self._snapshot(sim)

    def write(self, sim, info) -> None:
        t = time.perf_counter()
        self._snapshot(sim)
        for log in self.logs:
            log.flush()
        seconds = sim.progress.stage_seconds
        seconds["output"] = seconds.get("output", 0.0) + time.perf_counter() - t

    def finish(self, sim) -> None:
        if self.series.entries[-1][0] < sim.time - 1e-12:
            self._snapshot(sim)  # the end state, off the output schedule

    def _snapshot(self, sim) -> None:
        self.series.write(sim.time, sim.state)
        sim.progress.snapshot_entries = list(self.series.entries)


class Rasters(Writer):
    """The peak-value rasters the PeakRasters callback accumulates (output/rasters.py)."""

    name = "rasters"
    schedule = AtEnd()

    def __init__(self, folder: Path):
        self.folder = Path(folder) / "rasters"

    def finish(self, sim) -> None:
        if sim.progress.peaks is not None:
            sim.rasters = sim.progress.peaks.write(self.folder, sim.case.name, sim.state)


class WallSurface(Writer):
    """``walls.vtp``: the case's walls (Case.walls) as triangles with each one's obstacle tag,
    written once beside particles.pvd (open both in ParaView); unbounded walls are cut to the
    domain, and the sky to the snow's height plus the domain's margin."""

    name = "walls"
    schedule = AtEnd()

    def __init__(self, folder: Path):
        self.path = Path(folder) / "walls.vtp"

    def start(self, sim) -> None:
        from ..walls.geometry import triangles
        from .vtu import write_surface

        geometry, m = sim.case.walls, sim.model
        lo, hi = (np.array(b, float) for b in geometry.domain)
        p = sim.state.position
        span = max(float(np.ptp(p, axis=0).max()), m.spacing)
        lo = np.where(np.isfinite(lo), lo, p.min(axis=0) - span)
        hi = np.where(np.isfinite(hi), hi, p.max(axis=0) + span)
        if m.dim == 2:
            lo[1], hi[1] = -0.5 * m.spacing, 0.5 * m.spacing
        write_surface(self.path, *triangles(geometry, lo, hi))


class FinalState(Writer):
    """``final_state.npz``: the particle arrays at the end, sorted by particle id."""

    name = "final_state"
    schedule = AtEnd()

    def __init__(self, folder: Path):
        self.path = Path(folder) / "final_state.npz"

    def finish(self, sim) -> None:
        order = np.argsort(sim.state.particle_id)
        arrays = {k: getattr(sim.state, k)[order] for k in
                  ("position", "velocity", "kind") + PER_PARTICLE_SCALARS}
        with atomic_path(self.path) as tmp:
            with open(tmp, "wb") as f:
                np.savez(f, **arrays)


class Checkpoints(Writer):
    """A checkpoint (output/checkpoint.py) every ``interval`` of simulated time, every
    ``wall_seconds`` of wall time and when a stop signal came; the last ``keep`` are kept.
    A fresh preconditioner follows every checkpoint, in the uninterrupted run as in a
    resumed one, so that the two stay bitwise identical."""

    name = "checkpoint"

    def __init__(self, folder: Path, interval: float, wall_seconds: float, keep: int,
                 logs: list):
        self.folder = Path(folder) / "checkpoints"
        self.schedule = _CheckpointSchedule(interval, wall_seconds)
        self.keep = int(keep)
        self.logs = logs

    def start(self, sim) -> None:
        self.schedule.wall.restart()

    def write(self, sim, info) -> None:
        for log in self.logs:
            log.flush()
        sim.checkpoint()


class _CheckpointSchedule:
    """Due at the time interval, the wall-time interval or a stop signal."""

    def __init__(self, interval: float, wall_seconds: float):
        self.time = TimeInterval(interval, catch_up=True)
        self.wall = WallTimeInterval(wall_seconds)

    def due(self, sim) -> bool:
        return self.time.due(sim) or self.wall.due(sim) or sim.stop_signal is not None

    def advance(self, sim) -> None:
        self.time.advance(sim)
        self.wall.advance(sim)


def default_writers(sim) -> list:
    """The writers of a run with an output folder, in the order they act each step."""
    out, s = sim.out_dir, sim.settings
    series = Timeseries(out)
    writers = [series]
    logs = [series]
    if sim.case.obstacles:
        forces = Forces(out, next(cb for cb in sim.default_callbacks
                                       if type(cb).__name__ == "ObstacleForces"))
        writers.append(forces)
        logs.append(forces)
    if s.write_snapshots:
        writers.append(Snapshots(out, s.output_interval, logs))
    if sim.case.walls is not None and sim.case.walls.domain is not None:
        writers.append(WallSurface(out))
    writers += [Rasters(out), FinalState(out),
                Checkpoints(out, s.checkpoint_interval, s.checkpoint_wall_interval,
                             s.keep_checkpoints, logs)]
    return writers
