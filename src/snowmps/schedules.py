"""When an output writer or a callback acts: every step, every N steps, every interval of
simulated time or of wall time (after Oceananigans' schedules). A schedule is asked
``due(sim)`` once per step and told ``advance(sim)`` when its writer has acted; its state
(the next time) travels in the checkpoint with the run."""

from __future__ import annotations

import time

EPS = 1e-12  # s: a time that rounds to the due time is due


class EveryStep:
    def due(self, sim) -> bool:
        return True

    def advance(self, sim) -> None:
        pass


class AtEnd:
    """Never during the run: the writer acts in its ``finish`` (rasters, the final state)."""

    def due(self, sim) -> bool:
        return False

    def advance(self, sim) -> None:
        pass


class IterationInterval:
    """Every ``n`` steps."""

    def __init__(self, n: int):
        if n < 1:
            raise ValueError(f"an iteration interval must be >= 1 step, got {n}")
        self.n = int(n)

    def due(self, sim) -> bool:
        return sim.steps % self.n == 0

    def advance(self, sim) -> None:
        pass


class TimeInterval:
    """Every ``interval`` seconds of simulated time, first at ``interval``. With
    ``catch_up`` (the checkpoints) a step longer than the interval moves the next time past
    the current one; without it (the snapshots) the next time moves by one interval per
    write, as the output series always has."""

    def __init__(self, interval: float, catch_up: bool = False):
        if not interval > 0:
            raise ValueError(f"a time interval must be > 0 s, got {interval}")
        self.interval = float(interval)
        self.next = float(interval)
        self.catch_up = catch_up

    def due(self, sim) -> bool:
        return sim.time >= self.next - EPS

    def advance(self, sim) -> None:
        if self.catch_up:
            while self.next <= sim.time + EPS:
                self.next += self.interval
        else:
            self.next += self.interval


class WallTimeInterval:
    """Every ``seconds`` of wall time since the run (or its resumption) started or this
    schedule last fired."""

    def __init__(self, seconds: float):
        self.seconds = float(seconds)
        self.last = time.perf_counter()

    def restart(self) -> None:
        self.last = time.perf_counter()

    def due(self, sim) -> bool:
        return time.perf_counter() - self.last >= self.seconds

    def advance(self, sim) -> None:
        self.last = time.perf_counter()

    def __getstate__(self):  # wall time means nothing in another process
        return {"seconds": self.seconds}

    def __setstate__(self, state):
        self.seconds = state["seconds"]
        self.last = time.perf_counter()
