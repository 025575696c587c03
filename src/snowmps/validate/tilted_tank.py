"""Validation: still water in a tank turned 30 deg against the particle lattice (gravity turned
with it), for both wall models (cases/tanks.tilted_tank).

Particle walls are lattice points, so a face that is not along the lattice is a staircase of
them; surface walls are the faces themselves. Pass criteria (issue 21): after settling, the
time-averaged floor pressure within 2 % of rho g H, and no drift of the water at rest: the
mean speed of the water over the settled half below 0.1 % of sqrt(g H), no particle moved
more than 0.5 l0 over it, none leaked through a wall.

The floor pressure is the mean over the water within l0 of the floor of its pressure
continued hydrostatically to the floor, p + rho g w (w its height above the floor).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..cases.tanks import tilted_tank
from ..simulation import Simulation
from ..state import Kind
from .common import ValidationResult, save_figure, write_result, write_table

STANDARD = {2: dict(spacing=0.01, height=0.3, width=0.3, angle_deg=30.0, end_time=2.0),
            3: dict(spacing=0.025, height=0.3, width=0.3, angle_deg=30.0, end_time=1.5)}


def measure(dim: int, spacing: float | None = None, end_time: float | None = None,
            settle_fraction: float = 0.5, progress: bool = False, **model_options) -> dict:
    opts = dict(STANDARD[dim])
    if spacing is not None:
        opts["spacing"] = spacing
    if end_time is not None:
        opts["end_time"] = end_time
    case = tilted_tank(dim=dim, **opts, **model_options)
    m = case.model
    l0, height, width = m.spacing, case.parameters["height"], case.parameters["width"]
    axes = np.array(case.parameters["axes"])
    rho_g = m.material.density * 9.81
    t_settle = settle_fraction * case.end_time
    rec = dict(t=[], floor=[], speed=[], leak=[])
    start = {}

    def record(sim, info):
        st = sim.state
        fluid = st.kind == Kind.MOVING
        local = st.position[fluid] @ axes.T
        near = local[:, 2] < l0
        rec["t"].append(sim.time)
        rec["floor"].append(float((st.pressure[fluid][near] + rho_g * local[near, 2]).mean()))
        rec["speed"].append(float(np.linalg.norm(st.velocity[fluid], axis=1).mean()))
        span = (width, width if dim == 3 else np.inf, np.inf)
        rec["leak"].append(int(((local < -1e-9) | (local > np.array(span) + 1e-9)).any(axis=1)
                               .sum()))
        if sim.time >= t_settle and not start:
            start["ids"] = st.particle_id[fluid].copy()
            start["pos"] = st.position[fluid].copy()
        if start:
            order = np.argsort(st.particle_id[fluid])
            ids = st.particle_id[fluid][order]
            pos = st.position[fluid][order]
            ref = np.argsort(start["ids"])
            moved = np.linalg.norm(pos - start["pos"][ref][np.searchsorted(start["ids"][ref],
                                                                           ids)], axis=1)
            start["moved"] = max(start.get("moved", 0.0), float(moved.max()))

    sim = Simulation(case, None, progress=progress, callbacks=[record])
    sim.run()
    t, floor = np.array(rec["t"]), np.array(rec["floor"])
    settled = t >= t_settle
    floor_mean = float(floor[settled].mean())
    return dict(wall_model=m.walls.wall_model, particles=case.state.size,
                moving=int(case.state.count(Kind.MOVING)), steps=sim.steps,
                floor_pressure_rel_error=abs(floor_mean - rho_g * height) / (rho_g * height),
                floor_pressure_mean_Pa=floor_mean, rho_g_H_Pa=rho_g * height,
                mean_speed_over_sqrt_gH=float(np.mean(np.array(rec["speed"])[settled])
                                              / np.sqrt(9.81 * height)),
                max_displacement_l0=start.get("moved", np.nan) / l0,
                leaked_particles=int(max(rec["leak"])), series=(t, floor / (rho_g * height)))


def run(dim: int, out_dir: Path, spacing: float | None = None, end_time: float | None = None,
        progress: bool = True, **model_options) -> ValidationResult:
    out_dir = Path(out_dir)
    results = {wm: measure(dim, spacing, end_time, progress=progress,
                           **{**model_options, "wall_model": wm})
               for wm in ("particles", "surface")}
    criteria = dict(floor_pressure_rel_error="<= 0.02", mean_speed_over_sqrt_gH="<= 0.001",
                    max_displacement_l0="<= 0.5", leaked_particles="== 0")
    errors = {}
    for wm, r in results.items():
        for key in criteria:
            errors[f"{wm}_{key}"] = r[key]
        errors[f"{wm}_floor_pressure_mean_Pa"] = r["floor_pressure_mean_Pa"]
    s = results["surface"]
    passed = (s["floor_pressure_rel_error"] <= 0.02 and s["mean_speed_over_sqrt_gH"] <= 0.001
              and s["max_displacement_l0"] <= 0.5 and s["leaked_particles"] == 0)
    name = f"tilted-tank-{dim}d"
    write_table(out_dir / "tilted_tank.csv", ["wall_model", *criteria, "particles", "steps"],
                [[wm, *(f"{r[k]:.6g}" for k in criteria), r["particles"], r["steps"]]
                 for wm, r in results.items()])
    _figure(out_dir / f"{name}.png", results, dim)
    result = ValidationResult(name, passed, errors,
                              {f"surface_{k}": v for k, v in criteria.items()},
                              figure=str(out_dir / f"{name}.png"),
                              table=str(out_dir / "tilted_tank.csv"),
                              extra=dict(spacing=STANDARD[dim]["spacing"] if spacing is None
                                         else spacing,
                                         particles={wm: r["particles"]
                                                    for wm, r in results.items()}))
    write_result(out_dir, result)
    return result


def _figure(path, results, dim):
    from ..output.figures import plt

    pyplot = plt()
    fig, ax = pyplot.subplots(figsize=(6.4, 3.8))
    for wm, r in results.items():
        t, f = r["series"]
        ax.plot(t, f, label=f"{wm} walls ({r['particles']:,} particles)")
    ax.axhline(1.0, color="k", lw=0.8)
    ax.set_ylim(0.9, 1.1)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("floor pressure / (rho g H)")
    ax.set_title(f"{dim}D still tank turned 30 deg against the lattice")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    save_figure(fig, path)
    pyplot.close(fig)
