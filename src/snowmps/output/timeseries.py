"""``timeseries.csv``: one row per step, appended in whole lines.

The file is line-buffered, so each row reaches the operating system whole at its own step (a
reader of a running case sees every finished step); it is synced to disk (fsync) at every
output and checkpoint. A row cut short by a crash is dropped by the readers below."""

from __future__ import annotations

import csv
import os
from pathlib import Path

COLUMNS = ("step", "time_s", "dt_s", "moving", "inner_wall", "dummy_wall", "erodible",
           "erodible_initial", "deposited", "eroded", "deposited_total", "eroded_total",
           "snow_total", "snow_mass_kg", "removed", "removed_total",
           "kinetic_energy_J", "gravity_work_J", "energy_growth_J", "max_speed_m_s", "front_m",
           "leading_edge_m", "free_surface", "collisions",
           "solve_iterations", "solve_residual", "viscous_iterations", "max_viscosity_Pa_s",
           "wall_seconds")


class TimeseriesWriter:
    """Writes ``timeseries.csv``; with ``resume_after_step`` it keeps the rows of steps up to
    that one (a resumed run's checkpoint) and appends after them, so that no row is lost or
    written twice."""

    def __init__(self, path: Path, resume_after_step: int | None = None,
                 columns: tuple = COLUMNS):
        self.columns = tuple(columns)
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if resume_after_step is not None and self.path.exists():
            from .atomic import write_text

            lines = _whole_rows(self.path.read_text().splitlines())
            keep = [lines[0]] + [ln for ln in lines[1:]
                                 if ln.split(",", 1)[0].isdigit()
                                 and int(ln.split(",", 1)[0]) <= resume_after_step]
            write_text(self.path, "\n".join(keep) + "\n")
            self._file = open(self.path, "a", newline="", buffering=1)
            self._csv = csv.writer(self._file)
            return
        self._file = open(self.path, "w", newline="", buffering=1)
        self._csv = csv.writer(self._file)
        self._csv.writerow(self.columns)
        self.flush()

    def write(self, row: dict) -> None:
        self._csv.writerow([_fmt(row[c]) for c in self.columns])

    def flush(self) -> None:
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        if not self._file.closed:
            self.flush()
            self._file.close()


def timeseries_row(sim, info, wall_seconds: float) -> dict:
    """The row of ``timeseries.csv`` for the step just taken (after the default callbacks:
    the counts after any removal)."""
    from ..diagnostics import kinetic_energy

    p, state, m = sim.progress, sim.state, sim.model
    front, speed = sim.front_and_speed()
    c = state.counts()
    snow = c["moving"] + c["erodible"]
    return dict(step=p.steps, time_s=p.time, dt_s=info.dt, moving=c["moving"],
                inner_wall=c["inner_wall"], dummy_wall=c["dummy_wall"],
                erodible=c["erodible"], erodible_initial=p.initial_erodible,
                deposited=info.deposited, eroded=info.eroded,
                deposited_total=p.deposited_total, eroded_total=p.eroded_total,
                snow_total=snow, snow_mass_kg=snow * m.particle_mass,
                removed=p.removed_step, removed_total=p.removed_total["moving"],
                kinetic_energy_J=kinetic_energy(state, m.particle_mass),
                gravity_work_J=p.gravity_work, energy_growth_J=p.excess - p.excess_min,
                max_speed_m_s=speed, front_m=front, leading_edge_m=sim.front(),
                free_surface=info.free_surface, collisions=info.collisions,
                solve_iterations=info.solve.iterations,
                solve_residual=float(info.solve.residual),
                viscous_iterations=info.viscous.iterations if info.viscous else 0,
                max_viscosity_Pa_s=float(state.viscosity.max(initial=0.0)),
                wall_seconds=wall_seconds)


FORCE_COLUMNS = ("step", "time_s", "obstacle", "Fx_N", "Fy_N", "Fz_N", "F_N",
                 "peak_pressure_Pa")


def _whole_rows(lines: list[str]) -> list[str]:
    """The header and the rows with all its fields: a running case, or one stopped by a crash
    or a full disk, may end in a row cut short (no field is ever empty, so a row that ends in
    a comma was cut too)."""
    if not lines:
        return lines
    fields = lines[0].count(",")
    return [lines[0]] + [ln for ln in lines[1:]
                         if ln.count(",") == fields and not ln.endswith(",")]


def _fmt(v):
    if isinstance(v, float):
        return f"{v:.10g}"
    return v


def read_timeseries(path: Path) -> dict:
    """Columns of a timeseries.csv as numpy arrays."""
    import numpy as np

    data = np.genfromtxt(_whole_rows(Path(path).read_text().splitlines()), delimiter=",",
                         names=True)
    return {name: np.atleast_1d(data[name]) for name in data.dtype.names}
