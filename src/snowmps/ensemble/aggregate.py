"""Ensemble results: the members table and exceedance-probability rasters.

* ``members.csv``: one row per member: its parameters, status (finished, skipped = finished
  in an earlier run, failed) and error, and its outputs: runout (the largest front position
  reached, m), maximum speed over the run (m/s), deposit volume (m3, from the deposit raster),
  snow mass retained upstream of the first obstacle at the end (kg, between the foot of the
  slope and its upstream face), peak pressure force per obstacle (N); per metre of width in
  2D; all from the member's summary.json.
* ``exceedance/FIELD_gt_THRESHOLD.asc`` (and ``.tif`` where the members have GeoTIFFs): for
  the peak flow depth (pft), peak speed (pfv) and peak pressure (ppr, rho u^2 in kPa as in
  AvaFrame), the fraction of the
  finished members whose peak value in the cell is greater than the threshold; on the
  members' raster grid, with its georeferencing. Members on different grids (a varied
  particle spacing changes the chute's 2 l0 cells) are sampled onto the finest grid over the
  union of their extents: each cell takes the value of the member's cell containing its
  centre, 0 outside the member's grid.
* figures (``figures/``): exceedance maps and the sensitivity of the outputs to each varied
  parameter (``plots.py``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..output.atomic import read_json, write_text
from ..output.figures import write_table
from ..output.rasters import Grid, write_asc, write_tif
from . import plots
from .fields import FIELDS, OUTPUTS, read_raster  # noqa: F401  (re-exported)

def _same(a: Grid, b: Grid) -> bool:
    return (a.nx, a.ny, a.crs) == (b.nx, b.ny, b.crs) and np.allclose(
        [a.x0, a.y0, a.cellsize], [b.x0, b.y0, b.cellsize], rtol=0, atol=1e-9 * b.cellsize)


def common_grid(grids: list[Grid]) -> Grid:
    """The members' grid if they share one, else the finest cells over all their extents."""
    if all(_same(g, grids[0]) for g in grids):
        return grids[0]
    crs = {g.crs for g in grids}
    if len(crs) > 1:
        raise ValueError(f"members' rasters have different CRS: {sorted(map(str, crs))}")
    cs = min(g.cellsize for g in grids)
    x0, y0 = min(g.x0 for g in grids), min(g.y0 for g in grids)
    x1 = max(g.x0 + g.nx * g.cellsize for g in grids)
    y1 = max(g.y0 + g.ny * g.cellsize for g in grids)
    # a one-row grid is a 2D run's profile: keep one row
    ny = 1 if all(g.ny == 1 for g in grids) else int(np.ceil((y1 - y0) / cs - 1e-9))
    return Grid(x0, y0, cs, int(np.ceil((x1 - x0) / cs - 1e-9)), ny, crs.pop())


def resample(grid: Grid, values: np.ndarray, target: Grid) -> np.ndarray:
    """``values`` on ``target``: each target cell takes the source cell containing its centre
    (0 outside the source grid)."""
    if _same(grid, target):
        return values
    xc, yc = target.centres()
    if grid.ny == 1 and target.ny == 1:
        yc = np.full_like(yc, grid.y0 + 0.5 * grid.cellsize)  # profiles: rows need not align
    cell, ok = grid.index(xc.ravel(), yc.ravel())
    out = np.zeros(target.nx * target.ny)
    out[ok] = values.ravel()[cell[ok]]
    return out.reshape(target.ny, target.nx)


def exceedance(stack: np.ndarray, threshold: float) -> np.ndarray:
    """Fraction of the members (axis 0) whose value exceeds ``threshold``, per cell."""
    return (stack > threshold).mean(axis=0)


def member_outputs(folder: Path) -> dict:
    """The members-table outputs of a finished member folder, from its summary.json: runout
    and peak speed of the run, deposit volume, and per obstacle the peak force and the snow
    retained upstream of it (``retained_mass_kg``: that of the most upstream obstacle;
    Simulation.obstacle_results, docs/results.md)."""
    summary = read_json(folder / "summary.json")
    results = summary.get("results") or {}
    obstacles = summary.get("obstacles") or {}
    out = dict(runout_m=results.get("runout_m", float("nan")),
               peak_speed_m_s=results.get("peak_speed_m_s", float("nan")),
               deposit_volume_m3=(summary.get("rasters") or {}).get("deposit_volume_m3",
                                                                     float("nan")),
               retained_mass_kg=float("nan"), steps=summary.get("steps", ""))
    if obstacles:
        def upstream(o):
            face = o.get("face_m")
            return face if face is not None and np.isfinite(face) else np.inf

        first = min(obstacles.values(), key=upstream)
        out["retained_mass_kg"] = first["retained_mass_kg"]
        out.update({f"peak_force_N.{k}": o["peak_force_N"] for k, o in obstacles.items()})
    return out


