"""Disk space a run will need, checked before it starts (docs/robustness.md).

Where the need can be known (snapshots on a schedule, the checkpoints kept, the final state)
a run that cannot fit stops before its first step with an error naming the folder. Where it
cannot (another program filling the disk), every file but the two CSV logs is written
atomically, the CSV rows of a step cut short are dropped on resume, and the run stops with a
SimulationError that keeps the last checkpoint (simulation.py).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

# measured bytes per particle (dam break, 2D and 3D): a VTU snapshot ~170 B; a checkpoint
# ~230 B in 2D, more in 3D with its larger neighbour list
SNAPSHOT_BYTES_PER_PARTICLE = 170
CHECKPOINT_BYTES_PER_PARTICLE = 500
FINAL_BYTES_PER_PARTICLE = 110


class OutputSpaceError(ValueError):
    """The output folder's disk cannot hold the run's output."""


def output_bytes(particles: int, duration: float, interval: float, keep_checkpoints: int = 3,
                 snapshots: bool = True) -> int:
    """Bytes a run of ``duration`` seconds will write with snapshots every ``interval``."""
    n_snap = int(np.ceil(duration / interval)) + 1 if snapshots else 0
    return particles * (n_snap * SNAPSHOT_BYTES_PER_PARTICLE
                        + (keep_checkpoints + 1) * CHECKPOINT_BYTES_PER_PARTICLE
                        + FINAL_BYTES_PER_PARTICLE)


def check_disk(folder: Path, need: int) -> None:
    free = shutil.disk_usage(folder).free
    if need > free:
        raise OutputSpaceError(
            f"output folder {folder}: the run will write about {need / 2**20:,.0f} MiB "
            f"(snapshots and checkpoints) but {free / 2**20:,.0f} MiB is free; free space, "
            "choose another --out, or raise output.interval_s")
