"""The constitutive law of Saito et al. (2012), Fig. 4: shear stress against shear rate.

Draws the law of Eq. 22 for the given parameters (and pressure, which sets tau0 = c + p
tan(phi)), with the ideal Bingham line (Eq. 20) and the dilatant branch (Eq. 21) extended
beyond the switching shear rate for reference.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..output.atomic import atomic_path
from ..physics.rheology import Rheology
from ..output.figures import write_table


def plot_constitutive_law(path: Path, *, viscosity: float, adhesive_force: float,
                          friction_angle_deg: float, pressure: float, stress_growth: float,
                          switching_shear_rate: float, dilatant_coefficient: float | None = None,
                          max_shear_rate: float | None = None) -> tuple[Path, Path]:
    """Write ``path`` (PNG) and ``path`` with suffix .csv; returns both paths."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    params = dict(adhesive_force=adhesive_force, friction_angle_deg=friction_angle_deg,
                  stress_growth=stress_growth, switching_shear_rate=switching_shear_rate,
                  dilatant_coefficient=dilatant_coefficient)
    combined = Rheology("bingham_dilatant", **params)
    bingham = Rheology("bingham", **params)
    g0 = switching_shear_rate
    gmax = max_shear_rate or 2.5 * g0
    g = np.linspace(0.0, gmax, 801)
    p = np.full_like(g, pressure)
    tau0 = adhesive_force + max(pressure, 0.0) * combined.tan_phi
    tau_c = combined.stress(g, p, viscosity)
    tau_b = bingham.stress(g, p, viscosity)
    k = (dilatant_coefficient if dilatant_coefficient is not None
         else float(bingham.stress(np.array([g0]), p[:1], viscosity)[0]) / g0**2)

    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    ax.plot(g, tau_c, "k-", lw=2, label="Bingham-dilatant, Eq. 22")
    ax.plot(g, tau_b, "C0--", lw=1, label="regularised Bingham (Eq. 22, first branch)")
    ax.plot(g, viscosity * g + tau0, "C0:", lw=1, label=r"ideal Bingham $\eta\dot\gamma+\tau_0$")
    ax.plot(g, k * g**2, "C3:", lw=1, label=rf"dilatant $k\dot\gamma^2$, k = {k:.3g} Pa s$^2$")
    ax.axvline(g0, color="0.5", lw=0.8)
    ax.annotate(r"$\dot\gamma_0$", (g0, 0), xytext=(4, 4), textcoords="offset points")
    ax.axhline(tau0, color="0.7", lw=0.8)
    ax.set_xlim(0, gmax)
    ax.set_ylim(0, 1.1 * tau_c.max())
    ax.set_xlabel(r"shear rate $\dot\gamma$ (1/s)")
    ax.set_ylabel(r"shear stress $\tau$ (Pa)")
    ax.set_title(rf"$\eta$ = {viscosity:g} Pa s, c = {adhesive_force:g} Pa, "
                 rf"$\phi$ = {friction_angle_deg:g}°, p = {pressure:g} Pa, m = {stress_growth:g} s")
    ax.legend(fontsize=8, loc="upper left")
    path = Path(path)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, bbox_inches="tight", format="png")
    plt.close(fig)
    table = path.with_suffix(".csv")
    write_table(table, ["shear_rate_1_s", "stress_bingham_dilatant_Pa", "stress_bingham_Pa",
                        "viscosity_bingham_dilatant_Pa_s"],
                [[f"{a:.6g}", f"{b:.6g}", f"{c:.6g}", f"{d:.6g}"]
                 for a, b, c, d in zip(g, tau_c, tau_b,
                                       combined.viscosity(g, p, viscosity))])
    return path, table
