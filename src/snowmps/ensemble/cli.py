"""The ensemble commands: ``snowmps ensemble FILE``, ``snowmps report FOLDER`` and the
ensemble branch of ``snowmps check``. Kept out of snowmps/cli.py, which only registers them.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from ..usage import UsageError, check_writable, count, positive


def add_parsers(sub) -> None:
    e = sub.add_parser("ensemble", help="run an ensemble file's members as Dask tasks, then "
                                        "write its table, exceedance maps and figures")
    e.add_argument("file", help="ensemble file (.toml with an [ensemble] table) or built-in "
                                "ensemble (src/snowmps/ensembles)")
    e.add_argument("--out", type=Path, help="output folder (default runs/ensembles/NAME)")
    e.add_argument("--scheduler", help="address of a running Dask scheduler "
                                       "(e.g. tcp://host:8786); default: a local cluster")
    e.add_argument("--workers", type=count("--workers"),
                   help="worker processes of the local cluster (default: one per core, "
                        "at most one per member)")
    e.add_argument("--threads", type=count("--threads"),
                   help="numba threads per member (default: cores // worker processes)")
    e.add_argument("--quiet", action="store_true", help="no progress lines")

    c = sub.add_parser("calibrate", help="fit a scenario's unknown parameters to an observed "
                                         "propagation curve by an ensemble over a grid")
    c.add_argument("scenario", help="scenario file (.toml) or built-in scenario")
    c.add_argument("--observed", type=Path, required=True,
                   help="CSV with the columns time_s and front_m (the propagation distance)")
    c.add_argument("--vary", action="append", required=True, metavar="NAME=LO:HI[:N]",
                   help="a parameter's range and number of values (default 3); NAME a key of "
                        "[snow] (friction_angle_deg) or a dotted scenario path; repeatable")
    c.add_argument("--spacing", type=positive("--spacing"),
                   help="spacing_m of every member (default: the scenario's)")
    c.add_argument("--out", type=Path, help="output folder (default runs/calibrate/NAME)")
    c.add_argument("--workers", type=count("--workers"),
                   help="worker processes of the local cluster (default: one per core)")
    c.add_argument("--threads", type=count("--threads"),
                   help="numba threads per member (default: cores // worker processes)")
    c.add_argument("--quiet", action="store_true", help="no progress lines")


def ensemble(args) -> int:
    from .aggregate import aggregate
    from .expand import expand
    from .report import report
    from .run import run_ensemble

    if args.scheduler and args.workers:
        raise UsageError("--workers sizes the local cluster; with --scheduler the "
                         "cluster's own workers run the members")
    plan = expand(args.file)
    out = args.out or Path("runs") / "ensembles" / plan.spec.name
    check_writable(out)
    try:
        rec = run_ensemble(plan, out, scheduler=args.scheduler, workers=args.workers,
                           threads=args.threads, log=(lambda line: None) if args.quiet
                           else None)
    except ConnectionError as e:
        raise UsageError(str(e)) from None
    aggregate(out)
    print(report(out))
    return 3 if rec["counts"]["failed"] else 0


def calibrate(args) -> int:
    """``snowmps calibrate SCENARIO --observed FRONT.csv --vary NAME=LO:HI[:N] ...``."""
    from .calibrate import calibrate as fit, parse_vary

    axes = [parse_vary(v) for v in args.vary]
    fields = [a.field for a in axes]
    if len(set(fields)) < len(fields):
        raise UsageError(f"--vary: a parameter is given twice ({', '.join(fields)})")
    out = args.out or Path("runs") / "calibrate" / Path(args.scenario).stem
    check_writable(out)
    sets = {} if args.spacing is None else {"spacing_m": args.spacing}
    result = fit(args.scenario, args.observed, axes, out, sets=sets, workers=args.workers,
                 threads=args.threads, log=(lambda line: None) if args.quiet else None)
    best = ", ".join(f"{k} = {v:g} (grid step {result['grid_step'][k]:g})"
                     for k, v in result["best"].items())
    print(f"best fit of {result['fitted']} members: {best}; misfit {result['misfit_m']:.4g} m "
          f"RMS; {out}/calibration.csv, calibration.json, calibration.png", file=sys.stderr)
    print(json.dumps(result))
    return 0


def report_command(args) -> int:
    """``snowmps report FOLDER`` for a folder with an ensemble.json (snowmps/cli.py)."""
    from ..output.atomic import read_json
    from .aggregate import aggregate
    from .report import report, write_html

    folder = args.folder
    rec = read_json(folder / "ensemble.json")
    if "aggregate" not in rec or not (folder / "members.csv").is_file():
        aggregate(folder)  # an interrupted run: aggregate what is there
    print(report(folder))
    print(f"wrote {write_html(folder)}", file=sys.stderr)
    return 0


def check(args) -> int:
    """``snowmps check ENSEMBLE_FILE``: validate every member, print count and cost."""
    from .cost import PARTICLE_STEPS_PER_SECOND, estimate
    from .expand import expand

    if args.spacing is not None:
        raise UsageError("--spacing applies to scenario files; in an ensemble file set "
                         "spacing_m in [ensemble.set] or vary it")
    plan = expand(args.scenario)
    rows = estimate(plan)
    sh = plan.shape
    total = sum(r["particle_steps"] for r in rows)
    print(f"{args.scenario}: valid ensemble {plan.spec.name!r}: {len(rows)} members "
          f"({sh['releases']} release options x {sh['factorial']} factorial x "
          f"{sh['samples']} samples) of base {plan.base_path}")
    for r, m in list(zip(rows, plan.members))[:20]:
        print(f"  member {r['member']:3d} {r['id']}  {r['particles']:>9,} particles  "
              f"~{r['steps']:,} steps  {m.label()}")
    if len(rows) > 20:
        print(f"  ... {len(rows) - 20} more members")
    hours = total / PARTICLE_STEPS_PER_SECOND / 3600
    largest = max(rows, key=lambda r: r["particles"])
    print(f"estimated cost: {total:.3g} particle-steps (steps: an upper bound, free-fall "
          f"speeds), about {hours:.3g} h of member run time at "
          f"{PARTICLE_STEPS_PER_SECOND:.0e} particle-steps/s (divided among the workers); "
          f"largest member {largest['particles']:,} particles, estimated memory "
          f"{largest['memory_MiB']:,} MiB")
    print(json.dumps(dict(name=plan.spec.name, members=len(rows), shape=sh,
                          particle_steps=total, estimated_member_hours=hours, per_member=rows)))
    sys.stdout.flush()
    return 0
