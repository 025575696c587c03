"""Figures of a run folder: propagation distance against time, and body snapshots.

``propagation``: the front of the avalanche's snow (moving particles and deposits, spray
excluded; :meth:`snowmps.simulation.Simulation.front`) along the case's flow direction, from
``timeseries.csv`` (the paper's Figs. 10, 14b-17b). ``snapshots``: side (x-z) and plan (x-y)
views of the snow at chosen times, coloured by speed, from the VTU snapshots (Figs. 14c-17c).
Each figure is a PNG with the CSV of its data beside it, in ``RUN/figures/``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..output.atomic import read_json
from ..output.figures import plt as _plt, save_figure, write_table
from ..output.timeseries import read_timeseries
from .animation import animation
from .common import read_frame, snapshot_index
from .deposit import deposit_map


def propagation(run: Path, out: Path | None = None) -> Path:
    run = Path(run)
    ts = read_timeseries(run / "timeseries.csv")
    out = Path(out or run / "figures")
    out.mkdir(parents=True, exist_ok=True)
    write_table(out / "propagation.csv", ["time_s", "front_m", "moving", "erodible"],
                [[f"{t:.6g}", f"{f:.6g}", int(m), int(e)] for t, f, m, e in
                 zip(ts["time_s"], ts["front_m"], ts["moving"], ts["erodible"])])
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    ax.plot(ts["time_s"], ts["front_m"], "k-")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("propagation distance of the front (m)")
    ax.set_title(f"{run.name}: avalanche front")
    ax.grid(alpha=0.3)
    save_figure(fig, out / "propagation.png")
    plt.close(fig)
    return out / "propagation.png"


def snapshots(run: Path, times=(1.0, 2.0, 3.0, 4.0), out: Path | None = None) -> Path | None:
    run = Path(run)
    index = snapshot_index(run)
    if not index:
        return None
    t_all = np.array([t for t, _ in index])
    chosen = []
    for t in times:
        if t <= t_all[-1] + 1e-9:
            k = int(np.argmin(np.abs(t_all - t)))
            if k not in chosen:
                chosen.append(k)
    if not chosen:
        chosen = [len(index) - 1]
    out = Path(out or run / "figures")
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    vmax = 0.0
    frames = []
    for k in chosen:
        f = read_frame(index[k][1])
        kind, speed, snow = f["kind"], f["speed"], f["snow"]
        frames.append((index[k][0], f["points"], kind, speed, snow))
        if snow.any():
            vmax = max(vmax, float(speed[snow].max()))
    three_d = np.ptp(frames[0][1][:, 1]) > 0  # a 2D run has no plan view
    views = ((0, 2), (0, 1)) if three_d else ((0, 2),)
    plt = _plt()
    fig, axes = plt.subplots(len(chosen), len(views), figsize=(6 * len(views) + 1,
                                                               2.8 * len(chosen)),
                             squeeze=False, layout="constrained")
    for (t, p, kind, speed, snow), row_axes in zip(frames, axes):
        walls = ~snow
        step = max(1, int(walls.sum() // 20000))
        for ax, (i, j) in zip(row_axes, views):
            ax.scatter(p[walls, i][::step], p[walls, j][::step], s=0.3, c="0.75", lw=0)
            sc = ax.scatter(p[snow, i], p[snow, j], s=1.5, c=speed[snow], cmap="viridis",
                            vmin=0, vmax=vmax or 1.0, lw=0)
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_xlabel(f"{'xyz'[i]} (m)")
            ax.set_ylabel(f"{'xyz'[j]} (m)")
        row_axes[0].set_title(f"t = {t:.2f} s, side view (x-z)")
        if three_d:
            row_axes[1].set_title(f"t = {t:.2f} s, plan view (x-y)")
        rows.append([f"{t:.6g}", int(snow.sum()), f"{p[snow, 0].max() if snow.any() else np.nan:.6g}"])
    fig.colorbar(sc, ax=axes.ravel().tolist(), label="speed (m/s)", shrink=0.8)
    save_figure(fig, out / "snapshots.png")
    plt.close(fig)
    write_table(out / "snapshots.csv", ["time_s", "snow_particles", "max_x_m"], rows)
    return out / "snapshots.png"


def forces(run: Path, out: Path | None = None) -> Path | None:
    """Force components, magnitude and peak pressure on each named obstacle against time."""
    import csv

    path = Path(run) / "obstacle_forces.csv"
    if not path.is_file():
        return None
    rows = list(csv.DictReader(open(path)))
    if not rows:
        return None
    out = Path(out or Path(run) / "figures")
    out.mkdir(parents=True, exist_ok=True)
    plt = _plt()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.2))
    for name in sorted({r["obstacle"] for r in rows}):
        sel = [r for r in rows if r["obstacle"] == name]
        t = np.array([float(r["time_s"]) for r in sel])
        for key, ls in (("F_N", "-"), ("Fx_N", "--"), ("Fz_N", ":")):
            a1.plot(t, [float(r[key]) for r in sel], ls, label=f"{name} {key[:-2]}")
        a2.plot(t, [float(r["peak_pressure_Pa"]) for r in sel], label=name)
    a1.set_xlabel("time (s)")
    a1.set_ylabel("pressure force of the snow (N)")
    a1.legend(fontsize=8)
    a2.set_xlabel("time (s)")
    a2.set_ylabel("peak pressure on the obstacle (Pa)")
    a2.legend(fontsize=8)
    save_figure(fig, out / "obstacle_forces.png")
    plt.close(fig)
    _obstacle_table(Path(run), out)
    return out / "obstacle_forces.png"


def _obstacle_table(run: Path, out: Path) -> None:
    """``figures/obstacles.csv``: per obstacle the run's peak force and pressure and the snow
    retained upstream of it / passed beyond it at the end (summary.json ``obstacles``)."""
    obstacles = (read_json(run / "summary.json").get("obstacles") or {})
    keys = ("peak_force_N", "peak_pressure_Pa", "retained_mass_kg", "passed_mass_kg", "face_m")
    write_table(out / "obstacles.csv", ["obstacle", *keys],
                [[name, *(f"{o.get(k, float('nan')):.6g}" for k in keys)]
                 for name, o in obstacles.items()])


FIGURES = ("propagation", "snapshots", "forces", "deposit", "animation")


def figure(run: Path, name: str, **options) -> Path | None:
    """One named figure of a run folder (None where the run has nothing to draw)."""
    makers = {"propagation": propagation, "snapshots": snapshots, "forces": forces,
              "deposit": deposit_map, "animation": animation}
    return makers[name](Path(run), **options)


def all_figures(run: Path, animate: bool = True) -> list[Path]:
    names = FIGURES if animate else FIGURES[:-1]
    return [p for p in (figure(run, n) for n in names) if p is not None]
