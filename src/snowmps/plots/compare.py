"""Propagation curves of several runs overlaid (the paper's Figs. 10 and 14b-17b side by
side): ``snowmps compare RUN_A RUN_B ...`` writes ``compare_propagation.png`` and a CSV of
every curve (run, time, front) in one folder."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..output.timeseries import read_timeseries
from ..output.figures import plt as _plt, save_figure, write_table


def labels(runs: list[Path]) -> list[str]:
    """Folder names, or the whole paths where two folders share a name."""
    names = [r.name for r in runs]
    return [str(r) if names.count(r.name) > 1 else r.name for r in runs]


def compare(runs: list[Path], out: Path) -> Path:
    runs = [Path(r) for r in runs]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    plt = _plt()
    fig, ax = plt.subplots(figsize=(7, 4.5))
    rows = []
    for run, label in zip(runs, labels(runs)):
        ts = read_timeseries(run / "timeseries.csv")
        ax.plot(ts["time_s"], ts["front_m"], label=label)
        rows += [[label, f"{t:.6g}", f"{f:.6g}"] for t, f in zip(ts["time_s"], ts["front_m"])]
        runout = np.nanmax(ts["front_m"]) if np.isfinite(ts["front_m"]).any() else np.nan
        ax.axhline(runout, color=ax.lines[-1].get_color(), lw=0.6, ls=":")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("propagation distance of the front (m)")
    ax.set_title("avalanche front (dotted: each run's runout)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=9)
    save_figure(fig, out / "compare_propagation.png")
    plt.close(fig)
    write_table(out / "compare_propagation.csv", ["run", "time_s", "front_m"], rows)
    return out / "compare_propagation.png"
