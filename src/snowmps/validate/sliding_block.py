"""Validation: thin sheets and blocks of Coulomb snow on a slope (``snowmps validate
sliding-block``; issue 22, docs/rheology.md "Thin snow").

The snow block of :func:`snowmps.cases.slope.snow_block` (the chute's frame: a flat bed, gravity
tilted by theta) with the Bingham-only law (tau0 = c + sigma tan(phi), c = 0, phi = 24 deg,
eta = 0.012 Pa s, rho = 200 kg/m^3, no erosion), released at rest:

* **sheets at rest**: 1, 2, 3, 5 and 10 layers on theta = phi - 4 deg. A Coulomb material
  below its friction angle does not move, whatever its thickness; only the block's ends may
  slump. Pass: the kinetic energy is below 0.1 % of its peak from 1 s on, to the end.
* **blocks sliding**: 5 and 10 layers on theta = phi + 10 deg with the bed friction angle
  delta = phi. The bed holds the block back by sigma_n tan(delta) = rho g h cos(theta)
  tan(delta) per area, so its centre of mass accelerates at g (sin(theta) - cos(theta)
  tan(delta)) (the viscous part of the stress adds a little resistance). Pass: the
  acceleration of a quadratic fit of the centre of mass within 10 % of that, and at most 2 %
  of the particles displaced from the centre of mass's motion by more than 5 l0.

In 2D the block is a vertical slice. In 3D it is a block of infinite width: the chute is
periodic across its span (:data:`SPAN_CELLS` l0, wide enough for the periodic neighbour
search), with no side walls. Side walls would be Coulomb walls too and carry friction of
their own, which the expected acceleration leaves out (measured between side walls 6 l0
apart: 0.29-0.40 m/s^2 for the 5-layer block against 1.865; docs/rheology.md).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..cases.slope import SNOW, snow_block
from ..diagnostics import kinetic_energy
from ..physics.rheology import Rheology
from ..simulation import Simulation
from ..state import Kind
from .common import ValidationResult, save_figure, write_result, write_table

STANDARD = dict(spacing=0.01, rest_time=1.5, slide_time=0.6)
SPAN_CELLS = 12  # the 3D block's periodic width in l0 (>= 3 cells of r_lap + skin)
REST_LAYERS = (1, 2, 3, 5, 10)
SLIDE_LAYERS = (5, 10)
G = 9.81


def _run(out_dir, dim, l0, layers, slope_deg, end_time, progress, **options):
    phi = SNOW["friction_angle_deg"]
    rheology = Rheology("bingham", adhesive_force=0.0, friction_angle_deg=phi,
                        normal_stress=options.pop("normal_stress", "overburden"),
                        bed_friction_angle_deg=options.pop("bed_friction_angle_deg", None),
                        bed_friction=options.pop("bed_friction", "yield"))
    length = 30 * l0
    case = snow_block(dim=dim, spacing=l0, slope_deg=slope_deg, block_length=length,
                      block_height=layers * l0,
                      **(dict(width=SPAN_CELLS * l0, periodic_span=True) if dim == 3
                         else dict(width=6 * l0)),
                      chute_length=length + 0.5 * G * end_time ** 2 + 20 * l0,
                      end_time=end_time, rheology=rheology, block_start=10 * l0, **options)
    moving0 = case.state.kind == Kind.MOVING
    start = dict(zip(case.state.particle_id[moving0].tolist(),
                     case.state.position[moving0].copy()))
    rec = dict(t=[], ke=[], com=[])

    def record(sim, info):
        s = sim.state
        snow = s.kind == Kind.MOVING
        rec["t"].append(sim.time)
        rec["ke"].append(kinetic_energy(s, sim.model.particle_mass))
        rec["com"].append(float(s.position[snow, 0].mean()) if snow.any() else np.nan)

    name = f"{slope_deg:g}deg-{layers}layers"
    sim = Simulation(case, out_dir / name, progress=progress, callbacks=[record],
                     output_interval=max(end_time / 5, 0.1))
    sim.run()
    s = sim.state
    out = {k: np.array(v, float) for k, v in rec.items()}
    snow = s.kind == Kind.MOVING
    shift = np.array([p - start[i] for i, p in zip(s.particle_id[snow].tolist(),
                                                   s.position[snow])])
    # off the body: displaced from the centre of mass's motion by more than 5 l0
    out["off_body"] = float(np.mean(np.linalg.norm(shift - shift.mean(axis=0), axis=1)
                                    > 5 * l0)) if len(shift) else float("nan")
    return out


def run(dim: int, out_dir: Path, spacing: float | None = None, progress: bool = True,
        rest_layers=REST_LAYERS, slide_layers=SLIDE_LAYERS, **options) -> ValidationResult:
    out_dir = Path(out_dir)
    l0 = STANDARD["spacing"] if spacing is None else spacing
    phi = SNOW["friction_angle_deg"]
    errors, criteria, rows, runs = {}, {}, [], {}
    passed = True
    for n in rest_layers:
        r = _run(out_dir, dim, l0, n, phi - 4.0, STANDARD["rest_time"], progress, **options)
        runs[("rest", n)] = r
        late = r["t"] >= 1.0
        ratio = float(r["ke"][late].max() / max(r["ke"].max(), 1e-300)) if late.any() else 1.0
        errors[f"rest_{n}_layers_late_kinetic_energy_ratio"] = ratio
        errors[f"rest_{n}_layers_com_moved_m"] = float(r["com"][-1] - r["com"][0])
        criteria[f"rest_{n}_layers_late_kinetic_energy_ratio"] = "< 0.001 from 1 s on"
        passed &= ratio < 1e-3
    theta = np.radians(phi + 10.0)
    expected = G * (np.sin(theta) - np.cos(theta) * np.tan(np.radians(phi)))
    errors["slide_expected_acceleration_m_s2"] = float(expected)
    for n in slide_layers:
        r = _run(out_dir, dim, l0, n, phi + 10.0, STANDARD["slide_time"], progress, **options)
        runs[("slide", n)] = r
        t, com = r["t"], r["com"]
        use = t >= 0.1
        a = 2.0 * np.polyfit(t[use], com[use], 2)[0]
        err = abs(a - expected) / expected
        errors[f"slide_{n}_layers_acceleration_m_s2"] = float(a)
        errors[f"slide_{n}_layers_acceleration_rel_error"] = float(err)
        errors[f"slide_{n}_layers_off_body_fraction"] = r["off_body"]
        criteria[f"slide_{n}_layers_acceleration_rel_error"] = "<= 0.10"
        criteria[f"slide_{n}_layers_off_body_fraction"] = "<= 0.02 (more than 5 l0 off)"
        passed &= err <= 0.10 and r["off_body"] <= 0.02
    for (kind, n), r in runs.items():
        rows += [[kind, n, f"{a:.6g}", f"{b:.6g}", f"{c:.6g}"]
                 for a, b, c in zip(r["t"], r["ke"], r["com"])]
    write_table(out_dir / "sliding-block.csv",
                ["case", "layers", "time_s", "kinetic_energy_J", "com_x_m"], rows)
    name = "sliding-block"
    _figure(out_dir / f"{name}.png", runs, expected)
    result = ValidationResult(name, bool(passed), errors, criteria,
                              figure=str(out_dir / f"{name}.png"),
                              table=str(out_dir / "sliding-block.csv"),
                              extra=dict(spacing=l0, dim=dim,
                                         normal_stress=options.get("normal_stress",
                                                                   "overburden")))
    write_result(out_dir, result)
    return result


def _figure(path, runs, expected):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4.2))
    for (kind, n), r in runs.items():
        if kind == "rest":
            a1.semilogy(r["t"], np.maximum(r["ke"] / max(r["ke"].max(), 1e-300), 1e-9),
                        label=f"{n} layers")
        else:
            a2.plot(r["t"], r["com"] - r["com"][0], label=f"{n} layers")
    a1.axhline(1e-3, color="k", ls=":", label="0.1 % of the peak")
    a1.set_xlabel("time (s)")
    a1.set_ylabel("kinetic energy / its peak")
    a1.set_title("sheets at phi - 4 deg")
    a1.legend()
    t = np.linspace(0, max(r["t"].max() for r in runs.values()), 50)
    a2.plot(t, 0.5 * expected * t ** 2, "k--", label="g (sin - cos tan delta) t^2 / 2")
    a2.set_xlabel("time (s)")
    a2.set_ylabel("centre of mass moved along the slope (m)")
    a2.set_title("blocks at phi + 10 deg")
    a2.legend()
    save_figure(fig, path)
    plt.close(fig)
