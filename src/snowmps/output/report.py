"""The run report: one self-contained HTML page per run folder (``snowmps report RUN``).

The page holds the scenario summary, the main numbers (runout, peak speed, deposit volume,
forces on each obstacle and the snow they retain), the mass balance, the figures of
:mod:`snowmps.plots.run` (made first where missing) and the command that repeats the run.
Images are embedded as data URIs, so the one file opens from disk or an e-mail attachment in
any browser, without a server and without the run folder beside it.
"""

from __future__ import annotations

import base64
import html
from pathlib import Path

from .atomic import read_json, write_text

CAPTIONS = {
    "propagation.png": "Propagation distance against time (Figs. 10, 14b-17b): the 99th "
                       "percentile of the snow's downslope coordinate (docs/results.md).",
    "snapshots.png": "Body snapshots coloured by speed (Figs. 14c-17c).",
    "deposit.png": "Peak flow depth and deposit depth at the end, plan view "
                   "(Figs. 9, 14a-17a).",
    "obstacle_forces.png": "Pressure force of the snow on each obstacle and the peak pressure "
                           "on it against time.",
    "animation.gif": "The whole run, side view (and plan view in 3D), coloured by speed.",
}
MAX_EMBED_BYTES = 25 * 2 ** 20  # larger images are linked, not embedded


def _fmt(v, unit="") -> str:
    if v is None:
        return "–"
    if isinstance(v, float):
        if v != v:  # NaN
            return "–"
        text = f"{v:,.4g}"
    else:
        text = f"{v:,}" if isinstance(v, int) else str(v)
    return f"{text} {unit}".strip()


def _table(rows, header=None) -> str:
    head = ("<tr>" + "".join(f"<th>{html.escape(h)}</th>" for h in header) + "</tr>"
            if header else "")
    body = "".join("<tr>" + "".join(f"<td>{html.escape(str(c))}</td>" for c in r) + "</tr>"
                   for r in rows)
    return f"<table>{head}{body}</table>"


def _image(path: Path, run: Path) -> str:
    mime = "image/gif" if path.suffix == ".gif" else "image/png"
    alt = html.escape(path.stem.replace("_", " "))
    if path.stat().st_size <= MAX_EMBED_BYTES:
        src = f"data:{mime};base64,{base64.b64encode(path.read_bytes()).decode()}"
    else:
        src = html.escape(str(path.relative_to(run)))
    caption = html.escape(CAPTIONS.get(path.name, path.stem.replace("_", " ")))
    return (f'<figure><img src="{src}" alt="{alt}"><figcaption>{caption}</figcaption>'
            "</figure>")


STYLE = """
body { font-family: sans-serif; max-width: 1100px; margin: 2em auto; color: #222; }
h1 { font-size: 1.6em; } h2 { font-size: 1.25em; border-bottom: 1px solid #ccc; }
table { border-collapse: collapse; margin: 0.5em 0 1em; }
td, th { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: left; }
th { background: #f2f2f2; } figure { margin: 1em 0; } img { max-width: 100%; }
figcaption { font-size: 0.9em; color: #555; } code { background: #f4f4f4; padding: 0 0.2em; }
"""


