"""Ensemble figures: exceedance-probability maps and the sensitivity of the outputs.

* ``figures/exceedance_FIELD.png``: one map per threshold of the probability that the peak
  field exceeds it (a 2D run's one-row grid is drawn as a profile along x, a line per
  threshold);
* ``figures/sensitivity.png``: each output of the members table (rows) against each varied
  parameter (columns), one point per finished member, coloured by release option when
  those vary.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..output.figures import plt as _plt, save_figure
from .fields import FIELDS, OUTPUTS, read_raster

# unit suffixes of scenario field names, longest first (scenario/schema.py's convention)
_UNITS = [("_kg_m3", "kg/m³"), ("_pa_s2", "Pa s²"), ("_pa_s", "Pa s"), ("_m_s", "m/s"),
          ("_1_s", "1/s"), ("_deg", "°"), ("_pa", "Pa"), ("_m3", "m³"), ("_kg", "kg"),
          ("_l0", "l0"), ("_m", "m"), ("_s", "s")]


def label(field: str) -> str:
    """Axis label of a dotted scenario field: the name with its unit, e.g.
    ``snow.friction_angle_deg`` -> ``snow.friction_angle (°)``."""
    if field == "release":
        return "release option"
    if field in OUTPUTS:
        return OUTPUTS[field]
    if field.startswith("peak_force_N."):
        return f"peak force on {field.split('.', 1)[1]} (N)"
    for suffix, unit in _UNITS:
        if field.endswith(suffix):
            return f"{field[:-len(suffix)]} ({unit})"
    return f"{field} (-)"


def exceedance_maps(out: Path, rasters: list[dict]) -> list[Path]:
    plt = _plt()
    figs = []
    for field, (_, name, unit) in FIELDS.items():
        entries = [r for r in rasters if r["field"] == field]
        if not entries:
            continue
        grids = [read_raster(Path(r["asc"])) for r in entries]
        g = grids[0][0]
        n = entries[0]["members"]
        if g.ny == 1:  # a 2D run: the probability along the profile
            fig, ax = plt.subplots(figsize=(7, 3.6))
            x = g.x0 + (np.arange(g.nx) + 0.5) * g.cellsize
            for r, (_, p) in zip(entries, grids):
                ax.step(x, p[0], where="mid", label=f"{name} > {r['threshold']:g} {unit}")
            ax.set_xlabel("x (m)")
            ax.set_ylabel("probability of exceedance (-)")
            ax.set_ylim(-0.03, 1.03)
            ax.legend(fontsize=8)
            ax.grid(alpha=0.3)
            ax.set_title(f"{name}: fraction of {n} finished members above the threshold")
        else:
            extent = (g.x0, g.x0 + g.nx * g.cellsize, g.y0, g.y0 + g.ny * g.cellsize)
            # a long narrow chute: maps one above the other, stretched across
            narrow = g.nx > 5 * g.ny
            shape = (len(entries), 1) if narrow else (1, len(entries))
            size = (10, 1.2 + 1.6 * len(entries)) if narrow else (5.5 * len(entries), 4.2)
            fig, axes = plt.subplots(*shape, figsize=size, squeeze=False, layout="constrained")
            for ax, r, (_, p) in zip(axes.ravel(), entries, grids):
                im = ax.imshow(np.ma.masked_equal(p, 0.0), origin="lower", extent=extent,
                               vmin=0, vmax=1, cmap="magma_r",
                               aspect="auto" if narrow else "equal")
                ax.set_title(f"P({name} > {r['threshold']:g} {unit}), {n} members")
                ax.set_xlabel("x (m)")
                ax.set_ylabel("y (m)")
            fig.colorbar(im, ax=axes.ravel().tolist(), shrink=0.8,
                         label="probability of exceedance (-)")
        path = out / "figures" / f"exceedance_{field}.png"
        path.parent.mkdir(parents=True, exist_ok=True)
        save_figure(fig, path)
        plt.close(fig)
        figs.append(path)
    return figs


def _num(v) -> float:
    try:
        return float(v)
    except (TypeError, ValueError):  # "" for an output a member does not have
        return float("nan")


def _numeric(values) -> bool:
    return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values)


def sensitivity(out: Path, params: list[str], head: list[str], rows: list[dict]) -> Path | None:
    done = [r for r in rows if r["status"] in ("finished", "skipped")]
    outputs = [k for k in head if (k in OUTPUTS or k.startswith("peak_force_N."))
               and any(np.isfinite(_num(r.get(k))) for r in done)]
    if not done or not params or not outputs:
        return None
    plt = _plt()
    fig, axes = plt.subplots(len(outputs), len(params), squeeze=False, layout="constrained",
                             figsize=(3.6 * len(params), 2.8 * len(outputs)))
    groups = sorted({r["release"] for r in done}) if "release" in params else [None]
    for j, p in enumerate(params):
        values = [r[p] for r in done]
        categories = None if _numeric(values) else sorted({str(v) for v in values})
        for i, o in enumerate(outputs):
            ax = axes[i, j]
            for g in groups:
                sel = [r for r in done if g is None or r["release"] == g]
                x = [categories.index(str(r[p])) if categories else r[p] for r in sel]
                ax.scatter(x, [_num(r.get(o)) for r in sel], s=18,
                           label=f"release {g}" if g is not None else
                           f"finished members ({len(done)})")
            if categories:
                ax.set_xticks(range(len(categories)), categories, rotation=30, fontsize=8)
            ax.set_xlabel(label(p))
            ax.set_ylabel(label(o))
            ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=8)
    path = out / "figures" / "sensitivity.png"
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path)
    plt.close(fig)
    return path


def all_figures(out: Path, rec: dict, head: list[str], rows: list[dict],
                rasters: list[dict]) -> list[Path]:
    figs = exceedance_maps(Path(out), rasters)
    s = sensitivity(Path(out), rec["parameters"], head, rows)
    return figs + ([s] if s is not None else [])
