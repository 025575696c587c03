"""Validation: the erosion threshold of Eq. 23 on a uniform slope (Mohr-Coulomb reading).

2D, periodic along the slope: a snow layer of depth h over an erodible cover of the same snow
(physics/erosion.py). The cover's top is loaded by p ~ rho g cos(theta) h and is entrained by
flowing snow when p (tan(theta) - tan(phi)) > c. Runs (``RUNS``):

* ``static``: theta = 20 deg < phi = 24 deg, c = 0: the layer rests and no cover particle is
  eroded;
* ``avalanche``: theta = 35 deg, c = 0: the layer flows and entrains the cover;
* the depth series ``h/h_c = 0.5, 0.8, 1.5, 2.5`` at theta = 35 deg with c > 0, h_c =
  c / (rho g cos(theta) (tan(theta) - tan(phi))): no erosion below the threshold, erosion
  above it, the entrained mass after ``end_time`` growing with the flowing mass's load.

Pass criteria (issue 4): static 0 eroded; avalanche > 0 eroded; depth series 0 eroded for
h < h_c, > 0 for h > h_c and non-decreasing with h; the snow particle count (moving +
erodible) constant in every step of every run (checked by the simulation).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..cases.periodic import covered_slope
from ..simulation import Simulation
from .common import ValidationResult, save_figure, write_result, write_table

G = 9.81
STANDARD = dict(spacing=0.005, cover_thickness=0.02, density=200.0, viscosity=0.012,
                friction_angle_deg=24.0, end_time=1.2, slope_deg=35.0, h_c=0.04)
DEPTH_RATIOS = (0.5, 0.8, 1.5, 2.5)


def _cohesion(h_c):
    t, f = np.radians(STANDARD["slope_deg"]), np.radians(STANDARD["friction_angle_deg"])
    return h_c * STANDARD["density"] * G * np.cos(t) * (np.tan(t) - np.tan(f))


def _run(label, out_dir, spacing, end_time, progress, depth, slope_deg, cohesion, **opts):
    p = STANDARD
    case = covered_slope(spacing=spacing, snow_depth=depth, cover_thickness=p["cover_thickness"],
                         slope_deg=slope_deg, density=p["density"], viscosity=p["viscosity"],
                         adhesive_force=cohesion, friction_angle_deg=p["friction_angle_deg"],
                         end_time=end_time, **opts)
    sim = Simulation(case, out_dir / label, progress=progress, output_interval=end_time / 5)
    summary = sim.run()
    mb = summary["mass_balance"]
    return dict(label=label, depth=case.parameters["snow_depth"], slope=slope_deg,
                cohesion=cohesion, eroded=mb["entrained_particles"],
                entrained_kg=mb["entrained_mass_kg"], cover=mb["initial_erodible"],
                max_speed=summary["final"]["max_speed_m_s"], steps=sim.steps,
                particles=case.state.size)


def run(dim: int, out_dir: Path, spacing: float | None = None, end_time: float | None = None,
        progress: bool = True, **model_options) -> ValidationResult:
    if dim != 2:
        raise ValueError("erosion-threshold is a 2D validation (dim = 2)")
    out_dir = Path(out_dir)
    p = STANDARD
    l0 = p["spacing"] if spacing is None else spacing
    t_end = p["end_time"] if end_time is None else end_time
    c = _cohesion(p["h_c"])
    runs = [_run("static", out_dir, l0, t_end, progress, 0.05, 20.0, 0.0, **model_options),
            _run("avalanche", out_dir, l0, t_end, progress, 0.05, p["slope_deg"], 0.0,
                 **model_options)]
    series = [_run(f"h-{r:g}hc", out_dir, l0, t_end, progress, r * p["h_c"], p["slope_deg"], c,
                   **model_options) for r in DEPTH_RATIOS]
    errors = dict(static_eroded=runs[0]["eroded"], avalanche_eroded=runs[1]["eroded"],
                  avalanche_entrained_fraction=runs[1]["eroded"] / max(runs[1]["cover"], 1),
                  h_c_m=p["h_c"], cohesion_Pa=c)
    below = [s for s, r in zip(series, DEPTH_RATIOS) if r < 1]
    above = [s for s, r in zip(series, DEPTH_RATIOS) if r > 1]
    for s, r in zip(series, DEPTH_RATIOS):
        errors[f"eroded_h_{r:g}hc"] = s["eroded"]
    monotone = all(a["eroded"] <= b["eroded"] for a, b in zip(series, series[1:]))
    errors["series_monotone"] = bool(monotone)
    criteria = dict(static_eroded="== 0", avalanche_eroded="> 0",
                    series="0 eroded below h_c, > 0 above, non-decreasing with h")
    passed = (runs[0]["eroded"] == 0 and runs[1]["eroded"] > 0 and monotone
              and all(s["eroded"] == 0 for s in below) and all(s["eroded"] > 0 for s in above))
    allruns = runs + series
    write_table(out_dir / "erosion.csv", ["run", "snow_depth_m", "slope_deg", "cohesion_Pa",
                                          "cover_particles", "eroded_particles",
                                          "entrained_mass_kg_per_m", "final_max_speed_m_s"],
                [[r["label"], f"{r['depth']:.4g}", r["slope"], f"{r['cohesion']:.4g}",
                  r["cover"], r["eroded"], f"{r['entrained_kg']:.4g}", f"{r['max_speed']:.4g}"]
                 for r in allruns])
    name = "erosion-threshold"
    _figure(out_dir / f"{name}.png", runs, series, p["h_c"])
    result = ValidationResult(name, passed, errors, criteria, figure=str(out_dir / f"{name}.png"),
                              table=str(out_dir / "erosion.csv"),
                              extra=dict(spacing=l0, particles=runs[0]["particles"],
                                         steps=sum(r["steps"] for r in allruns)))
    write_result(out_dir, result)
    return result


def _figure(path, runs, series, h_c):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
    a1.bar([r["label"] for r in runs], [r["eroded"] / max(r["cover"], 1) for r in runs],
           color=["C0", "C3"])
    a1.set_ylabel("eroded fraction of the cover")
    a1.set_title("c = 0: resting (20 deg) and flowing (35 deg) snow")
    h = np.array([s["depth"] for s in series])
    a2.plot(h / h_c, [s["eroded"] / max(s["cover"], 1) for s in series], "o-")
    a2.axvline(1.0, color="k", ls="--", lw=0.8, label="threshold h = h_c")
    a2.set_xlabel("flowing snow depth h / h_c")
    a2.set_ylabel("eroded fraction of the cover")
    a2.set_title("c > 0, 35 deg: erosion against the load")
    a2.legend()
    save_figure(fig, path)
    plt.close(fig)
