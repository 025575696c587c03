"""What an ensemble will cost, for ``snowmps check``: particles and time steps per member.

Particles are exact: each member's case is built (members that differ only in snow, erosion,
time or output settings share a geometry, which is built once). Steps are an estimate from
the adaptive time step (``MPSModel.stable_dt``) along a free fall: the speed grows as g t up
to sqrt(2 g H), H the drop from the highest snow particle to the lowest bed particle. Real
snow is slower (friction), so this is an upper bound on the steps, within a factor of a few.
"""

from __future__ import annotations

import json

import numpy as np

from ..scenario.build import build_case, build_model, summary
from ..scenario.load import ScenarioError
from ..state import Kind
from .expand import Plan

# throughput for the wall-time figure: 0.8-1.4e5 particle-steps/s at 1e5 particles with the
# default r_e,lap = 3.1 l0 (docs/performance.md)
PARTICLE_STEPS_PER_SECOND = 1e5


def _geometry(data: dict) -> str:
    keys = ("dim", "spacing_m", "terrain", "release", "cover", "obstacles",
            "numerics")  # numerics: r_e sets the wall layers
    return json.dumps({k: data.get(k) for k in keys}, sort_keys=True)


def drop_height(case) -> float:
    """From the highest snow particle to the lowest wall particle (m)."""
    s = case.state
    snow = s.position[s.kind == Kind.MOVING]
    fixed = s.position[(s.kind == Kind.INNER_WALL) | (s.kind == Kind.DUMMY_WALL)]
    return float(snow[:, 2].max() - fixed[:, 2].min()) if len(snow) and len(fixed) else 0.0


def estimated_steps(model, end_time: float, drop: float) -> int:
    g = float(np.linalg.norm(model.material.gravity))
    u_max = np.sqrt(2 * g * max(drop, 0.0))
    t = np.linspace(0.0, end_time, 2001)
    rate = np.array([1.0 / model.stable_dt(min(g * ti, u_max)) for ti in t])  # steps per s
    return int(np.ceil(np.sum(0.5 * (rate[1:] + rate[:-1]) * np.diff(t))))


def estimate(plan: Plan) -> list[dict]:
    """Per member: particles, estimated steps, particle-steps and memory (MiB)."""
    built: dict = {}
    rows = []
    for mem in plan.members:
        key = _geometry(mem.scenario_data())
        if key not in built:
            try:
                case = build_case(mem.scenario, None)
            except ScenarioError as e:
                raise ScenarioError(f"{plan.source}: member {mem.index} ({mem.label()}): "
                                    f"{e}") from None
            built[key] = (summary(case), drop_height(case))
        s, drop = built[key]
        # the member's own model and end time: snow and time settings change the steps
        steps = estimated_steps(build_model(mem.scenario), mem.scenario.end_time_s, drop)
        rows.append(dict(member=mem.index, id=mem.id, particles=s["particles"],
                         moving=s["counts"]["moving"], steps=steps,
                         particle_steps=s["particles"] * steps,
                         memory_MiB=s["estimated_memory_MiB"]))
    return rows
