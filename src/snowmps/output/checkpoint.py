"""Checkpoints of a run: everything the next step depends on, written atomically.

A checkpoint is a pickle (temporary file, fsync, rename: ``output/atomic.py``) of the case
(model and particle state), the simulation's clock and counters, the snapshot index and the
neighbour list with its build count (the list's reference positions decide when it is rebuilt
and the build count when particles are re-sorted). The preconditioners are not stored: the
run rebuilds them after every checkpoint, interrupted or not, so a resumed run repeats the
uninterrupted one bit for bit (tests/test_checkpoint.py). ``checkpoints/`` keeps the last few.
"""

from __future__ import annotations

import pickle
from pathlib import Path

from .atomic import atomic_path

FORMAT = 2
FIELDS = ("time", "steps", "next_output", "next_checkpoint", "snapshot_entries",
          "deposited_total", "eroded_total", "initial_moving", "initial_erodible",
          "stage_seconds", "end_time", "output_interval", "checkpoint_interval",
          "checkpoint_wall_interval", "keep_checkpoints", "write_snapshots", "removed_total",
          "unconverged_solves", "allow_unconverged", "max_step_fraction", "domain", "peaks",
          "energy_growth_fraction", "gravity_work", "peak_kinetic", "excess_min", "excess",
          "max_front", "peak_speed", "obstacle_peaks")


def save_checkpoint(sim, folder: Path, keep: int) -> Path:
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    data = {"format": FORMAT, "case": sim.case, "out_dir": str(sim.out_dir),
            "neighbors": sim.work.neighbors, "builds": sim.work.builds,
            **{k: getattr(sim, k) for k in FIELDS}}
    path = folder / f"checkpoint_{sim.steps:09d}.pkl"
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            pickle.dump(data, f, protocol=pickle.HIGHEST_PROTOCOL)
    for old in sorted(folder.glob("checkpoint_*.pkl"))[:-max(keep, 1)]:
        old.unlink()
    return path


def latest(folder: Path) -> Path | None:
    found = sorted(Path(folder).glob("checkpoint_*.pkl"))
    return found[-1] if found else None


def load_latest(run_dir: Path, progress: bool = True):
    from ..simulation import Simulation

    path = latest(run_dir / "checkpoints")
    if path is None:
        raise ValueError(f"{run_dir} has no checkpoint (checkpoints/checkpoint_*.pkl); "
                         "a run writes one every 10 output intervals and on Ctrl-C")
    try:
        with open(path, "rb") as f:
            data = pickle.load(f)
    except (OSError, pickle.UnpicklingError, EOFError, AttributeError) as e:
        raise ValueError(f"{path}: unreadable checkpoint ({e})") from None
    if data.get("format") != FORMAT:
        raise ValueError(f"{path}: checkpoint format {data.get('format')} is not {FORMAT}")
    sim = Simulation(data["case"], run_dir, end_time=data["end_time"],
                     output_interval=data["output_interval"], progress=progress,
                     write_snapshots=data["write_snapshots"],
                     checkpoint_interval=data["checkpoint_interval"],
                     checkpoint_wall_interval=data["checkpoint_wall_interval"],
                     keep_checkpoints=data["keep_checkpoints"])
    for k in FIELDS:
        setattr(sim, k, data[k])
    sim.state = sim.case.state
    sim.work.neighbors = data["neighbors"]
    sim.work.builds = data["builds"]
    sim.resumed = True
    return sim
