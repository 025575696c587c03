"""Where a run's settings lie outside what the validations checked (docs/validation.md,
"Accuracy at the defaults"): a leaf module, read by ``snowmps check`` and the run's summary.

Each rule names the validation, what it was run at and what this case has:

* **water** (a Newtonian law) with a free surface: `dam-break-2d` holds its 10 % only at Courant
  <= 0.025 with l0 = a/40; at the default 0.2 the front runs 14 % (a/20) to 17 % (a/40) ahead
  of Martin & Moyce (validation/dam_break_accuracy.py);
* **snow**: the snow validations (coulomb-slope, stopping, erosion-threshold,
  bingham-poiseuille) run at Courant 0.2 with at least 10 layers across the snow;
* **thin snow** (any release under 10 layers): the Coulomb strength vanishes at the free
  surface (docs/rheology.md, "Thin snow"), so a thin release slides below its friction angle.
"""

from __future__ import annotations

WATER_COURANT = 0.025
SNOW_COURANT = 0.2
SNOW_LAYERS = 10


def outside_validated(case) -> list[str]:
    """One line per setting of ``case`` outside what was validated (empty: all within)."""
    m = case.model
    courant = m.time.courant
    out = []
    if m.rheology.is_newtonian:
        if courant > WATER_COURANT:
            out.append(f"courant = {courant:g}: water surges are validated at Courant <= "
                       f"{WATER_COURANT:g} (dam-break-2d within 10 % at l0 = a/40); at 0.2 the "
                       "front runs 14-17 % ahead of Martin & Moyce")
        return out
    if courant > SNOW_COURANT:
        out.append(f"courant = {courant:g}: the snow validations run at Courant "
                   f"<= {SNOW_COURANT:g}")
    layers = (case.defined_snow or {}).get("thinnest_release_m")
    if layers is not None and layers / m.spacing < SNOW_LAYERS - 1e-9:
        out.append(f"the thinnest release is {layers / m.spacing:.3g} particle layers thick "
                   f"(l0 = {m.spacing:g} m): the snow validations resolve the snow with at "
                   f"least {SNOW_LAYERS} layers, and thin snow loses its Coulomb strength at "
                   "the free surface (docs/rheology.md)")
    return out