def _fmt(v) -> str:
    if isinstance(v, float):
        return "" if np.isnan(v) else f"{v:.8g}"
    return str(v)


def members_table(rec: dict) -> tuple[list[str], list[dict]]:
    """Header and rows of members.csv (outputs only for finished members)."""
    rows, outputs = [], []
    for m in rec["members"]:
        row = dict(member=m["index"], id=m["id"], status=m["status"])
        row.update({p: m["parameters"].get(p, "") for p in rec["parameters"]})
        if m["status"] in ("finished", "skipped"):
            try:
                values = member_outputs(Path(m["folder"]))
            except (ValueError, KeyError, OSError) as e:  # a damaged member folder
                m.update(status="failed", error=f"unreadable results: {e}")
                row["status"] = "failed"
                values = {}
            row.update(values)
            outputs += [k for k in values if k not in outputs]
        row.update(threads=m.get("threads", ""), wall_seconds=m.get("wall_seconds", ""),
                   error=m.get("error", ""))
        rows.append(row)
    head = (["member", "id", "status"] + rec["parameters"]
            + [k for k in OUTPUTS if k in outputs]
            + sorted(k for k in outputs if k not in OUTPUTS)
            + ["threads", "wall_seconds", "error"])
    return head, rows


def _write_csv(path: Path, head: list[str], rows: list[dict]) -> None:

    write_table(path, head, [[_fmt(r.get(k, "")) for k in head] for r in rows])


def _threshold_name(t: float) -> str:
    return f"{t:g}".replace("+", "")


def exceedance_rasters(rec: dict, out: Path) -> list[dict]:
    """Write the exceedance rasters of the finished members; returns one entry per raster."""
    finished = [m for m in rec["members"] if m["status"] in ("finished", "skipped")]
    written = []
    for field, (key, _, _) in FIELDS.items():
        thresholds = rec["thresholds"][key]
        paths = [next(iter(sorted((Path(m["folder"]) / "rasters").glob(f"*_{field}.asc"))),
                      None) for m in finished]
        paths = [p for p in paths if p is not None]
        if not paths or not thresholds:
            continue
        rasters = [read_raster(p) for p in paths]
        grid = common_grid([g for g, _ in rasters])
        stack = np.stack([resample(g, v, grid) for g, v in rasters])
        tif = all(p.with_suffix(".tif").is_file() for p in paths)
        for t in thresholds:
            prob = exceedance(stack, t)
            # not with_suffix: the threshold's decimal point would be taken for one
            asc = out / "exceedance" / f"{field}_gt_{_threshold_name(t)}.asc"
            tif_path = asc.parent / (asc.name[:-4] + ".tif")
            write_asc(asc, grid, prob)
            if tif:
                write_tif(tif_path, grid, prob)
            written.append(dict(field=field, threshold=t, members=len(paths), asc=str(asc),
                                tif=str(tif_path) if tif else None,
                                cells_p_gt_0=int((prob > 0).sum()),
                                cells_p_eq_1=int((prob == 1).sum()),
                                grid=dict(vars(grid))))
    return written


def aggregate(out: str | Path, figures: bool = True) -> dict:
    """Members table, exceedance rasters and figures of the ensemble folder ``out``; the
    result is stored in ``ensemble.json`` under "aggregate" and returned."""
    out = Path(out)
    rec = read_json(out / "ensemble.json")
    head, rows = members_table(rec)
    _write_csv(out / "members.csv", head, rows)
    rasters = exceedance_rasters(rec, out)
    figs = []
    if figures:
        figs = plots.all_figures(out, rec, head, rows, rasters)
    rec["aggregate"] = dict(members_csv=str(out / "members.csv"), exceedance=rasters,
                            figures=[str(f) for f in figs])
    write_text(out / "ensemble.json", json.dumps(rec, indent=2, default=float))
    return rec["aggregate"]
