"""Eq. 23 as printed against the default reading, on the cases where erosion-deposition acts
(issue 23; docs/erosion.md, "Eq. 23 as printed").

    NUMBA_NUM_THREADS=2 python validation/erosion_rule.py [--out DIR] [--only NAME ...]
        [--lab-spacing 0.02] [--lab-end-time 2]

For each rule (`[erosion] rule = "supported"`, the default, and `"paper"`):

* `stopping` (the improved model only; the Bingham-only run has no erosion-deposition):
  front, deposited particles, kinetic energy at the end against its peak, and whether
  `snowmps validate stopping`'s criteria hold;
* `erosion-threshold`: eroded cover particles at rest, under the avalanche and along the
  h / h_c series, and whether its criteria hold;
* the lab chute (`lab-slope-only` at the README's quick-start settings by default): the front
  and the median of the snow along x at the end, moving and deposited particles, particles
  eroded, and the transitions counted over the run.

Prints one JSON line per run and writes DIR/erosion_rule.csv.
"""

from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path

import numpy as np

from snowmps.validate import erosion_threshold, stopping

RULES = ("supported", "paper")


def _stopping(rule, out):
    r = stopping._run("improved", out, stopping.STANDARD["spacing"],
                      stopping.STANDARD["end_time"], False, erosion_rule=rule)
    t, front = r["t"], r["front"]
    final = stopping._front_speed(t, front, t[-1] - 1.0, t[-1])
    a = np.searchsorted(t, t[-1] - 1.0)
    change = abs(r["erodible"][-1] - r["erodible"][a]) / max(r["erodible"][-1], 1)
    ke = float(r["ke"][-1] / max(r["ke"].max(), 1e-300))
    mb = r["summary"]["mass_balance"]
    peak = float(np.max(np.diff(front) / np.maximum(np.diff(t), 1e-12)))
    passed = final <= 0.01 * peak and ke <= 0.01 and change <= 0.01
    return dict(front_m=round(float(front[-1]), 4), kinetic_energy_ratio=f"{ke:.3g}",
                erodible_final=int(r["erodible"][-1]), moving_final=int(r["moving"][-1]),
                erodible_change_last_1s=round(float(change), 4),
                deposition_events=mb["deposited_particles"],
                erosion_events=mb["entrained_particles"], criteria_hold=bool(passed))


def _threshold(rule, out):
    res = erosion_threshold.run(2, out, progress=False, erosion_rule=rule)
    e = res.errors
    return dict(static_eroded=e["static_eroded"], avalanche_eroded=e["avalanche_eroded"],
                series=[e[f"eroded_h_{r:g}hc"] for r in erosion_threshold.DEPTH_RATIOS],
                criteria_hold=bool(res.passed))


def _lab(rule, out, spacing, end_time):
    from snowmps.scenario import load_scenario, scenario_path
    from snowmps.scenario.build import build_case
    from snowmps.scenario.load import parse_scenario
    from snowmps.simulation import Simulation
    from snowmps.state import Kind

    name = "lab-slope-only"
    data = load_scenario(name).model_dump(mode="json", exclude_none=True)
    data.update(spacing_m=spacing, end_time_s=end_time)
    data["erosion"] = {**data.get("erosion", {}), "rule": rule}
    data.get("output", {}).pop("stop_at_rest_s", None)  # the same end for both rules
    case = build_case(parse_scenario(data, name), scenario_path(name).parent)
    snow0 = case.state.count(Kind.MOVING) + case.state.count(Kind.ERODIBLE)
    sim = Simulation(case, out, progress=False, output_interval=end_time / 4)
    s = sim.run()
    st = sim.state
    moving = st.kind == Kind.MOVING
    snow = moving | (st.kind == Kind.ERODIBLE)
    mb = s["mass_balance"]
    return dict(snow_particles=int(snow0), front_x_m=round(float(st.position[snow, 0].max()), 3),
                median_x_m=round(float(np.median(st.position[snow, 0])), 3),
                moving_final=int(moving.sum()), erodible_final=int((st.kind == Kind.ERODIBLE).sum()),
                deposition_events=mb["deposited_particles"],
                erosion_events=mb["entrained_particles"],
                median_speed_m_s=round(float(np.median(np.linalg.norm(st.velocity[moving], axis=1)))
                                       if moving.any() else 0.0, 3))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("validation/output/erosion-rule"))
    ap.add_argument("--only", nargs="+", choices=("stopping", "erosion-threshold", "lab"))
    ap.add_argument("--lab-spacing", type=float, default=0.02)
    ap.add_argument("--lab-end-time", type=float, default=2.0)
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    jobs = {"stopping": lambda rule, out: _stopping(rule, out),
            "erosion-threshold": lambda rule, out: _threshold(rule, out),
            "lab": lambda rule, out: _lab(rule, out, args.lab_spacing, args.lab_end_time)}
    rows = []
    for name, job in jobs.items():
        if args.only and name not in args.only:
            continue
        for rule in RULES:
            t0 = time.perf_counter()
            result = job(rule, args.out / f"{name}-{rule}")
            row = dict(case=name, rule=rule, seconds=round(time.perf_counter() - t0),
                       result=json.dumps(result))
            rows.append(row)
            print(json.dumps(dict(case=name, rule=rule, seconds=row["seconds"], **result)),
                  flush=True)
    with open(args.out / "erosion_rule.csv", "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=["case", "rule", "seconds", "result"])
        w.writeheader()
        w.writerows(rows)


if __name__ == "__main__":
    main()
