"""A run: a loop of steps with callbacks and output writers on their schedules.

``Simulation(case, out_dir).run()`` advances the state to ``end_time`` with the time step of
:meth:`snowmps.model.MPSModel.stable_dt`. After every step it calls, in this order,

1. the callbacks on by default (checks.py: the finite, solve, step-fraction and energy
   checks, the obstacle forces, the runout and raster peaks, the removal of particles that
   left the domain, the mass check),
2. the writers due every step (output/writers.py: ``timeseries.csv``, ``obstacle_forces.csv``),
3. the user's callbacks (``callbacks=[f]``, each ``f(sim, info)``),
4. the writers on a schedule (the VTU snapshots, the checkpoints).

``summary.json`` is written at the start (``"status": "running"``) and at the end. A check
that fails raises :class:`SimulationError` and leaves the last checkpoint; Ctrl-C stops at
the end of a step with a checkpoint (:class:`RunInterrupted`); :meth:`Simulation.resume`
continues from the latest checkpoint bit for bit.
"""

from __future__ import annotations

import json
import signal
import sys
import threading
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

from .case import Case, Grid, snow_masses
from .validity import outside_validated
from .checks import SimulationError, default_callbacks, nonfinite, obstacle_results
from .diagnostics import (avalanche_snow, front_position, kinetic_energy, max_speed,
                          propagation_front)
from .operators import number_density
from .output.atomic import write_text
from .output.checkpoint import load_latest, save_checkpoint
from .output.disk import check_disk, output_bytes
from .output.rasters import PeakFields
from .output.record import versions, write_record
from .output.writers import default_writers
from .progress import RunProgress, RunSettings
from .schedules import EveryStep
from .state import Kind
from .timestep import STAGES, Workspace, step

__all__ = ["Simulation", "SimulationError", "RunInterrupted"]


class RunInterrupted(Exception):
    """SIGINT or SIGTERM: the run stopped at the end of a step and wrote a checkpoint."""

    def __init__(self, signum: int, steps: int, time_s: float):
        super().__init__(f"interrupted by signal {signum} after step {steps}, t = {time_s:.6g} s")
        self.signum, self.steps, self.time = signum, steps, time_s


def _step_to_end(dt: float, remaining: float) -> float:
    """Shorten dt so that the run ends exactly at end_time with no sliver of a step.

    The remaining time is split into equal steps no longer than dt: a last step of a few
    nanoseconds would be harmless in a consistent scheme, but the number-density term of the
    PPE source scales with 1/dt^2 and turns a tiny step into a pressure spike.
    """
    if remaining <= dt:
        return remaining
    return remaining / np.ceil(remaining / dt - 1e-9)