def write_report(run: Path, make_figures: bool = True) -> Path:
    """Write ``RUN/report.html`` and return its path."""
    from ..plots.run import all_figures

    run = Path(run)
    summary = read_json(run / "summary.json")
    record = read_json(run / "run.json") if (run / "run.json").is_file() else {}
    figures_dir = run / "figures"
    if make_figures and not any(figures_dir.glob("*.png")):
        all_figures(run)
    mb, final = summary.get("mass_balance", {}), summary.get("final", {})
    results, rasters = summary.get("results", {}), summary.get("rasters") or {}
    model, counts = summary.get("model", {}), summary.get("particles", {})
    m = mb.get("particle_mass_kg", 0.0)

    overview = [
        ("case", summary.get("case")), ("description", summary.get("description")),
        ("status", summary.get("status")),
        ("dimension", f"{model.get('dim', '?')}D"),
        ("particle spacing", _fmt(model.get("spacing"), "m")),
        ("particles", ", ".join(f"{k} {v:,}" for k, v in counts.items())),
        ("simulated time", f"{_fmt(summary.get('time_s'), 's')} of "
                           f"{_fmt(summary.get('end_time_s'), 's')}"),
        ("steps", _fmt(summary.get("steps"))),
        ("wall time", _fmt(summary.get("wall_seconds"), "s")),
        ("snowmps", summary.get("versions", {}).get("snowmps")),
    ] + [("outside what was validated", line)
         for line in summary.get("outside_validated") or []]
    numbers = [
        ("runout (largest propagation distance, 99th percentile of the snow)",
         _fmt(results.get("runout_m"), "m")),
        ("propagation distance at the end", _fmt(final.get("front_m"), "m")),
        ("leading edge at the end", _fmt(final.get("leading_edge_m"), "m")),
        ("peak speed", _fmt(results.get("peak_speed_m_s"), "m/s")),
        ("deposit volume", _fmt(rasters.get("deposit_volume_m3"), "m³")),
        ("deposit maximum depth", _fmt(rasters.get("deposit_max_depth_m"), "m")),
        ("deposit extent", _fmt(rasters.get("deposit_extent_m"), "m")),
        ("kinetic energy at the end", _fmt(final.get("kinetic_energy_J"), "J")),
    ]
    removed = sum((mb.get("removed_particles") or {}).values())
    balance = [
        ("snow released (moving at t = 0)", mb.get("initial_moving"),
         _fmt(mb.get("initial_moving", 0) * m, "kg")),
        ("erodible cover at t = 0", mb.get("initial_erodible"),
         _fmt(mb.get("initial_erodible", 0) * m, "kg")),
        ("deposition events (moving → erodible)", mb.get("deposited_particles"),
         _fmt(mb.get("deposited_mass_kg"), "kg")),
        ("entrainment events (erodible → moving)", mb.get("entrained_particles"),
         _fmt(mb.get("entrained_mass_kg"), "kg")),
        ("removed (left the domain)", removed, _fmt(removed * m, "kg")),
        ("moving at the end", counts.get("moving"), _fmt(counts.get("moving", 0) * m, "kg")),
        ("erodible at the end", counts.get("erodible"),
         _fmt(counts.get("erodible", 0) * m, "kg")),
    ]
    closes = (counts.get("moving", 0) + counts.get("erodible", 0) + removed
              == mb.get("initial_moving", 0) + mb.get("initial_erodible", 0))
    obstacles = [(name, _fmt(o.get("peak_force_N"), "N"), _fmt(o.get("peak_pressure_Pa"), "Pa"),
                  _fmt(o.get("retained_mass_kg"), "kg"), _fmt(o.get("passed_mass_kg"), "kg"))
                 for name, o in (summary.get("obstacles") or {}).items()]
    order = ["propagation.png", "snapshots.png", "deposit.png", "obstacle_forces.png",
             "animation.gif"]
    images = [figures_dir / n for n in order if (figures_dir / n).is_file()]
    # names starting with "." are temporary files of a write cut short (output/atomic.py)
    images += sorted(p for p in figures_dir.glob("*.png")
                     if p.name not in order and not p.name.startswith("."))
    raster_files = sorted(p.name for p in (run / "rasters").glob("*"))  # none if no folder
    command = " ".join(record.get("command") or summary.get("command") or [])

    parts = [
        "<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'>",
        f"<title>snowmps report: {html.escape(str(summary.get('case')))}</title>",
        f"<style>{STYLE}</style></head><body>",
        f"<h1>snowmps run report: {html.escape(str(summary.get('case')))}</h1>",
        "<h2>Scenario</h2>", _table(overview),
        "<h2>Main numbers</h2>", _table(numbers),
        "<h2>Mass balance</h2>",
        _table(balance, ["", "particles", "mass"]),
        f"<p>Particle mass {_fmt(m, 'kg')}{' per metre of width' if model.get('dim') == 2 else ''}."
        f" Moving + erodible + removed = initial snow: <b>{'yes' if closes else 'NO'}</b>.</p>",
    ]
    if obstacles:
        parts += ["<h2>Forces on structures</h2>",
                  _table(obstacles, ["obstacle", "peak force", "peak pressure",
                                     "snow retained upstream", "snow passed"]),
                  "<p>Retained: the avalanche's snow between the foot of the slope and the "
                  "obstacle's upstream face at the end; passed: beyond its downstream face "
                  "(docs/results.md). Time series: <code>obstacle_forces.csv</code>.</p>"]
    parts += ["<h2>Figures</h2>"] + [_image(p, run) for p in images]
    if raster_files:
        parts += ["<h2>GIS rasters</h2><p>In <code>rasters/</code> (open in QGIS): "
                  + ", ".join(f"<code>{html.escape(f)}</code>" for f in raster_files)
                  + "</p>"]
    parts += ["<h2>Repeat this run</h2>",
              f"<p><code>{html.escape(command)}</code>"
              + (" — or <code>snowmps run scenario.toml</code> with the resolved scenario "
                 "kept in the run folder" if (run / "scenario.toml").is_file() else "")
              + "</p>", "</body></html>"]
    out = run / "report.html"
    write_text(out, "\n".join(parts))
    return out
