"""Shared pieces of the validation cases: result records, tables, figure style."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..output.atomic import write_text
from ..output.figures import save_figure, write_table  # noqa: F401  (shared)


@dataclass
class ValidationResult:
    name: str
    passed: bool
    errors: dict  # measured numbers
    criteria: dict  # the pass criterion, as text per error
    figure: str | None = None
    table: str | None = None
    extra: dict = field(default_factory=dict)

    def json_line(self) -> str:
        """One line of strict JSON: a number that could not be measured (NaN, inf) is null."""
        return json.dumps({"name": self.name, "passed": bool(self.passed),
                           "errors": _finite_or_none(self.errors),
                           "criteria": self.criteria, "figure": self.figure,
                           "table": self.table, **_finite_or_none(self.extra)},
                          allow_nan=False)


def _finite_or_none(value):
    """``value`` with numpy scalars as Python numbers and non-finite floats as None."""
    if isinstance(value, dict):
        return {k: _finite_or_none(v) for k, v in value.items()}
    if isinstance(value, np.ndarray):
        return _finite_or_none(value.tolist())
    if isinstance(value, (list, tuple)):
        return [_finite_or_none(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if np.isfinite(value) else None
    return value


def write_result(out_dir: Path, result: ValidationResult) -> None:
    write_text(out_dir / "result.json", result.json_line() + "\n")


def layer_means(state, l0: float, n_layers: int, *fields):
    """Means of per-particle ``fields`` of the moving particles over layers of thickness l0 in
    z (layer k: k l0 <= z < (k + 1) l0, clipped to the n_layers); one array per field."""
    from ..state import Kind

    fluid = state.kind == Kind.MOVING
    layer = np.clip((state.position[fluid, 2] / l0).astype(int), 0, n_layers - 1)
    counts = np.maximum(np.bincount(layer, None, n_layers), 1)
    return [np.bincount(layer, f[fluid], n_layers) / counts for f in fields]
