"""Validation: still water in a closed tank (hydrostatic pressure, no leak, flat surface).

Pass criteria (issue 2): after settling, the time-averaged pressure at the tank floor within
2 % of rho g H; the time-averaged pressure profile within 3 % RMS (of rho g H) of
rho g (H - z); no particle leaks into a wall; no particle rises more than 0.5 l0 above the
initial surface. The temporal oscillation of the floor pressure is reported.

The floor pressure is the pressure at the floor face z = 0, interpolated between the lowest
fluid layer (z = l0/2) and the first inner-wall layer (z = -l0/2) below the water.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..cases.tanks import hydrostatic
from ..simulation import Simulation
from ..state import Kind
from .common import ValidationResult, save_figure, write_result, write_table

STANDARD = {2: dict(spacing=0.01, height=0.5, width=0.5, end_time=3.0),
            3: dict(spacing=0.025, height=0.5, width=0.5, end_time=2.0)}


def run(dim: int, out_dir: Path, spacing: float | None = None, end_time: float | None = None,
        settle_fraction: float = 0.5, progress: bool = True, **model_options) -> ValidationResult:
    opts = dict(STANDARD[dim])
    if spacing is not None:
        opts["spacing"] = spacing
    if end_time is not None:
        opts["end_time"] = end_time
    case = hydrostatic(dim=dim, **opts, **model_options)
    m = case.model
    l0, height, width = m.spacing, case.parameters["height"], case.parameters["width"]
    rho_g = m.material.density * abs(m.material.gravity[2])
    s = case.state
    interior = (s.position[:, 0] > 0) & (s.position[:, 0] < width)
    if dim == 3:
        interior &= (s.position[:, 1] > 0) & (s.position[:, 1] < width)
    floor_wall_ids = s.particle_id[interior & (s.kind == Kind.INNER_WALL)
                                   & np.isclose(s.position[:, 2], -0.5 * l0)]
    z_top0 = s.position[s.kind == Kind.MOVING, 2].max()
    n_layers = int(round(height / l0))
    t_settle = settle_fraction * case.end_time
    samples = dict(t=[], floor=[], zmax=[], leak=[])
    profile_sum = np.zeros(n_layers)
    profile_n = np.zeros(n_layers)

    def record(sim, info):
        st = sim.state
        fluid = st.kind == Kind.MOVING
        z = st.position[fluid, 2]
        layer = np.clip((z / l0).astype(int), 0, n_layers - 1)
        bottom_fluid = st.pressure[fluid][layer == 0].mean()
        if len(floor_wall_ids):  # particle walls: between the bottom layer and the first wall
            wall = np.isin(st.particle_id, floor_wall_ids)
            floor = 0.5 * (bottom_fluid + st.pressure[wall].mean())
        else:  # surface walls: the bottom layer continued to the floor as the wall does it
            floor = bottom_fluid + rho_g * float(z[layer == 0].mean())
        p = st.position[fluid]
        lo = -1e-9
        leak = ((p[:, 0] < lo) | (p[:, 0] > width - lo) | (p[:, 2] < lo)).sum()
        if dim == 3:
            leak += ((p[:, 1] < lo) | (p[:, 1] > width - lo)).sum()
        samples["t"].append(sim.time)
        samples["floor"].append(floor)
        samples["zmax"].append(z.max())
        samples["leak"].append(int(leak))
        if sim.time >= t_settle:
            profile_sum[:] += np.bincount(layer, st.pressure[fluid], n_layers)
            profile_n[:] += np.bincount(layer, None, n_layers)

    sim = Simulation(case, out_dir / "run", progress=progress, callbacks=[record],
                     output_interval=case.end_time / 10)
    sim.run()

    t = np.array(samples["t"])
    floor = np.array(samples["floor"])
    settled = t >= t_settle
    floor_mean = float(floor[settled].mean())
    floor_error = abs(floor_mean - rho_g * height) / (rho_g * height)
    oscillation = float(floor[settled].std() / (rho_g * height))
    # the amplitude in time: half the peak-to-peak swing of the floor pressure once settled
    amplitude = float(0.5 * np.ptp(floor[settled]) / (rho_g * height))
    z_layer = (np.arange(n_layers) + 0.5) * l0
    profile = profile_sum / np.maximum(profile_n, 1)
    exact = rho_g * (height - z_layer)
    profile_rms = float(np.sqrt(np.mean((profile - exact) ** 2)) / (rho_g * height))
    max_rise = float((np.max(samples["zmax"]) - z_top0) / l0)
    leaks = int(np.max(samples["leak"]))
    errors = dict(floor_pressure_rel_error=floor_error, profile_rms_rel_error=profile_rms,
                  floor_pressure_oscillation_rel_std=oscillation,
                  floor_pressure_oscillation_rel_amplitude=amplitude, max_rise_l0=max_rise,
                  leaked_particles=leaks, floor_pressure_mean_Pa=floor_mean,
                  rho_g_H_Pa=rho_g * height)
    criteria = dict(floor_pressure_rel_error="<= 0.02", profile_rms_rel_error="<= 0.03",
                    max_rise_l0="<= 0.5", leaked_particles="== 0")
    passed = floor_error <= 0.02 and profile_rms <= 0.03 and max_rise <= 0.5 and leaks == 0

    name = f"hydrostatic-{dim}d"
    write_table(out_dir / "profile.csv", ["z_m", "p_mean_Pa", "p_exact_Pa"],
                [[f"{a:.6g}", f"{b:.6g}", f"{c:.6g}"] for a, b, c in zip(z_layer, profile, exact)])
    write_table(out_dir / "floor_pressure.csv", ["time_s", "floor_pressure_Pa"],
                [[f"{a:.6g}", f"{b:.6g}"] for a, b in zip(t, floor)])
    _figure(out_dir / f"{name}.png", t, floor, rho_g * height, t_settle, z_layer, profile,
            exact, dim, l0)
    result = ValidationResult(name, passed, errors, criteria, figure=str(out_dir / f"{name}.png"),
                              table=str(out_dir / "profile.csv"),
                              extra=dict(spacing=l0, particles=case.state.size,
                                         steps=sim.steps))
    write_result(out_dir, result)
    return result


def _figure(path, t, floor, p_exact, t_settle, z, profile, exact, dim, l0):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
    a1.plot(t, floor, lw=0.8, label="MPS, floor face")
    a1.axhline(p_exact, color="k", ls="--", label=r"$\rho g H$")
    a1.axvspan(t_settle, t[-1], color="0.9", label="averaging window")
    a1.set_xlabel("time t (s)")
    a1.set_ylabel("floor pressure (Pa)")
    a1.set_title(f"Hydrostatic tank {dim}D, l0 = {l0:g} m")
    a1.legend(loc="lower right")
    a2.plot(exact, z, "k--", label=r"$\rho g (H - z)$")
    a2.plot(profile, z, "o", ms=3, label="MPS, time-averaged")
    a2.set_xlabel("pressure p (Pa)")
    a2.set_ylabel("height z (m)")
    a2.legend()
    save_figure(fig, path)
    plt.close(fig)
