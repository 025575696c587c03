"""Where a run's settings lie outside what the validations checked (docs/validation.md,
"Accuracy at the defaults"): a leaf module, read by ``snowmps check`` and the run's summary.

Each rule names the validation, what it was run at and what this case has:

* **water** (a Newtonian law) with a free surface: `dam-break-2d` holds its 10 % only at Courant
  <= 0.025 with l0 = a/40; at the default 0.2 the front runs 14 % (a/20) to 17 % (a/40) ahead
  of Martin & Moyce, and at 0.025 it is 10.5 % (a/20) and 12.8 % (a/30) ahead; no smaller step
  brings a/20 within 10 % (validation/dam_break_accuracy.py). So a surge (a water column that
  does not fill its tank) is named when its column is under 40 particles wide;
* **snow**: the snow validations (coulomb-slope, stopping, erosion-threshold,
  bingham-poiseuille) run at Courant 0.2 with at least 10 layers across the snow;
* **thin snow** (any release under 10 layers): the Coulomb strength vanishes at the free
  surface (docs/rheology.md, "Thin snow"), so a thin release slides below its friction angle.
"""

from __future__ import annotations

WATER_COURANT = 0.025
WATER_COLUMN_LAYERS = 40  # dam-break-2d passes at l0 = a/40, not at a/30 or a/20
SNOW_COURANT = 0.2
SNOW_LAYERS = 10


def outside_validated(case) -> list[str]:
    """One line per setting of ``case`` outside what was validated (empty: all within)."""
    m = case.model
    courant = m.time.courant
    out = []
    if m.rheology.is_newtonian:
        if still_water(case):  # validated by hydrostatic-2d/3d at the engine's defaults
            return out
        if courant > WATER_COURANT:
            out.append(f"courant = {courant:g}: water surges are validated at Courant <= "
                       f"{WATER_COURANT:g} (dam-break-2d within 10 % at l0 = a/40); at 0.2 the "
                       "front runs 14-17 % ahead of Martin & Moyce")
        column = surge_column(case)
        if column is not None and column / m.spacing < WATER_COLUMN_LAYERS - 1e-9:
            out.append(f"the water column is {column / m.spacing:.3g} particles wide (a = "
                       f"{column:g} m, l0 = {m.spacing:g} m): dam-break-2d holds its 10 % at "
                       f"l0 = a/{WATER_COLUMN_LAYERS} only; at a/20 and a/30 the front runs "
                       "10.5 % and 12.8 % ahead of Martin & Moyce")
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


def still_water(case) -> bool:
    """Water that fills its tank end to end (the hydrostatic cases and scenarios)."""
    params = case.parameters or {}
    if case.name in ("hydrostatic", "tilted-tank"):
        return True
    return "tank_m" in params and "a" not in params and surge_column(case) is None and bool(
        (params.get("scenario") or {}).get("release"))


def surge_column(case) -> float | None:
    """The width a (m, along x) of a water column that is released into a longer tank: the
    dam-break case's ``a``, or a scenario's block release in a tank it does not fill; None for
    still water (a tank filled end to end) and everything else."""
    params = case.parameters or {}
    if "a" in params:
        return float(params["a"])
    tank, sc = params.get("tank_m"), params.get("scenario")
    if tank is None or not isinstance(sc, dict):
        return None
    widths = [r["hi_m"][0] - r["lo_m"][0] for r in sc.get("release") or ()
              if r.get("type") == "block"]
    if not widths or min(widths) >= tank[0] - 1e-9:
        return None
    return float(min(widths))
