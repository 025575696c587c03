"""Deposition map (the paper's Figs. 9, 14a-17a): plan views of the peak flow depth and the
deposit depth at the end, and optionally of the deposit at chosen times.

The end-of-run panels are the run's rasters (``rasters/*_pft.asc``, ``*_deposit.asc``: depths
normal to the terrain, output/rasters.py). A panel at time t bins the deposited particles of
the snapshot nearest t (erodible particles that have flowed) on the same grid as volume per
unit plan area. Obstacles (tagged particles) are drawn dark grey; on DEM runs the terrain's
contour lines are drawn every 10 m (5 m on low relief). Long narrow domains (a chute) are
stacked and their across-slope axis exaggerated, which the panel titles say.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..output.atomic import read_json
from ..output.figures import plt as _plt, save_figure
from .common import read_frame, snapshot_index


def _deposit_at(run: Path, t: float, grid, spacing: float, dim: int):
    """(time of the snapshot used, deposit volume per plan area on ``grid``)."""
    index = snapshot_index(run)
    k = int(np.argmin([abs(ti - t) for ti, _ in index]))
    f = read_frame(index[k][1])
    p = f["points"][f["deposit"]]
    x0, x1, y0, y1 = grid.bounds
    ny, nx = grid.z.shape
    i = np.clip(((p[:, 0] - x0) / grid.cellsize).astype(int), 0, nx - 1)
    j = np.clip(((p[:, 1] - y0) / grid.cellsize).astype(int), 0, ny - 1) if ny > 1 else 0
    counts = np.zeros((ny, nx))
    np.add.at(counts, (j, i), 1)
    area = grid.cellsize ** 2 if dim == 3 else grid.cellsize
    return index[k][0], counts * spacing ** dim / area


def deposit_map(run: Path, out: Path | None = None, times=()) -> Path | None:
    from ..scenario.terrain import read_dem

    run = Path(run)
    rasters = sorted((run / "rasters").glob("*_deposit.asc"))
    if not rasters:
        return None
    dep = read_dem(rasters[0])
    pft = read_dem(str(rasters[0]).replace("_deposit.asc", "_pft.asc"))
    if dep.z.shape[0] < 2:  # a 2D run: a profile, not a map
        return None
    summary = read_json(run / "summary.json")
    spacing, dim = summary["model"]["spacing"], summary["model"]["dim"]
    panels = [(pft.z, "peak flow depth (m)"), (dep.z, "deposit depth at the end (m)")]
    for t in times or ():
        t_used, z = _deposit_at(run, float(t), dep, spacing, dim)
        panels.append((z, f"deposit at t = {t_used:.2f} s, volume per plan area (m)"))
    x0, x1, y0, y1 = dep.bounds
    long = (x1 - x0) > 4 * (y1 - y0)
    stretch = max(1.0, 0.15 * (x1 - x0) / (y1 - y0)) if long else 1.0
    plt = _plt()
    shape = (len(panels), 1) if long else (1, len(panels))
    size = (11, 1.0 + len(panels) * 11 * (y1 - y0) * stretch / (x1 - x0) * 1.3) if long \
        else (5.5 * len(panels), 4.8)
    fig, axes = plt.subplots(*shape, figsize=size, squeeze=False, layout="constrained")
    obstacles = _obstacle_points(run)
    contours = _terrain(summary, dep.bounds)
    for ax, (z, title) in zip(axes.ravel(), panels):
        if contours is not None:
            cx, cy, cz, levels = contours
            cs = ax.contour(cx, cy, cz, levels=levels, colors="0.55", linewidths=0.5)
            ax.clabel(cs, fontsize=6, fmt="%.0f m")
        masked = np.ma.masked_less_equal(z, 0.0)
        if masked.count():
            im = ax.imshow(masked, origin="lower", extent=dep.bounds, cmap="Blues",
                           aspect=stretch, vmin=0)
            fig.colorbar(im, ax=ax, shrink=0.9, label=title.split(" (")[0] + " (m)")
        else:
            ax.set_aspect(stretch)
            ax.text(0.5, 0.5, "none", transform=ax.transAxes, ha="center", va="center",
                    color="0.4")
        if len(obstacles):
            ax.scatter(obstacles[:, 0], obstacles[:, 1], s=1, c="0.15", lw=0,
                       label="obstacle")
            ax.legend(loc="upper right", fontsize=7, markerscale=6)
        ax.set_xlim(x0, x1)
        ax.set_ylim(y0, y1)
        ax.set_title(title + (f", y exaggerated x{stretch:.0f}" if stretch > 1 else ""))
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
    out = Path(out or run / "figures")
    out.mkdir(parents=True, exist_ok=True)
    save_figure(fig, out / "deposit.png")
    plt.close(fig)
    return out / "deposit.png"


def _obstacle_points(run: Path) -> np.ndarray:
    path = run / "final_state.npz"
    if not path.is_file():
        return np.zeros((0, 3))
    with np.load(path) as f:
        return f["position"][f["tag"] >= 0] if "tag" in f.files else np.zeros((0, 3))


def _terrain(summary: dict, bounds):
    """Contour data (x, y, z, levels) of the run's DEM over ``bounds``, or None."""
    from ..scenario.terrain import TerrainError, read_dem

    terrain = ((summary.get("parameters") or {}).get("scenario") or {}).get("terrain") or {}
    if terrain.get("type") != "dem":
        return None
    try:
        dem = read_dem(terrain["path"])
    except (TerrainError, KeyError):
        return None
    x0, x1, y0, y1 = bounds
    sx = (dem.x >= x0) & (dem.x <= x1)
    sy = (dem.y >= y0) & (dem.y <= y1)
    z = dem.z[np.ix_(sy, sx)]
    if z.size < 4 or not np.isfinite(z).any():
        return None
    relief = np.nanmax(z) - np.nanmin(z)
    step = 10.0 if relief > 50 else 5.0 if relief > 10 else max(relief / 5, 0.1)
    levels = np.arange(np.ceil(np.nanmin(z) / step) * step, np.nanmax(z), step)
    return dem.x[sx], dem.y[sy], z, levels
