"""``snowmps report ENSEMBLE_FOLDER``: the ensemble's state and results as text, and as one
self-contained HTML page (``report.html``: the members table, failures, exceedance maps and
sensitivity plots, images embedded like the run report's, output/report.py)."""

from __future__ import annotations

import csv
from pathlib import Path

from ..output.atomic import read_json

MAX_ROWS = 40  # the rest is in members.csv
_SHOWN = ("runout_m", "peak_speed_m_s", "deposit_volume_m3", "retained_mass_kg")


def _table(head: list[str], rows: list[list[str]]) -> list[str]:
    widths = [max(len(h), *(len(r[k]) for r in rows)) for k, h in enumerate(head)]
    lines = ["  ".join(h.rjust(w) for h, w in zip(head, widths))]
    lines += ["  ".join(c.rjust(w) for c, w in zip(r, widths)) for r in rows]
    return lines


def _short(text: str) -> str:
    try:
        return f"{float(text):.4g}"
    except ValueError:
        return text


def report(out: str | Path) -> str:
    out = Path(out)
    rec = read_json(out / "ensemble.json")
    agg = rec.get("aggregate") or {}
    try:
        c, sh = rec["counts"], rec["shape"]
    except KeyError as e:
        raise ValueError(f"{out / 'ensemble.json'}: no {e.args[0]!r}; not written by "
                         "snowmps ensemble, or damaged") from None
    lines = [f"ensemble {rec['name']}: {len(rec['members'])} members "
             f"({sh['releases']} release options x {sh['factorial']} factorial x "
             f"{sh['samples']} samples), base {rec['base']}",
             f"  {c['finished'] + c['skipped']} finished ({c['skipped']} complete from an "
             f"earlier run, skipped), {c['failed']} failed, {c['pending']} not run"
             + ("" if rec["status"] == "finished" else f"; status: {rec['status']}")]
    table = out / "members.csv"
    if table.is_file():
        rows = list(csv.DictReader(open(table)))
        head = ["member", "status"] + rec["parameters"] + [
            k for k in rows[0] if k in _SHOWN or k.startswith("peak_force_N.")] if rows else []
        lines.append(f"members table: {table}")
        lines += ["  " + ln for ln in _table(head, [[_short(r[k]) for k in head]
                                                    for r in rows[:MAX_ROWS]])]
        if len(rows) > MAX_ROWS:
            lines.append(f"  ... {len(rows) - MAX_ROWS} more in {table}")
    failed = [m for m in rec["members"] if m["status"] == "failed"]
    if failed:
        lines.append("failed members (run again to retry them):")
        lines += [f"  member {m['index']} ({m['id']}): {m['error']}" for m in failed]
    if agg.get("exceedance"):
        n = agg["exceedance"][0]["members"]
        lines.append(f"exceedance probability (fraction of {n} finished members), "
                     f"{out / 'exceedance'}:")
        for e in agg["exceedance"]:
            files = Path(e["asc"]).name + (" (+ .tif)" if e["tif"] else "")
            lines.append(f"  {e['field']} > {e['threshold']:g}: {files}: "
                         f"{e['cells_p_gt_0']} cells with P > 0, {e['cells_p_eq_1']} with "
                         f"P = 1")
    if agg.get("figures"):
        lines.append("figures: " + ", ".join(agg["figures"]))
    return "\n".join(lines)


def write_html(out: str | Path) -> Path:
    """Write ``OUT/report.html`` for an aggregated ensemble folder; returns its path."""
    import html

    from ..output.atomic import write_text
    from ..output.report import STYLE, _image, _table as html_table

    out = Path(out)
    text = report(out)  # also checks the record
    rec = read_json(out / "ensemble.json")
    agg = rec.get("aggregate") or {}
    table = out / "members.csv"
    rows = list(csv.DictReader(open(table))) if table.is_file() else []
    head = list(rows[0]) if rows else []
    head = [h for h in head if h not in ("id", "threads", "wall_seconds")]
    failed = [m for m in rec["members"] if m["status"] == "failed"]
    parts = ["<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
             f"<title>snowmps ensemble: {html.escape(rec['name'])}</title>",
             f"<style>{STYLE}</style></head><body>",
             f"<h1>snowmps ensemble report: {html.escape(rec['name'])}</h1>",
             f"<h2>Ensemble</h2><pre>{html.escape(chr(10).join(text.splitlines()[:2]))}</pre>",
             "<h2>Members</h2>",
             html_table([[_short(r[k]) for k in head] for r in rows], head) if rows else
             "<p>No members table yet.</p>"]
    if failed:
        parts += ["<h2>Failed members</h2>",
                  html_table([[m["index"], m["id"], m["error"]] for m in failed],
                             ["member", "id", "error"])]
    if agg.get("exceedance"):
        parts += ["<h2>Exceedance probability</h2>",
                  html_table([[e["field"], f"{e['threshold']:g}", e["members"],
                                e["cells_p_gt_0"], e["cells_p_eq_1"], Path(e["asc"]).name]
                              for e in agg["exceedance"]],
                             ["field", "threshold", "members", "cells P > 0", "cells P = 1",
                              "raster"])]
    figures = [Path(f) for f in agg.get("figures", []) if Path(f).is_file()]
    if figures:
        parts += ["<h2>Figures</h2>"] + [_image(f, out) for f in figures]
    parts.append("</body></html>")
    page = out / "report.html"
    write_text(page, "\n".join(parts))
    return page
