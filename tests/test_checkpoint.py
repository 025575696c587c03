"""Checkpoint and restart: a run killed with SIGKILL and resumed ends bit for bit like the
uninterrupted run, with the same timeseries rows; Ctrl-C writes a checkpoint."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

# 0.5 s of the 2D slope, a snapshot and a checkpoint every 0.05 s (11 snapshots, as the 1 s
# run with the case's 0.1 s had: the random kills have as many points to fall between)
RUN = ["-m", "snowmps.cli", "run", "slope-runout", "--spacing", "0.02", "--end-time", "0.5",
       "--output-interval", "0.05", "--checkpoint-interval", "0.05", "--quiet", "--no-figures",
       "--out"]


def _env():
    return {**os.environ, "NUMBA_NUM_THREADS": "2", "OMP_NUM_THREADS": "1"}


def _rows(path):
    lines = Path(path).read_text().splitlines()
    # everything but the last column (wall seconds)
    return [ln.rsplit(",", 1)[0] for ln in lines]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    """The run without interruption, which every interrupted one must repeat bit for bit."""
    a = tmp_path_factory.mktemp("checkpoint") / "a"
    subprocess.run([sys.executable] + RUN + [str(a)], check=True, env=_env())
    return a


def test_ctrl_c_writes_a_checkpoint_and_says_how_to_resume(tmp_path):
    out = tmp_path / "c"
    p = subprocess.Popen([sys.executable] + RUN + [str(out)], env=_env(),
                         stderr=subprocess.PIPE, text=True)
    t0 = time.time()
    while not (out / "checkpoints").is_dir() and time.time() - t0 < 120:
        time.sleep(0.05)
    p.send_signal(signal.SIGINT)
    err = p.communicate(timeout=120)[1]
    assert p.returncode == 130
    assert "snowmps resume" in err and "Traceback" not in err
    import json

    assert json.loads((out / "summary.json").read_text())["status"] == "interrupted"
    assert len(list((out / "checkpoints").glob("checkpoint_*.pkl"))) >= 1


def test_sigkill_at_random_moments_and_resume_is_bitwise(tmp_path, uninterrupted):
    """Two SIGKILLs at seeded random points of the run (before or after a checkpoint), each
    followed by a resume (or a fresh start when no checkpoint was written yet): the end is the
    uninterrupted run, its final state, timeseries rows and snapshot index. The points are
    snapshot counts, not wall times, so that a busy machine cannot let the run finish first.
    At least one kill and at least one resume from a checkpoint must have happened."""
    import random

    rng = random.Random(7)
    a, b = uninterrupted, tmp_path / "b"
    n_snap = len(list(a.glob("particles_*.vtu")))
    cmd = RUN + [str(b)]
    kills = resumes = 0
    resuming = False  # cmd resumes from a checkpoint
    for _ in range(2):
        target = rng.randint(2, n_snap - 3)
        p = subprocess.Popen([sys.executable] + cmd, env=_env())
        resumes += resuming
        t0 = time.time()
        while (p.poll() is None and time.time() - t0 < 300
               and len(list(b.glob("particles_*.vtu"))) < target):
            time.sleep(0.01)
        time.sleep(rng.uniform(0.0, 0.05))
        if p.poll() is None:
            p.send_signal(signal.SIGKILL)
            kills += 1
        assert p.wait(timeout=120) in (0, -signal.SIGKILL)
        if list((b / "checkpoints").glob("checkpoint_*.pkl")):
            cmd = ["-m", "snowmps.cli", "resume", str(b), "--quiet"]
            resuming = True
    if not (b / "final_state.npz").exists():
        resumes += resuming
        subprocess.run([sys.executable] + cmd, check=True, env=_env())
    assert kills >= 1 and resumes >= 1
    fa, fb = np.load(a / "final_state.npz"), np.load(b / "final_state.npz")
    for k in fa.files:
        assert np.array_equal(fa[k], fb[k]), k
    assert _rows(a / "timeseries.csv") == _rows(b / "timeseries.csv")
    assert (a / "particles.pvd").read_text() == (b / "particles.pvd").read_text()
