"""Soak test of checkpoint/restart (issue 7; not in CI): run a small case N times, kill each
run with SIGKILL at a random moment (several times per run), resume it each time, and count
how many end identical to the uninterrupted reference (final_state.npz bit for bit, the
timeseries rows without the wall-clock column, particles.pvd). A kill before the first
checkpoint leaves nothing to resume: the run is then started again, as a user would.

    python validation/soak_resume.py [--runs 50] [--kills 2] [--seed 1] [--out DIR]

Writes DIR/soak.csv (one row per run: kills, resumes, restarts, identical) and prints a
JSON line; exits 1 unless every run ended identical (the goal).
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

CASE = ["slope-runout", "--spacing", "0.02", "--end-time", "1.5", "--checkpoint-interval",
        "0.1", "--quiet", "--no-figures"]
ENV = {**os.environ, "NUMBA_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}


def _cli(*args) -> list[str]:
    return [sys.executable, "-m", "snowmps.cli", *args]


def _rows(path: Path) -> list[str]:
    return [ln.rsplit(",", 1)[0] for ln in path.read_text().splitlines()]


def identical(a: Path, b: Path) -> bool:
    fa, fb = np.load(a / "final_state.npz"), np.load(b / "final_state.npz")
    same = all(np.array_equal(fa[k], fb[k]) for k in fa.files) and fa.files == fb.files
    return (same and _rows(a / "timeseries.csv") == _rows(b / "timeseries.csv")
            and (a / "particles.pvd").read_text() == (b / "particles.pvd").read_text())


def one_run(out: Path, kills: int, duration: float, rng: random.Random) -> dict:
    """Run into ``out`` with ``kills`` SIGKILLs at random moments; finish it; count."""
    n = dict(kills=0, resumes=0, restarts=0)
    cmd = _cli("run", *CASE, "--out", str(out))
    for _ in range(kills):
        p = subprocess.Popen(cmd, env=ENV, stderr=subprocess.DEVNULL)
        time.sleep(rng.uniform(0.05, 1.0) * duration)
        if p.poll() is None:
            p.send_signal(signal.SIGKILL)
            n["kills"] += 1
        p.wait()
        if (out / "final_state.npz").exists():
            return n
        if list((out / "checkpoints").glob("checkpoint_*.pkl")):
            cmd = _cli("resume", str(out), "--quiet")
            n["resumes"] += 1
        else:
            cmd = _cli("run", *CASE, "--out", str(out))
            n["restarts"] += 1
    subprocess.run(cmd, env=ENV, check=True, stderr=subprocess.DEVNULL)
    return n


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=50)
    ap.add_argument("--kills", type=int, default=2, help="SIGKILLs per run")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--out", type=Path, default=Path("validation/output/soak-resume"))
    args = ap.parse_args()
    rng = random.Random(args.seed)
    if args.out.exists():
        shutil.rmtree(args.out)
    args.out.mkdir(parents=True)
    ref = args.out / "reference"
    t0 = time.perf_counter()
    subprocess.run(_cli("run", *CASE, "--out", str(ref)), env=ENV, check=True)
    duration = time.perf_counter() - t0
    rows = []
    for k in range(args.runs):
        run = args.out / f"run{k:03d}"
        n = one_run(run, args.kills, duration, rng)
        rows.append(dict(run=k, **n, identical=identical(ref, run)))
        print(f"run {k}: {rows[-1]}", file=sys.stderr)
        shutil.rmtree(run)
    with open(args.out / "soak.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    same = sum(r["identical"] for r in rows)
    print(json.dumps(dict(runs=len(rows), identical=same,
                          kills=sum(r["kills"] for r in rows),
                          resumes=sum(r["resumes"] for r in rows),
                          restarts=sum(r["restarts"] for r in rows),
                          reference_seconds=round(duration, 1), passed=same == len(rows))))
    return 0 if same == len(rows) else 1


if __name__ == "__main__":
    sys.exit(main())
