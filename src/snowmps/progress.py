"""A run's settings and its progress record: what a checkpoint saves besides the case and the
neighbour list, so that a resumed run repeats the uninterrupted one bit for bit."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass(frozen=True)
class RunSettings:
    """How a run goes: its end, its output and checkpoint schedules and its blow-up limits
    (docs/robustness.md)."""

    end_time: float  # s
    output_interval: float  # s of simulated time between VTU snapshots
    checkpoint_interval: float  # s of simulated time between checkpoints
    checkpoint_wall_interval: float = 600.0  # s of wall time between checkpoints
    keep_checkpoints: int = 3
    write_snapshots: bool = True
    # a pressure or viscous solve that does not converge stops the run unless allowed
    allow_unconverged: bool = False
    # no particle may move more than this many l0 in a step
    max_step_fraction: float = 1.0
    # kinetic energy minus gravity's work may grow by at most this share of the energy scale
    energy_growth_fraction: float = 0.25
    # end the run once the kinetic energy stayed below rest_fraction x its peak this long (s)
    stop_at_rest: float | None = None
    rest_fraction: float = 1e-3


@dataclass
class RunProgress:
    """The clock and everything the run accumulates from step to step."""

    time: float = 0.0  # s
    steps: int = 0
    initial_moving: int = 0
    initial_erodible: int = 0
    deposited_total: int = 0  # moving -> erodible transitions (Eq. 23)
    eroded_total: int = 0
    removed_total: dict = field(default_factory=lambda: {"moving": 0})
    removed_step: int = 0
    unconverged_solves: int = 0
    stage_seconds: dict = field(default_factory=dict)
    # energy ledger (checks.EnergyCheck): the work gravity did on the moving snow, the peak
    # kinetic energy, and the smallest E_k - W_g so far
    gravity_work: float = 0.0
    peak_kinetic: float = 0.0
    excess: float = 0.0
    excess_min: float = 0.0
    max_front: float = float("nan")  # runout: the largest propagation distance, m
    peak_speed: float = 0.0  # m/s
    obstacle_peaks: dict = field(default_factory=dict)  # name -> peak force and pressure
    snapshot_entries: list = field(default_factory=list)  # (time, file) of particles.pvd
    # the box the moving particles must stay in ((lo, hi), m), None: no walls
    domain: tuple | None = None
    peaks: object = None  # output/rasters.PeakFields: the running peak-value rasters
    schedules: dict = field(default_factory=dict)  # writer name -> its schedule
    at_rest_since: float | None = None  # s: when the kinetic energy last fell below the bar
    stopped: str | None = None  # why the run ended before end_time ("at rest")
