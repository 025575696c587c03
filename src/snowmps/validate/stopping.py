"""Validation: a snow block on a slope with a flat runout, Bingham-only against the improved
model (Saito et al. 2012, Fig. 10).

The two runs differ only in the paper's switch: "bingham-only" (Bingham law, no
erosion-deposition) and "improved" (Bingham-dilatant law with erosion-deposition, Eq. 23).
The propagation distance is the front of the avalanche's snow (moving particles and
deposits) along x from the top of the slope (:meth:`snowmps.simulation.Simulation.front`).

Pass criteria (issue 4): with the improved model the front reaches a plateau, its speed over
the last ``window`` seconds below 1 % of its peak speed, and the deposit stays at rest: the
snow's kinetic energy at the end below 1 % of its peak and the count of erodible (deposited)
particles changing by at most 1 % over the window. The snow particle count is checked every
step by the simulation (moving + erodible = initial total). The Bingham-only run's final front
speed is reported beside it (the paper: its movement "will continue infinitely").
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..cases.slope import slope_runout
from ..diagnostics import kinetic_energy
from ..simulation import Simulation
from ..state import Kind
from .common import ValidationResult, save_figure, write_result, write_table

STANDARD = dict(spacing=0.01, end_time=4.0)
MODELS = {"bingham-only": dict(rheology="bingham", erosion=False),
          "improved": dict(rheology="bingham_dilatant", erosion=True)}


def _run(name, out_dir, spacing, end_time, progress, **model_options):
    case = slope_runout(spacing=spacing, end_time=end_time, **MODELS[name], **model_options)
    rec = dict(t=[], front=[], ke=[], erodible=[], moving=[])

    def record(sim, info):
        rec["t"].append(sim.time)
        rec["front"].append(sim.front())
        rec["ke"].append(kinetic_energy(sim.state, sim.model.particle_mass))
        rec["erodible"].append(sim.state.count(Kind.ERODIBLE))
        rec["moving"].append(sim.state.count(Kind.MOVING))

    sim = Simulation(case, out_dir / name, progress=progress, callbacks=[record],
                     output_interval=0.1)
    summary = sim.run()
    return {k: np.array(v, float) for k, v in rec.items()} | dict(
        summary=summary, particles=case.state.size, steps=sim.steps)


def _front_speed(t, front, t0, t1):
    """Mean front speed over [t0, t1] (m/s)."""
    a = np.searchsorted(t, t0)
    b = min(np.searchsorted(t, t1), len(t) - 1)
    return float((front[b] - front[a]) / max(t[b] - t[a], 1e-12))


def run(dim: int, out_dir: Path, spacing: float | None = None, end_time: float | None = None,
        window: float = 1.0, progress: bool = True, **model_options) -> ValidationResult:
    if dim != 2:
        raise ValueError("stopping is a 2D validation (dim = 2)")
    out_dir = Path(out_dir)
    l0 = STANDARD["spacing"] if spacing is None else spacing
    t_end = STANDARD["end_time"] if end_time is None else end_time
    runs = {name: _run(name, out_dir, l0, t_end, progress, **model_options) for name in MODELS}
    errors, criteria = {}, {}
    for name, r in runs.items():
        t, front = r["t"], r["front"]
        dt = np.diff(t)
        speed = np.diff(front) / np.where(dt > 0, dt, np.inf)
        # peak front speed from 0.1 s averages (single steps are noisy)
        k = max(1, int(round(0.1 / max(np.median(dt), 1e-12))))
        smooth = np.convolve(speed, np.ones(k) / k, mode="valid") if len(speed) >= k else speed
        peak = float(np.max(smooth)) if len(smooth) else 0.0
        final = _front_speed(t, front, t[-1] - window, t[-1])
        key = name.replace("-", "_")
        errors[f"{key}_front_final_m"] = float(front[-1])
        errors[f"{key}_front_speed_final_m_s"] = final
        errors[f"{key}_front_speed_peak_m_s"] = peak
        errors[f"{key}_front_speed_ratio"] = final / peak if peak > 0 else float("nan")
        errors[f"{key}_kinetic_energy_ratio"] = float(r["ke"][-1] / max(r["ke"].max(), 1e-300))
        a = np.searchsorted(t, t[-1] - window)
        errors[f"{key}_erodible_change"] = float(
            abs(r["erodible"][-1] - r["erodible"][a]) / max(r["erodible"][-1], 1))
        errors[f"{key}_deposited_particles"] = r["summary"]["mass_balance"][
            "deposited_particles"]
    criteria["improved_front_speed_ratio"] = "<= 0.01 (plateau)"
    criteria["improved_kinetic_energy_ratio"] = "<= 0.01 (deposit at rest)"
    criteria["improved_erodible_change"] = "<= 0.01 (deposit stays)"
    passed = (errors["improved_front_speed_ratio"] <= 0.01
              and errors["improved_kinetic_energy_ratio"] <= 0.01
              and errors["improved_erodible_change"] <= 0.01)
    rows = []
    for name, r in runs.items():
        rows += [[name, f"{a:.6g}", f"{b:.6g}", f"{c:.6g}", int(d), int(e)]
                 for a, b, c, d, e in zip(r["t"], r["front"], r["ke"], r["moving"],
                                          r["erodible"])]
    write_table(out_dir / "propagation.csv", ["model", "time_s", "front_m",
                                              "kinetic_energy_J_per_m", "moving", "erodible"],
                rows)
    name = "stopping"
    _figure(out_dir / f"{name}.png", runs, window)
    first = next(iter(runs.values()))
    result = ValidationResult(name, passed, errors, criteria, figure=str(out_dir / f"{name}.png"),
                              table=str(out_dir / "propagation.csv"),
                              extra=dict(spacing=l0, particles=first["particles"],
                                         steps=sum(r["steps"] for r in runs.values())))
    write_result(out_dir, result)
    return result


def _figure(path, runs, window):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
    for (name, r), c in zip(runs.items(), ("C0", "C3")):
        a1.plot(r["t"], r["front"], color=c, label=name)
        a2.semilogy(r["t"], np.maximum(r["ke"], 1e-12), color=c, label=name)
    t = next(iter(runs.values()))["t"]
    a1.axvspan(t[-1] - window, t[-1], color="0.92", label="plateau window")
    a1.set_xlabel("time (s)")
    a1.set_ylabel("propagation distance along x (m)")
    a1.set_title("Snow block on a slope with a flat runout (cf. Fig. 10)")
    a1.legend()
    a2.set_xlabel("time (s)")
    a2.set_ylabel("kinetic energy of the moving snow (J/m)")
    a2.legend()
    save_figure(fig, path)
    plt.close(fig)
