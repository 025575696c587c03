"""Validation: dam break against Martin & Moyce (1952), column a wide and 2a high.

Pass criterion (issue 2): the surge front Z = z/a against T = t sqrt(2g/a) within 10 % of the
Martin & Moyce series a = 2.25 in at every measured point with Z below the far wall
(tank 4a long, as Koshizuka & Oka 1996), the fluid particle count conserved, and in 3D at
least 50,000 particles (walls included). The front is
measured from the back wall, with the front of a particle layer taken at its outer edge
(+ l0/2): in each section l0 wide across the tank, the leading fluid particle of the body of
the flow (:meth:`snowmps.simulation.Simulation.body`, detached spray excluded), and the
mean of these over the sections (:func:`snowmps.diagnostics.plane_front`). In 2D there is
one section. In 3D the leading particle of the whole width (``Simulation.front``) is
reported beside it, not judged: it is the foremost of the sections' edges, which the particles
quantise (docs/validation.md, "The front of a 3D surge").
The Koshizuka & Oka (1996) MPS curve is drawn beside it.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np

from ..cases.tanks import DAM_BREAK_A, dam_break, snap
from ..diagnostics import plane_front
from ..simulation import Simulation
from ..state import Kind
from .common import ValidationResult, save_figure, write_result, write_table

# Standard resolution in space and time. The front converges in dt: 2D, l0 = a/40, max front
# error 16.9 % at Courant 0.2 (the engine default), 12.9 % at 0.1, 11.7 % at 0.05, 9.8 % at
# 0.025 (docs/validation.md), so the validation runs at Courant 0.025. 3D runs at a/30: at
# a/20 the pass hung on the time-step error (9.50 % at Courant 0.025, 12.18 % at 0.0125), at
# a/30 it holds at both (8.80 % and 7.39 %, mean of the sections; docs/validation.md, "The
# 3D standard at a/30").
STANDARD = {2: dict(spacing=0.005, courant=0.025), 3: dict(spacing=0.2 / 30, courant=0.025)}
TOLERANCE = 0.10
MIN_PARTICLES_3D = 50_000  # walls included


def _read_csv(path):
    import csv

    with open(path, newline="") as f:
        rows = [r for r in csv.reader(f) if r and not r[0].startswith("#")]
    return rows[0], rows[1:]


def reference_curves():
    """(T, Z) of Martin & Moyce a = 2.25 in, and of Koshizuka & Oka (1996)."""
    data = resources.files("snowmps") / "data"
    head, rows = _read_csv(data / "martin_moyce1952_surge_front_n2eq2.csv")
    c, t, z = head.index("case"), head.index("T"), head.index("Z")
    mm = np.array([[float(r[t]), float(r[z])] for r in rows if r[c] == "a=2.25in"])
    head, rows = _read_csv(data / "koshizuka_oka1996_mps_front.csv")
    ko = np.array([[float(r[head.index("T")]), float(r[head.index("Z")])] for r in rows])
    return mm[:, 0], mm[:, 1], ko[:, 0], ko[:, 1]


def run(dim: int, out_dir: Path, spacing: float | None = None, a: float = DAM_BREAK_A,
        progress: bool = True, **model_options) -> ValidationResult:
    spacing = STANDARD[dim]["spacing"] if spacing is None else spacing
    model_options = {"courant": STANDARD[dim]["courant"], **model_options}
    a = snap(a, spacing, "a")  # the case snaps a to whole layers: scale with the same a
    g = 9.81
    t_scale = np.sqrt(2 * g / a)
    mm_t, mm_z, ko_t, ko_z = reference_curves()
    tank_factor = 4.0
    end_T = 0.98 * np.interp(tank_factor, mm_z, mm_t) + 0.3  # a little past the far wall
    case = dam_break(dim=dim, spacing=spacing, a=a, tank_length_factor=tank_factor,
                     end_time=end_T / t_scale, **model_options)
    n_fluid = case.state.count(Kind.MOVING)
    t_hist, front_hist, edge_hist, count_hist = [0.0], [a], [a], [n_fluid]
    across = np.array([0.0, 1.0, 0.0])

    def record(sim, info):
        t_hist.append(sim.time)
        front_hist.append(plane_front(sim.state, case.flow_direction, across, spacing,
                                      case.front_origin, sim.body()) + 0.5 * spacing)
        edge_hist.append(sim.front() + 0.5 * spacing)
        count_hist.append(sim.state.count(Kind.MOVING))

    sim = Simulation(case, out_dir / "run", progress=progress, callbacks=[record],
                     output_interval=case.end_time / 10)
    sim.run()

    T = np.array(t_hist) * t_scale
    Z = np.minimum(np.array(front_hist) / a, tank_factor)
    Z_edge = np.minimum(np.array(edge_hist) / a, tank_factor)
    # compare up to the front reaching the far wall
    reached = np.flatnonzero(Z >= tank_factor - 0.5 * spacing / a)
    T_wall = T[reached[0]] if reached.size else T[-1]
    use = (mm_z < tank_factor) & (mm_t <= T_wall)
    z_sim = np.interp(mm_t[use], T, Z)
    rel = np.abs(z_sim - mm_z[use]) / mm_z[use]
    z_edge = np.interp(mm_t[use], T, Z_edge)
    rel_edge = np.abs(z_edge - mm_z[use]) / mm_z[use]
    conserved = int(min(count_hist)) == n_fluid == int(max(count_hist))
    errors = dict(max_front_rel_error=float(rel.max()) if rel.size else float("nan"),
                  mean_front_rel_error=float(rel.mean()) if rel.size else float("nan"),
                  compared_points=int(use.sum()), fluid_particles=n_fluid,
                  leading_particle_max_rel_error=(float(rel_edge.max()) if rel_edge.size
                                                  else float("nan")),
                  fluid_particles_final=int(count_hist[-1]))
    criteria = dict(max_front_rel_error=f"<= {TOLERANCE}", fluid_particles_final="== initial",
                    compared_points=">= 4")
    passed = bool(rel.size >= 4 and rel.max() <= TOLERANCE and conserved)
    if dim == 3:  # the issue asks for the 3D run at >= 50,000 particles, walls included
        errors["particles"] = int(case.state.size)
        criteria["particles"] = f">= {MIN_PARTICLES_3D}"
        passed = passed and case.state.size >= MIN_PARTICLES_3D
    name = f"dam-break-{dim}d"
    write_table(out_dir / "front.csv", ["T", "Z_mps", "Z_leading_particle"],
                [[f"{x:.6g}", f"{y:.6g}", f"{e:.6g}"] for x, y, e in zip(T, Z, Z_edge)])
    write_table(out_dir / "comparison.csv",
                ["T_exp", "Z_exp", "Z_mps", "rel_error", "Z_leading_particle",
                 "rel_error_leading_particle"],
                [[f"{a_:.6g}", f"{b:.6g}", f"{c:.6g}", f"{d:.4g}", f"{e:.6g}", f"{f:.4g}"]
                 for a_, b, c, d, e, f in zip(mm_t[use], mm_z[use], z_sim, rel, z_edge,
                                              rel_edge)])
    _figure(out_dir / f"{name}.png", T, Z, Z_edge, mm_t, mm_z, ko_t, ko_z, dim, spacing, a,
            n_fluid)
    result = ValidationResult(name, passed, errors, criteria, figure=str(out_dir / f"{name}.png"),
                              table=str(out_dir / "comparison.csv"),
                              extra=dict(spacing=spacing, a=a, particles=case.state.size,
                                         steps=sim.steps))
    write_result(out_dir, result)
    return result


def _figure(path, T, Z, Z_edge, mm_t, mm_z, ko_t, ko_z, dim, spacing, a, n_fluid):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    what = "mean of the sections' fronts" if dim == 3 else "front"
    ax.plot(T, Z, "-", label=f"snowmps {dim}D, {what}\n(l0 = {spacing * 1e3:.3g} mm, "
            f"{n_fluid} fluid particles)")
    if dim == 3:
        ax.plot(T, Z_edge, "--", lw=0.8, label="snowmps 3D, leading particle of the width")
    ax.plot(mm_t, mm_z, "ks", ms=5, label="Martin & Moyce (1952), a = 2.25 in")
    ax.fill_between(mm_t, 0.9 * mm_z, 1.1 * mm_z, color="0.85", label="±10 %")
    ax.plot(ko_t, ko_z, "r^", ms=5, label="Koshizuka & Oka (1996), MPS")
    ax.axhline(4.0, color="0.5", ls=":", label="far wall")
    ax.set_xlim(0, max(T.max(), 4) + 0.2)
    ax.set_ylim(0.8, 4.4)
    ax.set_xlabel(r"$T = t\sqrt{2g/a}$ (-)")
    ax.set_ylabel(r"$Z = z/a$ (-)")
    ax.set_title(f"Dam break, column a = {a:g} m wide, 2a high")
    # below the axes: inside, every corner hides measured points at some resolution
    ax.legend(fontsize=8, loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=2)
    save_figure(fig, path)
    plt.close(fig)
