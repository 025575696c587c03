"""Run one scenario into a folder: what ``snowmps run FILE`` does, as a function.

The ensemble's workers call this, so that a member's results are those of ``snowmps run`` on
the member's scenario file (same case, same Simulation options, same outputs), bit for bit at
the same numba thread count.
"""

from __future__ import annotations

from pathlib import Path

from .build import build_case
from .schema import Scenario


def scenario_simulation(sc: Scenario, base_dir: Path | None, out: Path, *,
                        progress: bool = False, **options):
    """The :class:`~snowmps.simulation.Simulation` of ``sc`` writing into ``out``; ``options``
    are Simulation's keyword arguments (the defaults are those of ``snowmps run``)."""
    from ..simulation import Simulation

    return Simulation(build_case(sc, base_dir), out, progress=progress, **options)


def run_scenario(sc: Scenario, base_dir: Path | None, out: Path, **options) -> dict:
    """Build and run ``sc`` into ``out``; returns the summary (``summary.json``)."""
    return scenario_simulation(sc, base_dir, out, **options).run()