class Simulation:
    def __init__(self, case: Case, out_dir: str | Path | None = None, *,
                 end_time: float | None = None, output_interval: float | None = None,
                 progress: bool = True, write_snapshots: bool = True,
                 callbacks: list | None = None, checkpoint_interval: float | None = None,
                 checkpoint_wall_interval: float = 600.0, keep_checkpoints: int = 3,
                 allow_unconverged: bool = False, max_step_fraction: float = 1.0,
                 energy_growth_fraction: float = 0.25, command: list[str] | None = None,
                 stop_at_rest: float | None = None, rest_fraction: float | None = None):
        self.case = case
        self.command = list(sys.argv if command is None else command)  # for the record
        self.out_dir = Path(out_dir) if out_dir is not None else None
        interval = case.output_interval if output_interval is None else float(output_interval)
        # checkpoints every 10 output intervals of simulated time unless asked otherwise
        self.settings = RunSettings(
            end_time=case.end_time if end_time is None else float(end_time),
            output_interval=interval,
            checkpoint_interval=(10 * interval if checkpoint_interval is None
                                 else float(checkpoint_interval)),
            checkpoint_wall_interval=float(checkpoint_wall_interval),
            keep_checkpoints=int(keep_checkpoints),
            write_snapshots=write_snapshots and self.out_dir is not None,
            allow_unconverged=allow_unconverged, max_step_fraction=float(max_step_fraction),
            energy_growth_fraction=float(energy_growth_fraction),
            stop_at_rest=case.stop_at_rest if stop_at_rest is None else float(stop_at_rest),
            rest_fraction=case.rest_fraction if rest_fraction is None else float(rest_fraction))
        self.show_progress = progress
        self.callbacks = list(callbacks or [])  # the user's, after the per-step writers
        self.default_callbacks = default_callbacks(case)
        self.writers: list = []  # made when the run starts (output/writers.py)
        self.work = Workspace(self.model, case.walls)
        self.progress = self._new_progress()
        self.resumed = False
        self.stop_signal: int | None = None
        self.speed_before = 0.0  # largest speed before the step (StepFractionCheck)
        self.step_started = 0.0  # wall clock at the start of the step (timeseries row)
        self.rasters: dict | None = None  # the rasters' paths and deposit figures, at the end
        self._body: tuple | None = None
        self._now: tuple | None = None  # ((steps, particles), (propagation, max speed))

    def _new_progress(self) -> RunProgress:
        s, m = self.state, self.model
        ke = kinetic_energy(s, m.particle_mass)
        # particles leaving the domain (beyond the walls' bounding box by r_e,lap, sideways or
        # below; upwards they come back) are removed (checks.ParticleRemoval)
        domain = self.work.walls.domain()
        fixed = s.position[s.kind != Kind.MOVING]
        if domain is not None:
            domain = (np.array(domain[0], float), np.array(domain[1], float))
        elif len(fixed):
            margin = m.re_laplacian
            domain = (fixed.min(axis=0) - margin, fixed.max(axis=0) + margin)
        if domain is not None:
            periodic = np.array(m.periodic_length) > 0  # periodic axes never let one go
            domain[0][periodic] = -np.inf
            domain[1][periodic] = np.inf
            domain[1][2] = np.inf  # nor does the sky
        return RunProgress(
            initial_moving=s.count(Kind.MOVING), initial_erodible=s.count(Kind.ERODIBLE),
            stage_seconds=dict.fromkeys(STAGES, 0.0), peak_kinetic=ke, excess=ke,
            excess_min=ke, domain=domain, peaks=self._peak_fields(),
            obstacle_peaks={name: {"peak_force_N": 0.0, "peak_pressure_Pa": 0.0}
                            for name in self.case.obstacles})

    # ----------------------------------------------------------------- what a run is made of
    @property
    def model(self):
        return self.case.model

    @property
    def state(self):
        return self.case.state

    @property
    def time(self) -> float:
        return self.progress.time

    @property
    def steps(self) -> int:
        return self.progress.steps

    @property
    def end_time(self) -> float:
        return self.settings.end_time

    @property
    def removed_total(self) -> dict:
        return self.progress.removed_total

    @property
    def peak_speed(self) -> float:
        return self.progress.peak_speed

    @property
    def max_front(self) -> float:
        return self.progress.max_front

    def __repr__(self) -> str:
        c = self.state.counts()
        return (f"Simulation({self.case.name}, {self.model.dim}D, l0={self.model.spacing} m, "
                f"particles={self.state.size} {c}, t={self.time:.4g}/{self.end_time:g} s, "
                f"steps={self.steps})")

    # -------------------------------------------------------------------- what it measures
    def propagation(self) -> float:
        """Propagation distance (m): the case's percentile of the snow's downslope coordinate
        (diagnostics.propagation_front); the ``front_m`` of timeseries.csv and figures."""
        return propagation_front(self.state, self.case.flow_direction, self.case.front_origin,
                                 self.case.front_percentile)

    def body(self) -> np.ndarray | None:
        """The body of the flow: snow particles with at least a quarter of the lattice
        neighbour count N0 of snow neighbours within r_e (the count output of Eq. 7). A
        particle at the tip of a sheet one or two particles thick qualifies, a detached spray
        particle does not (docs/cases.md). None before the first neighbour list.

        Computed once per step: the timeseries row and callbacks ask for it in the same step."""
        if self._body is not None and self._body[0] == (self.steps, self.state.size):
            return self._body[1]
        body = None
        nb = self.work.neighbors
        if nb is not None and nb.reference_position.shape == self.state.position.shape:
            snow = avalanche_snow(self.state)
            _, count = number_density(self.state.position, *nb.within(self.model.re_density),
                                      snow, snow, self.model.re_density, self.work.period,
                                      self.state.volumes)
            body = count >= max(1, self.model.lattice_density.count // 4)
        self._body = ((self.steps, self.state.size), body)
        return body

    def front(self) -> float:
        """Leading edge (m) along the case's flow direction: the foremost particle of the body
        of the flow (:meth:`body`, computed once per step), spray excluded."""
        return front_position(self.state, self.case.flow_direction, self.case.front_origin,
                              self.body())

    def front_and_speed(self) -> tuple[float, float]:
        """Propagation distance and largest speed now, computed once per step and particle
        count (the peaks and the timeseries row both need them; a removal in between changes
        the count and so recomputes)."""
        key = (self.steps, self.state.size)
        if self._now is None or self._now[0] != key:
            self._now = (key, (self.propagation(), max_speed(self.state)))
        return self._now[1]

    def energy_scale(self) -> float:
        """J: the larger of the peak kinetic energy so far and the energy of lifting the
        snow by one particle spacing (so that a fluid at rest has a scale too)."""
        p = self.progress
        snow = (p.initial_moving + p.initial_erodible) * self.model.particle_mass
        g = float(np.linalg.norm(self.model.gravity_vector))
        return max(p.peak_kinetic, snow * g * self.model.spacing)

    def _peak_fields(self):
        m = self.model
        if self.case.raster is not None:
            r = self.case.raster
            return PeakFields(r.grid, m.spacing, m.dim, r.cos_slope, m.material.density)
        fixed = self.state.position[self.state.kind != Kind.MOVING]
        domain = self.work.walls.domain()
        if domain is not None:  # surface walls: the domain without its margin, or the snow's
            lo = np.array(domain[0], float) + m.re_laplacian
            hi = np.array(domain[1], float) - m.re_laplacian
            p = self.state.position
            lo = np.where(np.isfinite(lo), lo, p.min(axis=0))
            hi = np.where(np.isfinite(hi), hi, p.max(axis=0))
        elif len(fixed):
            lo, hi = fixed.min(axis=0), fixed.max(axis=0)
        else:
            return None
        cs = 2 * m.spacing
        nx = max(1, int(np.ceil((hi[0] - lo[0]) / cs)))
        if m.dim == 2:
            grid = Grid(float(lo[0]), -0.5 * cs, cs, nx, 1)
        else:
            grid = Grid(float(lo[0]), float(lo[1]), cs, nx,
                        max(1, int(np.ceil((hi[1] - lo[1]) / cs))))
        return PeakFields(grid, m.spacing, m.dim, np.ones(grid.nx * grid.ny),
                          m.material.density)

    def initial_pressure(self) -> None:
        """Give a state that starts with p = 0 everywhere the pressure of its first step.

        The critical stress tau0 = c + p tan(phi) (Eq. 22) uses the pressure of the previous
        step; at t = 0 there is none, and a snow layer would start as a Newtonian fluid for a
        step or two and slide off a slope flatter than phi (measured: 8 % of the flowing speed
        in the coulomb-slope validation). One trial step on a copy gives the pressure (and
        eta') of the loaded initial state; the state itself is not advanced."""
        if self.model.rheology.is_newtonian or self.state.pressure.any():
            return
        trial = self.state.copy()
        dt = self.model.stable_dt(0.0, self.model.dynamic_viscosity)
        step(trial, self.model, Workspace(self.model, self.case.walls), dt)
        order = np.argsort(trial.particle_id)
        back = order[np.searchsorted(trial.particle_id[order], self.state.particle_id)]
        self.state.pressure = trial.pressure[back].copy()

    # --------------------------------------------------------------------------- the loop
    def run(self) -> dict:
        """Advance to end_time with the writers on their schedules; returns the summary.

        BLAS is held to one thread for the run (threadpoolctl): the CG solvers' dot products
        then give the same bits whatever OPENBLAS_NUM_THREADS says, so that a run repeats
        bit for bit at a given numba thread count (and a busy core does not slow BLAS)."""
        with threadpool_limits(limits=1, user_api="blas"):
            return self._run()

    def _run(self) -> dict:
        wall0 = time.perf_counter()
        if self.steps == 0:
            self.initial_pressure()
        self._start_writers()
        handlers = self._catch_signals()
        bar = self._progress_bar()
        every_step = [w for w in self.writers if isinstance(w.schedule, EveryStep)]
        scheduled = [w for w in self.writers if not isinstance(w.schedule, EveryStep)]
        try:
            while self.time < self.end_time - 1e-12 and self.progress.stopped is None:
                info = self._advance()
                for callback in self.default_callbacks:
                    callback(self, info)
                self._write(every_step, info)
                for callback in self.callbacks:
                    callback(self, info)
                self._write(scheduled, info)
                if self.stop_signal is not None:
                    self._write_summary("interrupted", time.perf_counter() - wall0)
                    raise RunInterrupted(self.stop_signal, self.steps, self.time)
                if bar is not None:
                    rate = self.steps / (time.perf_counter() - wall0)
                    bar.set_postfix_str(f"dt={info.dt:.2e} s, {rate:.1f} steps/s")
                    bar.update(info.dt)
            for w in self.writers:
                w.finish(self)
        except OSError as e:  # a full disk, a folder removed under the run
            err = SimulationError(
                f"writing the output failed at step {self.steps}, t = {self.time:.6g} s "
                f"({e.strerror or e}: {e.filename or self.out_dir}); every file written "
                "atomically is whole and the last checkpoint is kept: free space and "
                f"continue with snowmps resume {self.out_dir}")
            self._try_summary(f"failed: {err}", time.perf_counter() - wall0)
            raise err from None
        except SimulationError as e:
            self._try_summary(f"failed: {e}", time.perf_counter() - wall0)
            raise
        finally:
            for sig, old in handlers.items():
                signal.signal(sig, old)
            if bar is not None:
                bar.close()
            for w in self.writers:
                w.close()
        return self._write_summary("finished", time.perf_counter() - wall0)

    def _advance(self):
        """One step of the adaptive size, the clock and the counters moved on."""
        s, p = self.state, self.progress
        eta_max = max(float(s.viscosity.max(initial=0.0)), self.model.dynamic_viscosity)
        dt = _step_to_end(self.model.stable_dt(max_speed(s), eta_max), self.end_time - p.time)
        self.step_started = time.perf_counter()
        self.speed_before = max_speed(s)
        info = self._step(dt)
        p.time += dt
        p.steps += 1
        for k, v in info.seconds.items():
            p.stage_seconds[k] += v
        p.deposited_total += info.deposited
        p.eroded_total += info.eroded
        return info

    def _step(self, dt: float):
        """One step; a solver that chokes on non-finite input (pyamg and scipy raise
        ValueError) becomes a SimulationError naming the step, the time and the field."""
        try:
            return step(self.state, self.model, self.work, dt)
        except (ValueError, ArithmeticError, np.linalg.LinAlgError) as e:
            bad = nonfinite(self.state)
            where = f"at step {self.steps + 1}, t = {self.time + dt:.6g} s (dt = {dt:.3g} s)"
            if bad:
                raise SimulationError(f"non-finite {', '.join(bad)} {where}; the last "
                                      "checkpoint is kept") from None
            raise SimulationError(f"the step failed {where}: {e}; the last checkpoint is "
                                  "kept") from None

    def _write(self, writers, info) -> None:
        for w in writers:
            if w.schedule.due(self):
                w.schedule.advance(self)  # before writing: a checkpoint keeps the next time
                w.write(self, info)

    def _start_writers(self) -> None:
        """The output folder, its record and running summary, and the writers, which take
        the schedules a checkpoint kept."""
        if self.out_dir is None:
            return
        s = self.settings
        self.out_dir.mkdir(parents=True, exist_ok=True)
        check_disk(self.out_dir, output_bytes(self.state.size, s.end_time - self.time,
                                              s.output_interval, s.keep_checkpoints,
                                              s.write_snapshots))
        if not self.resumed:
            write_record(self.out_dir, self.case, self.model, self.command)
        self._write_summary("running", 0.0)
        self.writers = default_writers(self)
        for w in self.writers:
            if w.name in self.progress.schedules:
                w.schedule = self.progress.schedules[w.name]
            self.progress.schedules[w.name] = w.schedule
            w.start(self)

    def _catch_signals(self) -> dict:
        """SIGINT and SIGTERM stop the run at the end of the step, with a checkpoint."""
        handlers = {}
        if self.out_dir is not None and threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                handlers[sig] = signal.signal(sig, self._signal)
        return handlers

    def _signal(self, signum, _frame) -> None:
        self.stop_signal = signum

    def _progress_bar(self):
        if not self.show_progress:
            return None
        from tqdm import tqdm

        return tqdm(total=self.end_time, initial=self.time, unit="s(sim)", file=sys.stderr,
                    mininterval=1.0, bar_format="{l_bar}{bar}| {n:.3f}/{total:.3f} s "
                                                "[{elapsed}<{remaining}{postfix}]")

    # ------------------------------------------------------------- checkpoints and resume
    def checkpoint(self) -> Path | None:
        """Write a checkpoint now (atomically) and keep the last few; returns its path."""
        if self.out_dir is None:
            return None
        # a fresh preconditioner after every checkpoint, in the uninterrupted run as in a
        # resumed one: the runs then stay bitwise identical
        self.work.invalidate_solvers()
        record = {"case": self.case, "settings": self.settings, "progress": self.progress,
                  "neighbors": self.work.neighbors, "builds": self.work.builds}
        return save_checkpoint(self.out_dir / "checkpoints", record, self.steps,
                               self.settings.keep_checkpoints)

    @classmethod
    def resume(cls, run_dir: str | Path, progress: bool = True) -> "Simulation":
        """The simulation of ``run_dir`` at its latest checkpoint, ready to ``run()`` on."""
        data = load_latest(Path(run_dir))
        s = data["settings"]
        sim = cls(data["case"], run_dir, end_time=s.end_time, output_interval=s.output_interval,
                  progress=progress, write_snapshots=s.write_snapshots,
                  checkpoint_interval=s.checkpoint_interval,
                  checkpoint_wall_interval=s.checkpoint_wall_interval,
                  keep_checkpoints=s.keep_checkpoints, allow_unconverged=s.allow_unconverged,
                  max_step_fraction=s.max_step_fraction,
                  energy_growth_fraction=s.energy_growth_fraction,
                  stop_at_rest=s.stop_at_rest, rest_fraction=s.rest_fraction)
        sim.progress = data["progress"]
        sim.work.neighbors = data["neighbors"]
        sim.work.builds = data["builds"]
        sim.resumed = True
        return sim

    # ----------------------------------------------------------------------- the summary
    def summary(self, status: str, wall: float) -> dict:
        p, m = self.progress, self.model
        return {
            "status": status,
            "case": self.case.name,
            "description": self.case.description,
            "parameters": self.case.parameters,
            "model": m.as_dict(),
            "versions": versions(),
            "command": self.command,
            "end_time_s": self.end_time,
            "time_s": self.time,
            # why the run ended before end_time_s ("at rest"), and when; None: it did not
            "stopped": p.stopped,
            "stopped_at_s": self.time if p.stopped else None,
            "steps": self.steps,
            "wall_seconds": wall,
            "stage_seconds": p.stage_seconds,
            "particles": self.state.counts(),
            "initial_moving": p.initial_moving,
            "mass_balance": {
                "particle_mass_kg": m.particle_mass,
                "initial_moving": p.initial_moving,
                "initial_erodible": p.initial_erodible,
                "deposited_particles": p.deposited_total,
                "entrained_particles": p.eroded_total,
                "deposited_mass_kg": p.deposited_total * m.particle_mass,
                "entrained_mass_kg": p.eroded_total * m.particle_mass,
                "snow_particles_now": self.state.snow,
                "removed_particles": dict(p.removed_total),
                "unconverged_solves": p.unconverged_solves,
                # the scenario's release and cover (area x thickness x density) beside the
                # particles laid for them
                "defined": snow_masses(self.case, p.initial_moving, p.initial_erodible),
            },
            "final": {"front_m": self.propagation(), "leading_edge_m": self.front(),
                      "max_speed_m_s": max_speed(self.state),
                      "kinetic_energy_J": kinetic_energy(self.state, m.particle_mass)},
            "results": {"runout_m": p.max_front, "peak_speed_m_s": p.peak_speed},
            "obstacles": obstacle_results(self),
            # settings beyond what the validations checked (validity.py)
            "outside_validated": outside_validated(self.case),
            "rasters": self.rasters,
            "neighbor_builds": self.work.builds,
            "preconditioner_setups": self.work.solver.setups,
        }

    def _try_summary(self, status: str, wall: float) -> None:
        """Mark summary.json failed if the disk lets us (it may be the disk that failed)."""
        if self.out_dir is not None:
            try:
                self._write_summary(status, wall)
            except OSError:
                pass

    def _write_summary(self, status: str, wall: float) -> dict:
        s = self.summary(status, wall)
        if self.out_dir is not None:
            write_text(self.out_dir / "summary.json", json.dumps(s, indent=2, default=float))
        return s
