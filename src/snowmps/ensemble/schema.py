"""The ensemble file schema (pydantic, strict like the scenario schema).

An ensemble file is a TOML file with one top-level table, ``[ensemble]``: that table is how
``snowmps check`` tells it from a scenario file. It names a base scenario, fixed changes to
it (``set``), the fields that vary (``[[ensemble.vary]]``: a list of values, a range, or a
random sample), optional alternative release areas (``[[ensemble.releases]]``) and the
thresholds of the exceedance maps (docs/ensembles.md).
"""

from __future__ import annotations

from typing import Any, Literal

from pydantic import Field, model_validator

from ..scenario.schema import Release, Strict

# a dotted path into the scenario: names, and list indices for lists (release.0.thickness_m)
FIELD_PATH = r"^[A-Za-z_][A-Za-z0-9_]*(\.([A-Za-z_][A-Za-z0-9_]*|[0-9]+))*$"
NAME = r"^[A-Za-z0-9_.-]+$"
MAX_MEMBERS = 100_000  # a typo (num = 1e6) should be an error, not a hang


class Range(Strict):
    """``num`` evenly spaced values from ``start`` to ``stop``, both included."""

    start: float
    stop: float
    num: int = Field(ge=1, le=MAX_MEMBERS)


class Bounds(Strict):
    """A uniformly sampled field: its lower and upper bound (see ``[ensemble.sampling]``)."""

    low: float
    high: float

    @model_validator(mode="after")
    def _ordered(self):
        if not self.high > self.low:
            raise ValueError("high must be greater than low")
        return self


class Vary(Strict):
    """One varied scenario field, given by exactly one of ``values``, ``range``, ``sample``."""

    field: str = Field(pattern=FIELD_PATH, description="dotted path into the scenario, e.g. "
                       "snow.friction_angle_deg or release.0.thickness_m")
    values: list[bool | int | float | str] | None = Field(None, min_length=1)
    range: Range | None = None
    sample: Bounds | None = None

    @model_validator(mode="after")
    def _one_kind(self):
        given = [k for k in ("values", "range", "sample") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(f"give exactly one of values, range, sample (got "
                             f"{', '.join(given) or 'none'})")
        return self

    @property
    def kind(self) -> str:
        return "values" if self.values is not None else (
            "range" if self.range is not None else "sample")


class Sampling(Strict):
    """How the ``sample`` fields are drawn: jointly, ``n`` points in the box of their bounds."""

    method: Literal["latin_hypercube", "monte_carlo"] = "latin_hypercube"
    n: int = Field(ge=1, le=MAX_MEMBERS, description="number of sample points")
    seed: int = Field(ge=0, description="random seed: the same seed gives the same points")


class ReleaseOption(Strict):
    """An alternative release: it replaces the base scenario's whole ``release`` list."""

    name: str = Field(min_length=1, max_length=64, pattern=NAME)
    release: list[Release] = Field(min_length=1)


class Thresholds(Strict):
    """Thresholds of the exceedance maps; a map per field and threshold."""

    pft_m: list[float] = Field([0.1], description="peak flow depth (m)")
    pfv_m_s: list[float] = Field([1.0], description="peak speed (m/s)")
    ppr_kpa: list[float] = Field([1.0], description="peak pressure rho u^2 (kPa, the "
                                 "AvaFrame convention of the _ppr rasters)")


class Ensemble(Strict):
    """A set of variants of a base scenario."""

    name: str = Field(min_length=1, max_length=80, pattern=NAME)
    description: str = ""
    base: str = Field(min_length=1, description="base scenario: a .toml path (relative to "
                      "this file) or a built-in scenario name")
    set: dict[str, Any] = Field(default_factory=dict, description="changes applied to the "
                                "base in every member: a partial scenario (tables merge, "
                                "values replace; a table with keys 0, 1, ... edits list items)")
    vary: list[Vary] = Field(default_factory=list)
    sampling: Sampling | None = None
    releases: list[ReleaseOption] = Field(default_factory=list)
    thresholds: Thresholds = Thresholds()
    # cross-field rules (a field varied twice, sampling without samples, ...) are checked
    # in expand.py, where the error can name the field as ensemble.vary.N.field


class EnsembleFile(Strict):
    """The file: only the ``[ensemble]`` table."""

    ensemble: Ensemble
