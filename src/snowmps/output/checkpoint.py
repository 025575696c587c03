"""Checkpoints of a run: everything the next step depends on, written atomically.

A checkpoint is a pickle (temporary file, fsync, rename: ``output/atomic.py``) of one record:
the case (model and particle state), the run's settings and progress (progress.py: the clock,
the counters, the writers' schedules, the snapshot index, the peak rasters), and the neighbour
list with its build count (the list's reference positions decide when it is rebuilt and the
build count when particles are re-sorted). The preconditioners are not stored: the run
rebuilds them after every checkpoint, interrupted or not, so a resumed run repeats the
uninterrupted one bit for bit (tests/test_checkpoint.py). ``checkpoints/`` keeps the last
few. :meth:`snowmps.simulation.Simulation.resume` reads the latest.
"""

from __future__ import annotations

import pickle
from pathlib import Path

from .atomic import atomic_path

FORMAT = 3  # 3: grouped model settings, one progress record


def save_checkpoint(folder: Path, record: dict, steps: int, keep: int) -> Path:
    """Write ``record`` (plain data: case, settings, progress, neighbors, builds) as the
    checkpoint of step ``steps``; keep the last ``keep`` checkpoints."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"checkpoint_{steps:09d}.pkl"
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            pickle.dump({"format": FORMAT, **record}, f, protocol=pickle.HIGHEST_PROTOCOL)
    for old in sorted(folder.glob("checkpoint_*.pkl"))[:-max(keep, 1)]:
        old.unlink()
    return path


def latest(folder: Path) -> Path | None:
    found = sorted(Path(folder).glob("checkpoint_*.pkl"))
    return found[-1] if found else None


def load_latest(run_dir: Path) -> dict:
    """The record of ``run_dir``'s latest checkpoint; a ValueError naming the file when there
    is none or it cannot be read."""
    path = latest(Path(run_dir) / "checkpoints")
    if path is None:
        raise ValueError(f"{run_dir} has no checkpoint (checkpoints/checkpoint_*.pkl); "
                         "a run writes one every 10 output intervals and on Ctrl-C")
    try:
        with open(path, "rb") as f:
            data = pickle.load(f)
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError, ImportError) as e:
        raise ValueError(f"{path}: unreadable checkpoint ({e})") from None
    if data.get("format") != FORMAT:
        raise ValueError(f"{path}: checkpoint format {data.get('format')} is not {FORMAT} "
                         "(written by another version of snowmps)")
    return data
