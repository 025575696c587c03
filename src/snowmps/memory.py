"""What a run will cost in memory, before anything is allocated (a leaf module: the scenario
builders and the built-in cases both ask it; docs/robustness.md).

Memory is the particle count times the measured run cost per particle. The memory available
is $SNOWMPS_MEMORY_LIMIT_MIB, else the system's MemAvailable, else its RAM.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

BYTES_PER_PARTICLE = 4500  # measured: 433 MiB peak at 100k particles (docs/performance.md)


def available_memory() -> int:
    """Bytes this run may use: $SNOWMPS_MEMORY_LIMIT_MIB, else MemAvailable, else RAM."""
    limit = os.environ.get("SNOWMPS_MEMORY_LIMIT_MIB")
    if limit:
        return int(float(limit) * 2 ** 20)
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemAvailable:"):
                return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def finest_spacing_that_fits(need_bytes, spacing: float, budget: float) -> float:
    """The smallest l0 >= ``spacing`` with ``need_bytes(l0) <= budget``, by bisection on
    log l0 (``need_bytes`` falls as l0 grows); shared by the scenarios and the built-in cases."""
    small, large = spacing, spacing
    while need_bytes(large) > budget:
        large *= 2.0
    for _ in range(60):
        mid = np.sqrt(small * large)
        small, large = (mid, large) if need_bytes(mid) > budget else (small, mid)
    return large


def require_memory(need, spacing: float) -> None:
    """Raise a ValueError naming ``spacing`` when a case built at it cannot fit in memory.

    ``need(l0)`` gives (particles, bytes) of the case at spacing l0, from its dimensions alone,
    before anything is allocated. The spacing suggested is the finest whose case fits 80 % of
    the memory available."""
    particles, bytes_needed = need(spacing)
    have = available_memory()
    if bytes_needed <= have:
        return
    fits = finest_spacing_that_fits(lambda l0: need(l0)[1], spacing, 0.8 * have)
    raise ValueError(
        f"spacing = {spacing:g} m needs about {particles:,.0f} particles and "
        f"{bytes_needed / 2**30:.1f} GiB of memory, but {have / 2**30:.1f} GiB is available; "
        f"use a spacing of at least {fits:.3g} m")


def estimated_need(volume: float, wall_area: float, layers: int, dim: int):
    """``need`` for :func:`require_memory` from a case's dimensions: particles filling
    ``volume`` (m^dim; an area in 2D) and ``layers`` of wall over ``wall_area`` (m^(dim-1); a
    length in 2D), each at the measured run cost per particle."""

    def need(l0):
        particles = volume / l0 ** dim + layers * wall_area / l0 ** (dim - 1)
        return particles, particles * BYTES_PER_PARTICLE

    return need
