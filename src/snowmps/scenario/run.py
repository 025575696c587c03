"""Run one scenario into a folder: what ``snowmps run FILE`` does, as a function.

The ensemble's workers call this, so that a member's results are those of ``snowmps run`` on
the member's scenario file (same case, same Simulation options, same outputs), bit for bit at
the same numba thread count.
"""

from __future__ import annotations

from pathlib import Path

from .build import build_case
from .schema import Scenario


def run_scenario(sc: Scenario, base_dir: Path | None, out: Path, *, progress: bool = False,
                 **options) -> dict:
    """Build and run ``sc`` into ``out``; ``options`` are Simulation's keyword arguments (the
    defaults are those of ``snowmps run``). Returns the summary (``summary.json``)."""
    from ..simulation import Simulation

    return Simulation(build_case(sc, base_dir), out, progress=progress, **options).run()
