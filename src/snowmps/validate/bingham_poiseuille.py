"""Validation: Bingham plane Poiseuille flow (2D channel, periodic in x, body-force driven).

Pass criteria (issue 3), at the standard resolution (H = 10 l0) and again with l0 halved:
the steady velocity profile within 5 % (relative L2 over the channel's layers) of the
analytic Bingham solution, and the plug half-width within 1.5 l0 of z0 = tau0 / f; the error
must not grow when l0 is halved (convergence).

Measured quantities are layer averages (bins of l0 across the channel) over the last
``average_fraction`` of the run. The plug is where the layer-averaged shear rate is below
``PLUG_SHEAR_FRACTION`` of the analytic wall shear rate (f H - tau0) / eta, its edges
interpolated linearly between layer centres; the analytic plug half-width is taken with the
same threshold, z0 + threshold eta / f (a stress criterion eta' gdot < tau0 is useless with
the regularised law: eta' gdot exceeds tau0 as soon as gdot > ~7/m, i.e. for any noise).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..cases.periodic import bingham_poiseuille
from ..simulation import Simulation
from .common import ValidationResult, layer_means, save_figure, write_result, write_table

STANDARD = dict(spacing=0.005, half_width=0.05, end_time=1.5)
PLUG_SHEAR_FRACTION = 0.01


def analytic_velocity(z, half_width, force, tau0, eta):
    """Steady Bingham Poiseuille profile; z measured from the lower wall (0 <= z <= 2H)."""
    s = np.abs(np.asarray(z, float) - half_width)
    z0 = min(tau0 / force, half_width)
    s = np.maximum(s, z0)
    return force / (2 * eta) * (half_width**2 - s**2) - tau0 / eta * (half_width - s)


def plug_half_width(z, stress, tau0):
    """Half the width of the band around the channel centre where ``stress`` (any layer
    profile, here the shear rate) is below ``tau0`` (the threshold), by linear interpolation;
    0 if the centre layer is above it."""
    centre = int(np.argmin(stress))
    if stress[centre] >= tau0:
        return 0.0
    edges = []
    for step in (-1, 1):
        k = centre
        while 0 <= k + step < len(z) and stress[k + step] < tau0:
            k += step
        if not 0 <= k + step < len(z):
            edges.append(z[k])
            continue
        a, b = stress[k], stress[k + step]
        edges.append(z[k] + (tau0 - a) / (b - a) * (z[k + step] - z[k]))
    return 0.5 * abs(edges[1] - edges[0])


def _run_one(dim, out_dir, spacing, end_time, average_fraction, progress, **model_options):
    case = bingham_poiseuille(dim=dim, spacing=spacing, half_width=STANDARD["half_width"],
                              end_time=end_time, **model_options)
    p = case.parameters
    l0 = case.model.spacing
    h = p["half_width"]
    n_layers = int(round(2 * h / l0))
    t_avg = (1.0 - average_fraction) * end_time
    acc = dict(u=np.zeros(n_layers), gdot=np.zeros(n_layers), n=0)
    history = dict(t=[], umax=[])

    def record(sim, info):
        st = sim.state
        u, gdot = layer_means(st, l0, n_layers, st.velocity[:, 0], st.shear_rate)
        history["t"].append(sim.time)
        history["umax"].append(u.max())
        if sim.time >= t_avg:
            acc["u"] += u
            acc["gdot"] += gdot
            acc["n"] += 1

    sim = Simulation(case, out_dir / f"run-l0-{l0:g}", progress=progress, callbacks=[record],
                     output_interval=end_time / 5)
    sim.run()
    z = (np.arange(n_layers) + 0.5) * l0
    u = acc["u"] / max(acc["n"], 1)
    gdot = acc["gdot"] / max(acc["n"], 1)
    f, tau0, eta = p["body_force"], p["yield_stress"], p["viscosity"]
    exact = analytic_velocity(z, h, f, tau0, eta)
    l2 = float(np.sqrt(np.sum((u - exact) ** 2) / np.sum(exact**2)))
    threshold = PLUG_SHEAR_FRACTION * (f * h - tau0) / eta
    plug = plug_half_width(z, gdot, threshold)
    return dict(l0=l0, z=z, u=u, exact=exact, tau=gdot, l2=l2, plug=plug,
                plug_exact=p["plug_half_width"] + threshold * eta / f,
                particles=case.state.size, steps=sim.steps, history=history, parameters=p,
                viscous_form=case.model.viscous.viscous_form)


def run(dim: int, out_dir: Path, spacing: float | None = None, end_time: float | None = None,
        average_fraction: float = 0.2, refine: bool = True, progress: bool = True,
        **model_options) -> ValidationResult:
    if dim != 2:
        raise ValueError("bingham-poiseuille is a 2D validation (dim = 2)")
    out_dir = Path(out_dir)
    l0 = STANDARD["spacing"] if spacing is None else spacing
    t_end = STANDARD["end_time"] if end_time is None else end_time
    runs = [_run_one(dim, out_dir, l0, t_end, average_fraction, progress, **model_options)]
    if refine:
        runs.append(_run_one(dim, out_dir, l0 / 2, t_end, average_fraction, progress,
                             **model_options))
    std = runs[0]
    errors = dict(velocity_l2_rel_error=std["l2"],
                  plug_half_width_error_l0=abs(std["plug"] - std["plug_exact"]) / std["l0"],
                  plug_half_width_m=std["plug"], plug_half_width_exact_m=std["plug_exact"])
    criteria = dict(velocity_l2_rel_error="<= 0.05", plug_half_width_error_l0="<= 1.5")
    passed = errors["velocity_l2_rel_error"] <= 0.05 and errors["plug_half_width_error_l0"] <= 1.5
    if refine:
        fine = runs[1]
        errors["velocity_l2_rel_error_half_l0"] = fine["l2"]
        errors["plug_half_width_error_l0_half_l0"] = (abs(fine["plug"] - fine["plug_exact"])
                                                       / fine["l0"])
        errors["convergence_ratio"] = std["l2"] / max(fine["l2"], 1e-300)
        criteria["velocity_l2_rel_error_half_l0"] = "<= velocity_l2_rel_error (converges)"
        passed = passed and fine["l2"] <= std["l2"]
    name = "bingham-poiseuille"
    rows = []
    for r in runs:
        rows += [[f"{r['l0']:g}", f"{a:.6g}", f"{b:.6g}", f"{c:.6g}", f"{d:.6g}"]
                 for a, b, c, d in zip(r["z"], r["u"], r["exact"], r["tau"])]
    write_table(out_dir / "profile.csv", ["l0_m", "z_m", "u_mean_m_s", "u_exact_m_s",
                                          "shear_rate_mean_1_s"], rows)
    _figure(out_dir / f"{name}.png", runs)
    result = ValidationResult(name, passed, errors, criteria, figure=str(out_dir / f"{name}.png"),
                              table=str(out_dir / "profile.csv"),
                              extra=dict(spacing=std["l0"], particles=std["particles"],
                                         steps=std["steps"],
                                         viscous_form=std["viscous_form"]))
    write_result(out_dir, result)
    return result


def _figure(path, runs):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p = runs[0]["parameters"]
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
    zf = np.linspace(0, 2 * p["half_width"], 400)
    a1.plot(analytic_velocity(zf, p["half_width"], p["body_force"], p["yield_stress"],
                              p["viscosity"]), zf, "k-", lw=1, label="analytic Bingham")
    for r, mk in zip(runs, "os"):
        a1.plot(r["u"], r["z"], mk, ms=3.5, mfc="none",
                label=f"MPS l0 = {r['l0']:g} m (L2 {100 * r['l2']:.1f} %)")
    for sgn in (-1, 1):
        a1.axhline(p["half_width"] + sgn * p["plug_half_width"], color="0.6", ls=":", lw=0.8)
    a1.set_xlabel("velocity u_x (m/s)")
    a1.set_ylabel("z (m)")
    a1.set_title(f"Bingham Poiseuille: tau0 = {p['yield_stress']} Pa, eta = {p['viscosity']} Pa s"
                 f" ({runs[0]['viscous_form']} form)", fontsize=10)
    a1.legend(fontsize=8)
    for r in runs:
        h = np.array(r["history"]["umax"])
        a2.plot(r["history"]["t"], h, lw=0.8, label=f"l0 = {r['l0']:g} m")
    a2.axhline(runs[0]["exact"].max(), color="k", ls="--", lw=0.8, label="analytic plug speed")
    a2.set_xlabel("time (s)")
    a2.set_ylabel("largest layer velocity (m/s)")
    a2.legend(fontsize=8)
    save_figure(fig, path)
    plt.close(fig)
