"""An animation (GIF) of a whole run: side view, and plan view in 3D, coloured by speed.

Frames are the run's VTU snapshots (every ``output.interval_s``), at most ``max_frames`` of
them evenly chosen; wall particles are drawn grey and thinned to ~20,000 points per frame.
Written with matplotlib's Pillow writer (``RUN/figures/animation.gif``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..output.atomic import atomic_path
from ..output.figures import plt as _plt
from .common import read_frame, snapshot_index


def animation(run: Path, out: Path | None = None, fps: int = 10,
              max_frames: int = 120) -> Path | None:
    from matplotlib.animation import FuncAnimation, PillowWriter

    run = Path(run)
    index = snapshot_index(run)
    if len(index) < 2:
        return None
    pick = np.unique(np.linspace(0, len(index) - 1, min(max_frames, len(index))).astype(int))
    frames = [read_frame(index[k][1]) | {"time": index[k][0]} for k in pick]
    vmax = max((float(f["speed"][f["snow"]].max()) for f in frames if f["snow"].any()),
               default=1.0) or 1.0
    three_d = np.ptp(frames[0]["points"][:, 1]) > 0
    views = [((0, 2), "side view (x-z)")] + ([((0, 1), "plan view (x-y)")] if three_d else [])
    plt = _plt()
    fig, axes = plt.subplots(len(views), 1, figsize=(10, 3.2 * len(views)), squeeze=False,
                             layout="constrained")
    axes = axes[:, 0]
    first = frames[0]
    walls = ~first["snow"]
    step = max(1, int(walls.sum() // 20000))
    artists = []
    for ax, ((i, j), title) in zip(axes, views):
        p = first["points"]
        ax.scatter(p[walls, i][::step], p[walls, j][::step], s=0.3, c="0.75", lw=0)
        lo, hi = p.min(axis=0), p.max(axis=0)
        ax.set_xlim(lo[i], hi[i])
        ax.set_ylim(lo[j], hi[j])
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel(f"{'xyz'[i]} (m)")
        ax.set_ylabel(f"{'xyz'[j]} (m)")
        sc = ax.scatter([], [], s=2, c=[], cmap="viridis", vmin=0, vmax=vmax, lw=0)
        artists.append((ax, sc, i, j, title))
    fig.colorbar(artists[0][1], ax=list(axes), label="speed (m/s)", shrink=0.8)

    def draw(k):
        f = frames[k]
        p, snow = f["points"], f["snow"]
        for ax, sc, i, j, title in artists:
            sc.set_offsets(np.column_stack([p[snow, i], p[snow, j]]))
            sc.set_array(f["speed"][snow])
            ax.set_title(f"{run.name}: t = {f['time']:.2f} s, {title}")
        return [a[1] for a in artists]

    anim = FuncAnimation(fig, draw, frames=len(frames), blit=False)
    out = Path(out or run / "figures")
    out.mkdir(parents=True, exist_ok=True)
    with atomic_path(out / "animation.gif") as tmp:
        anim.save(tmp, writer=PillowWriter(fps=fps), dpi=80)
    plt.close(fig)
    return out / "animation.gif"
