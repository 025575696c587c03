"""Built-in cases by name (``snowmps run NAME``); each builder takes ``dim`` and keywords."""

from __future__ import annotations


def _slope_runout(dim: int = 2, **kw):
    """Snow block on a 35 deg slope with a flat runout, improved model (2D only)."""
    from .slope import slope_runout

    if dim != 2:
        raise ValueError("slope-runout is a 2D case (use --dim 2)")
    return slope_runout(**kw)


def _registry() -> dict:
    from .slope import snow_block
    from .tanks import dam_break, hydrostatic

    return {"hydrostatic": hydrostatic, "dam-break": dam_break, "snow-block": snow_block,
            "slope-runout": _slope_runout}


CASE_NAMES = ("dam-break", "hydrostatic", "slope-runout", "snow-block")


def build(name: str, **kw):
    return _registry()[name](**kw)


def describe(name: str) -> str:
    return (_registry()[name].__doc__ or "").strip().splitlines()[0]
