"""A run: adaptive time stepping of a case, with output writers on a schedule.

``Simulation(case, out_dir).run()`` advances the state to ``end_time`` with the time step of
:meth:`snowmps.model.MPSModel.stable_dt`, writes a VTU snapshot every ``output_interval`` of
simulated time, one ``timeseries.csv`` row per step, and ``summary.json`` at the end (also
written, with ``"status": "running"``, at the start). A NaN or infinite value stops the run.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from .cases.base import Case
from .diagnostics import (avalanche_snow, front_position, kinetic_energy, max_speed,
                          propagation_front)
from .output.atomic import write_text
from .output.record import versions
from .output.timeseries import TimeseriesWriter
from .operators import number_density
from .output.vtu import SnapshotSeries
from .state import Kind
from .timestep import STAGES, Workspace, step


class SimulationError(RuntimeError):
    """The run cannot go on (non-finite values); the message names step, time and cause."""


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
                 energy_growth_fraction: float = 0.25, command: list[str] | None = None):
        self.case = case
        self.command = list(sys.argv if command is None else command)  # for the record
        self.model = case.model
        self.state = case.state
        self.end_time = case.end_time if end_time is None else float(end_time)
        self.output_interval = (case.output_interval if output_interval is None
                                else float(output_interval))
        self.out_dir = Path(out_dir) if out_dir is not None else None
        self.progress = progress
        self.write_snapshots = write_snapshots and self.out_dir is not None
        self.callbacks = callbacks or []
        self.work = Workspace(self.model)
        self.time = 0.0
        self.steps = 0
        self.stage_seconds = {s: 0.0 for s in STAGES}
        self.initial_moving = self.state.count(Kind.MOVING)
        self.initial_erodible = self.state.count(Kind.ERODIBLE)
        self.deposited_total = 0
        self.eroded_total = 0
        self._body: tuple | None = None
        self._now: tuple | None = None  # ((steps, particles), (propagation, max speed))
        self.next_output = self.output_interval
        # checkpoints (output/checkpoint.py): every checkpoint_interval of simulated time
        # (default: 10 output intervals) and every checkpoint_wall_interval seconds of wall time
        self.checkpoint_interval = (10 * self.output_interval if checkpoint_interval is None
                                    else float(checkpoint_interval))
        self.checkpoint_wall_interval = float(checkpoint_wall_interval)
        self.keep_checkpoints = int(keep_checkpoints)
        self.next_checkpoint = self.checkpoint_interval
        self.snapshot_entries: list = []
        self.resumed = False
        self._stop_signal: int | None = None
        # blow-up detection: a pressure solve that does not converge stops the run unless
        # allowed (then counted); no particle may move more than max_step_fraction l0 a step
        self.allow_unconverged = allow_unconverged
        self.max_step_fraction = float(max_step_fraction)
        self.unconverged_solves = 0
        # energy growing without a source (docs/robustness.md): kinetic energy minus the work
        # gravity did on the moving snow can only fall (viscosity, collisions, deposition and
        # removal take energy out, nothing else puts it in); growth above
        # energy_growth_fraction of the energy scale stops the run
        self.energy_growth_fraction = float(energy_growth_fraction)
        self.gravity_work = 0.0
        self.peak_kinetic = kinetic_energy(self.state, self.model.particle_mass)
        self.excess_min = self.peak_kinetic
        self.excess = self.peak_kinetic
        # particles leaving the domain (beyond the walls' bounding box by r_e,lap, sideways or
        # below; upwards they come back) are removed
        pos = self.state.position[self.state.kind != Kind.MOVING]
        margin = self.model.re_laplacian
        self.domain = ((pos.min(axis=0) - margin, pos.max(axis=0) + margin) if len(pos)
                       else None)
        if self.domain is not None:  # periodic axes never let a particle go, nor does the sky
            periodic = np.array(self.model.periodic_length) > 0
            self.domain[0][periodic] = -np.inf
            self.domain[1][periodic] = np.inf
            self.domain[1][2] = np.inf
        self.removed_total = {"moving": 0}
        self.removed_step = 0
        self.peaks = self._peak_fields()
        # whole-run figures for the summary: runout (largest front), peak speed, and per
        # obstacle the peak force magnitude and peak pressure
        self.max_front = float("nan")
        self.peak_speed = 0.0
        self.obstacle_peaks = {name: {"peak_force_N": 0.0, "peak_pressure_Pa": 0.0}
                               for name in self.obstacles}
        self.rasters: dict | None = None

    def __repr__(self) -> str:
        c = self.state.counts()
        return (f"Simulation({self.case.name}, {self.model.dim}D, l0={self.model.spacing} m, "
                f"particles={self.state.size} {c}, t={self.time:.4g}/{self.end_time:g} s, "
                f"steps={self.steps})")

    def propagation(self) -> float:
        """Propagation distance (m): the case's percentile of the snow's downslope coordinate
        (diagnostics.propagation_front); the ``front_m`` of timeseries.csv and figures."""
        return propagation_front(self.state, self.case.flow_direction, self.case.front_origin,
                                 getattr(self.case, "front_percentile", 99.0))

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
                                      snow, snow, self.model.re_density, self.work.period)
            body = count >= max(1, self.model.lattice_density.count // 4)
        self._body = ((self.steps, self.state.size), body)
        return body

    def front(self) -> float:
        """Leading edge (m) along the case's flow direction: the foremost particle of the body
        of the flow (:meth:`body`, computed once per step), spray excluded."""
        return front_position(self.state, self.case.flow_direction, self.case.front_origin,
                              self.body())

    def _front_and_speed(self) -> tuple[float, float]:
        """Propagation distance and largest speed now, computed once per step and particle
        count (the peaks and the timeseries row both need them; a removal in between changes
        the count and so recomputes)."""
        key = (self.steps, self.state.size)
        if self._now is None or self._now[0] != key:
            self._now = (key, (self.propagation(), max_speed(self.state)))
        return self._now[1]

    def _track_peaks(self) -> None:
        """Runout (largest propagation distance) and peak speed so far, every step."""
        front, speed = self._front_and_speed()
        self.max_front = float(np.fmax(self.max_front, front))  # NaN (no snow) is skipped
        self.peak_speed = max(self.peak_speed, speed)

    def _row(self, info, wall) -> dict:
        front, speed = self._front_and_speed()
        c = self.state.counts()
        snow = c["moving"] + c["erodible"]
        return dict(step=self.steps, time_s=self.time, dt_s=info.dt, moving=c["moving"],
                    inner_wall=c["inner_wall"], dummy_wall=c["dummy_wall"],
                    erodible=c["erodible"], erodible_initial=self.initial_erodible,
                    deposited=info.deposited, eroded=info.eroded,
                    deposited_total=self.deposited_total, eroded_total=self.eroded_total,
                    snow_total=snow, snow_mass_kg=snow * self.model.particle_mass,
                    removed=self.removed_step, removed_total=self.removed_total["moving"],
                    kinetic_energy_J=kinetic_energy(self.state, self.model.particle_mass),
                    gravity_work_J=self.gravity_work,
                    energy_growth_J=self.excess - self.excess_min,
                    max_speed_m_s=speed, front_m=front, leading_edge_m=self.front(),
                    free_surface=info.free_surface, collisions=info.collisions,
                    solve_iterations=info.solve.iterations,
                    solve_residual=float(info.solve.residual),
                    viscous_iterations=info.viscous.iterations if info.viscous else 0,
                    max_viscosity_Pa_s=float(self.state.viscosity.max(initial=0.0)),
                    wall_seconds=wall)

    def _peak_fields(self):
        from .output.rasters import Grid, PeakFields

        if self.case.raster is not None:
            grid, cos = self.case.raster
            return PeakFields(grid, self.model.spacing, self.model.dim, cos,
                              self.model.density)
        fixed = self.state.position[self.state.kind != Kind.MOVING]
        if not len(fixed):
            return None
        cs = 2 * self.model.spacing
        lo, hi = fixed.min(axis=0), fixed.max(axis=0)
        nx = max(1, int(np.ceil((hi[0] - lo[0]) / cs)))
        if self.model.dim == 2:
            grid = Grid(float(lo[0]), -0.5 * cs, cs, nx, 1)
        else:
            grid = Grid(float(lo[0]), float(lo[1]), cs, nx,
                        max(1, int(np.ceil((hi[1] - lo[1]) / cs))))
        return PeakFields(grid, self.model.spacing, self.model.dim,
                          np.ones(grid.nx * grid.ny), self.model.density)

    @property
    def obstacles(self) -> list[str]:
        return list(self.case.parameters.get("obstacles", []))

    def obstacle_results(self) -> dict:
        """Per named obstacle: peak force and pressure so far, snow retained upstream of it
        and snow that passed it (diagnostics.obstacle_retention)."""
        from .diagnostics import obstacle_retention

        toe = self.case.parameters.get("runout_start_x_m", -np.inf)
        masses = obstacle_retention(self.state, len(self.obstacles), self.case.flow_direction,
                                    self.model.particle_mass, toe)
        return {name: {**self.obstacle_peaks[name], **masses[k]}
                for k, name in enumerate(self.obstacles)}

    def _force_rows(self) -> list[dict]:
        """One row per named obstacle: the pressure force of the snow on it and its peak
        pressure (physics/forces.py)."""
        from .physics.forces import obstacle_forces

        st, m, nb = self.state, self.model, self.work.neighbors
        f, peak = obstacle_forces(st.position, st.pressure, st.kind == Kind.MOVING, st.tag,
                                  nb.indptr, nb.indices, len(self.obstacles), m.re_density,
                                  m.lattice_density.n0, m.dim, m.particle_volume,
                                  self.work.period, st.volumes)
        return [dict(step=self.steps, time_s=self.time, obstacle=name, Fx_N=f[k, 0],
                     Fy_N=f[k, 1], Fz_N=f[k, 2], F_N=float(np.linalg.norm(f[k])),
                     peak_pressure_Pa=peak[k]) for k, name in enumerate(self.obstacles)]

    def _check_step(self, info, speed_before: float) -> None:
        """Blow-up checks after a step (docs/robustness.md)."""
        self._check_finite(info)
        solves = [("pressure", info.solve)] + ([("viscous", info.viscous)] if info.viscous
                                               else [])
        for name, sol in solves:
            if not sol.converged:
                if not self.allow_unconverged:
                    raise SimulationError(
                        f"the {name} solve did not converge at step {self.steps}, "
                        f"t = {self.time:.6g} s (residual {sol.residual:.2e} after "
                        f"{sol.iterations} iterations); the last checkpoint is kept. "
                        "Pass --allow-unconverged to continue with a warning")
                self.unconverged_solves += 1
        moved = max(speed_before, max_speed(self.state)) * info.dt
        if moved > self.max_step_fraction * self.model.spacing:
            raise SimulationError(
                f"particles moved {moved / self.model.spacing:.2f} l0 in one step at step "
                f"{self.steps}, t = {self.time:.6g} s (limit {self.max_step_fraction:g} l0): "
                "the run is blowing up; the last checkpoint is kept")
        self._check_energy(info.dt)

    def energy_scale(self) -> float:
        """J: the larger of the peak kinetic energy so far and the energy of lifting the
        snow by one particle spacing (so that a fluid at rest has a scale too)."""
        snow = (self.initial_moving + self.initial_erodible) * self.model.particle_mass
        g = float(np.linalg.norm(self.model.gravity_vector))
        return max(self.peak_kinetic, snow * g * self.model.spacing)

    def _check_energy(self, dt: float) -> None:
        """Energy growth without a source: E_k - W_g may only fall.

        W_g, the work of gravity on the moving particles, is summed as m dt sum(g . u^{n+1}):
        positions advance by u^{n+1} dt (Eqs. 11, 14), so this is the potential energy
        released, also along periodic axes where heights wrap."""
        m = self.model.particle_mass
        u = self.state.velocity[self.state.kind == Kind.MOVING]
        self.gravity_work += m * dt * float((u @ self.model.gravity_vector).sum())
        ke = 0.5 * m * float((u * u).sum())
        self.peak_kinetic = max(self.peak_kinetic, ke)
        self.excess = ke - self.gravity_work
        self.excess_min = min(self.excess_min, self.excess)
        growth = self.excess - self.excess_min
        if growth > self.energy_growth_fraction * self.energy_scale():
            raise SimulationError(
                f"energy grew without a source at step {self.steps}, t = {self.time:.6g} s: "
                f"kinetic energy minus gravity work rose by {growth:.4g} J, more than "
                f"{self.energy_growth_fraction:g} x the energy scale {self.energy_scale():.4g} J;"
                " the run is blowing up; the last checkpoint is kept")

    def _remove_escaped(self) -> int:
        """Remove moving particles outside the domain box; returns how many."""
        if self.domain is None:
            return 0
        lo, hi = self.domain
        p = self.state.position
        out = (self.state.kind == Kind.MOVING) & ((p < lo) | (p > hi)).any(axis=1)
        n = int(out.sum())
        if n:
            self.state.permute(~out)
            self.work.neighbors = None
            self.work.solver.invalidate()
            self.work.viscous_solver.invalidate()
            self.removed_total["moving"] += n
        return n

    def _step(self, dt: float):
        """One step; a solver that chokes on non-finite input (pyamg and scipy raise
        ValueError) becomes a SimulationError naming the step, the time and the field."""
        try:
            return step(self.state, self.model, self.work, dt)
        except (ValueError, ArithmeticError, np.linalg.LinAlgError) as e:
            bad = self._nonfinite()
            where = f"at step {self.steps + 1}, t = {self.time + dt:.6g} s (dt = {dt:.3g} s)"
            if bad:
                raise SimulationError(f"non-finite {', '.join(bad)} {where}; the last "
                                      "checkpoint is kept") from None
            raise SimulationError(f"the step failed {where}: {e}; the last checkpoint is "
                                  "kept") from None

    def _nonfinite(self) -> list[str]:
        """The state fields holding a NaN or an infinity."""
        return [name for name in ("position", "velocity", "pressure")
                if not np.isfinite(getattr(self.state, name)).all()]

    def _check_finite(self, info) -> None:
        bad = self._nonfinite()
        if bad:
            raise SimulationError(f"non-finite {', '.join(bad)} at step {self.steps}, "
                                  f"t = {self.time:.6g} s (dt = {info.dt:.3g} s)")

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
        work = Workspace(self.model)
        dt = self.model.stable_dt(0.0, self.model.dynamic_viscosity)
        step(trial, self.model, work, dt)
        order = np.argsort(trial.particle_id)
        back = order[np.searchsorted(trial.particle_id[order], self.state.particle_id)]
        self.state.pressure = trial.pressure[back].copy()

    def _check_mass(self) -> None:
        """Moving + erodible snow stays the initial total exactly (Eq. 23 only relabels)."""
        snow = self.state.snow + self.removed_total["moving"]
        if snow != self.initial_moving + self.initial_erodible:
            raise SimulationError(f"snow particle count {snow} != initial "
                                  f"{self.initial_moving + self.initial_erodible} at step "
                                  f"{self.steps}, t = {self.time:.6g} s")
        c = self.state.counts()
        if c["moving"] != (self.initial_moving - self.deposited_total + self.eroded_total
                           - self.removed_total["moving"]):
            raise SimulationError(f"moving count {c['moving']} does not match the transitions "
                                  f"at step {self.steps}")

    def checkpoint(self) -> Path | None:
        """Write a checkpoint now (atomically) and keep the last few; returns its path."""
        from .output.checkpoint import save_checkpoint

        if self.out_dir is None:
            return None
        # a fresh preconditioner after every checkpoint, in the uninterrupted run as in a
        # resumed one: the runs then stay bitwise identical
        self.work.solver.invalidate()
        self.work.viscous_solver.invalidate()
        return save_checkpoint(self, self.out_dir / "checkpoints", self.keep_checkpoints)

    @classmethod
    def resume(cls, run_dir: str | Path, progress: bool = True) -> "Simulation":
        """The simulation of ``run_dir`` at its latest checkpoint, ready to ``run()`` on."""
        from .output.checkpoint import load_latest

        return load_latest(Path(run_dir), progress=progress)

    def _signal(self, signum, _frame) -> None:
        self._stop_signal = signum

    def run(self) -> dict:
        """Advance to end_time with the writers on their schedules; returns the summary.

        BLAS is held to one thread for the run (threadpoolctl): the CG solvers' dot products
        then give the same bits whatever OPENBLAS_NUM_THREADS says, so that a run repeats
        bit for bit at a given numba thread count (and a busy core does not slow BLAS)."""
        from threadpoolctl import threadpool_limits

        with threadpool_limits(limits=1, user_api="blas"):
            return self._run()

    def _run(self) -> dict:
        import signal

        wall0 = time.perf_counter()
        last_checkpoint_wall = wall0
        if self.steps == 0:
            self.initial_pressure()
        series = ts = forces = None
        if self.out_dir is not None:
            from .output.disk import check_disk, output_bytes

            self.out_dir.mkdir(parents=True, exist_ok=True)
            check_disk(self.out_dir, output_bytes(self.state.size, self.end_time - self.time,
                                                  self.output_interval, self.keep_checkpoints,
                                                  self.write_snapshots))
            if not self.resumed:
                self._write_record()
            self._write_summary("running", 0.0)
            ts = TimeseriesWriter(self.out_dir / "timeseries.csv",
                                  resume_after_step=self.steps if self.resumed else None)
            if self.obstacles:
                from .output.timeseries import FORCE_COLUMNS

                forces = TimeseriesWriter(self.out_dir / "obstacle_forces.csv",
                                          resume_after_step=self.steps if self.resumed else None,
                                          columns=FORCE_COLUMNS)
            if self.write_snapshots:
                series = SnapshotSeries(self.out_dir)
                series.entries = list(self.snapshot_entries)
                if not self.resumed:
                    series.write(self.time, self.state)
        handlers = {}
        if self.out_dir is not None:
            import threading

            if threading.current_thread() is threading.main_thread():
                for sig in (signal.SIGINT, signal.SIGTERM):
                    handlers[sig] = signal.signal(sig, self._signal)
        bar = self._progress_bar()
        try:
            while self.time < self.end_time - 1e-12:
                eta_max = max(float(self.state.viscosity.max(initial=0.0)),
                              self.model.dynamic_viscosity)
                dt = _step_to_end(self.model.stable_dt(max_speed(self.state), eta_max),
                                  self.end_time - self.time)
                t_step = time.perf_counter()
                speed_before = max_speed(self.state)
                info = self._step(dt)
                self.time += dt
                self.steps += 1
                for k, v in info.seconds.items():
                    self.stage_seconds[k] += v
                self.deposited_total += info.deposited
                self.eroded_total += info.eroded
                self._check_step(info, speed_before)
                force_rows = self._force_rows() if self.obstacles else []
                self._track_peaks()
                if self.peaks is not None:
                    self.peaks.update(self.state)
                self.removed_step = self._remove_escaped()
                self._check_mass()
                if ts is not None:
                    ts.write(self._row(info, time.perf_counter() - t_step))
                for row in force_rows:
                    if forces is not None:
                        forces.write(row)
                    peak = self.obstacle_peaks[row["obstacle"]]
                    peak["peak_force_N"] = max(peak["peak_force_N"], row["F_N"])
                    peak["peak_pressure_Pa"] = max(peak["peak_pressure_Pa"],
                                                   float(row["peak_pressure_Pa"]))
                for cb in self.callbacks:
                    cb(self, info)
                if self.time >= self.next_output - 1e-12:
                    t_out = time.perf_counter()
                    if series is not None:
                        series.write(self.time, self.state)
                    if ts is not None:
                        ts.flush()
                    if forces is not None:
                        forces.flush()
                    self.stage_seconds.setdefault("output", 0.0)
                    self.stage_seconds["output"] += time.perf_counter() - t_out
                    self.next_output += self.output_interval
                if series is not None:
                    self.snapshot_entries = list(series.entries)
                now = time.perf_counter()
                due = (self.time >= self.next_checkpoint - 1e-12
                       or now - last_checkpoint_wall >= self.checkpoint_wall_interval
                       or self._stop_signal is not None)
                if due and self.out_dir is not None:
                    if ts is not None:
                        ts.flush()
                    if forces is not None:
                        forces.flush()
                    while self.next_checkpoint <= self.time + 1e-12:
                        self.next_checkpoint += self.checkpoint_interval
                    self.checkpoint()
                    last_checkpoint_wall = time.perf_counter()
                if self._stop_signal is not None:
                    self._write_summary("interrupted", time.perf_counter() - wall0)
                    raise RunInterrupted(self._stop_signal, self.steps, self.time)
                if bar is not None:
                    elapsed = time.perf_counter() - wall0
                    rate = self.steps / elapsed
                    bar.set_postfix_str(f"dt={dt:.2e} s, {rate:.1f} steps/s")
                    bar.update(dt)
            if series is not None and series.entries[-1][0] < self.time - 1e-12:
                series.write(self.time, self.state)  # the end state, off the output schedule
                self.snapshot_entries = list(series.entries)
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
            if ts is not None:
                ts.close()
            if forces is not None:
                forces.close()
        wall = time.perf_counter() - wall0
        if self.out_dir is not None:
            self._write_final_state()
            if self.peaks is not None:
                self.rasters = self.peaks.write(self.out_dir / "rasters", self.case.name,
                                                self.state)
        return self._write_summary("finished", wall)

    def _write_final_state(self) -> None:
        """``final_state.npz``: the particle arrays at the end, sorted by particle id."""
        from .output.atomic import atomic_path
        from .state import PER_PARTICLE_SCALARS

        order = np.argsort(self.state.particle_id)
        arrays = {k: getattr(self.state, k)[order] for k in
                  ("position", "velocity", "kind") + PER_PARTICLE_SCALARS}
        with atomic_path(self.out_dir / "final_state.npz") as tmp:
            with open(tmp, "wb") as f:
                np.savez(f, **arrays)

    def _progress_bar(self):
        if not self.progress:
            return None
        from tqdm import tqdm

        return tqdm(total=self.end_time, unit="s(sim)", file=sys.stderr, mininterval=1.0,
                    bar_format="{l_bar}{bar}| {n:.3f}/{total:.3f} s [{elapsed}<{remaining}"
                               "{postfix}]")

    def summary(self, status: str, wall: float) -> dict:
        return {
            "status": status,
            "case": self.case.name,
            "description": self.case.description,
            "parameters": self.case.parameters,
            "model": self.model.as_dict(),
            "versions": versions(),
            "command": self.command,
            "end_time_s": self.end_time,
            "time_s": self.time,
            "steps": self.steps,
            "wall_seconds": wall,
            "stage_seconds": self.stage_seconds,
            "particles": self.state.counts(),
            "initial_moving": self.initial_moving,
            "mass_balance": {
                "particle_mass_kg": self.model.particle_mass,
                "initial_moving": self.initial_moving,
                "initial_erodible": self.initial_erodible,
                "deposited_particles": self.deposited_total,
                "entrained_particles": self.eroded_total,
                "deposited_mass_kg": self.deposited_total * self.model.particle_mass,
                "entrained_mass_kg": self.eroded_total * self.model.particle_mass,
                "snow_particles_now": self.state.snow,
                "removed_particles": dict(self.removed_total),
                "unconverged_solves": self.unconverged_solves,
            },
            "final": {"front_m": self.propagation(), "leading_edge_m": self.front(),
                      "max_speed_m_s": max_speed(self.state),
                      "kinetic_energy_J": kinetic_energy(self.state, self.model.particle_mass)},
            "results": {"runout_m": self.max_front, "peak_speed_m_s": self.peak_speed},
            "obstacles": self.obstacle_results(),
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

    def _write_record(self) -> None:
        """The reproducibility record: ``run.json`` (command line, versions of snowmps and of
        every dependency, platform, threads, the case's parameters) and, for a scenario,
        ``scenario.toml``, the resolved scenario with every default filled in, which
        ``snowmps run`` takes as it is to repeat the run."""
        from .output.record import write_record

        write_record(self.out_dir, self.case, self.model, self.command)

    def _write_summary(self, status: str, wall: float) -> dict:
        s = self.summary(status, wall)
        if self.out_dir is not None:
            write_text(self.out_dir / "summary.json", json.dumps(s, indent=2, default=float))
        return s
