"""Command line: ``snowmps run CASE``, ``snowmps validate NAME``, ``snowmps cases``.

A thin layer over the Python API: it parses options, reports errors in one line (exit status
2 for bad input), and never shows a traceback for a user mistake.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from .plots.run import FIGURES
from .usage import UsageError, check_writable, non_negative, positive

VALIDATIONS = ("hydrostatic-2d", "hydrostatic-3d", "dam-break-2d", "dam-break-3d",
               "bingham-poiseuille", "coulomb-slope", "stopping", "erosion-threshold",
               "sliding-block-2d", "sliding-block-3d", "lab-obstacles")


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="snowmps", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)

    r = sub.add_parser("run", help="run a scenario file, a built-in scenario or a built-in case")
    r.add_argument("case", help="scenario file (.toml), built-in scenario or case "
                               "(snowmps cases)")
    r.add_argument("--dim", type=int, choices=(2, 3), default=None,
                   help="dimension (cases: default 2; scenarios: the file's)")
    r.add_argument("--spacing", type=positive("--spacing"), help="particle spacing l0 (m)")
    r.add_argument("--end-time", type=positive("--end-time"), help="simulated time (s)")
    r.add_argument("--output-interval", type=positive("--output-interval"),
                   help="simulated time between VTU snapshots (s)")
    r.add_argument("--out", type=Path, help="output folder (default runs/CASE-DIMd)")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument("--checkpoint-interval", type=positive("--checkpoint-interval"),
                   help="simulated time between checkpoints (s; default 10 output intervals)")
    r.add_argument("--stop-at-rest", type=positive("--stop-at-rest"), metavar="T",
                   help="end the run once the snow's kinetic energy has stayed below 0.1 %% "
                        "of its peak for T s of simulated time (default: the scenario's "
                        "[output] stop_at_rest_s, if any)")
    r.add_argument("--allow-unconverged", action="store_true",
                   help="continue past a pressure or viscous solve that did not converge "
                        "(counted in summary.json) instead of stopping")
    r.add_argument("--no-figures", action="store_true",
                   help="do not write the figures (propagation, snapshots) at the end")

    v = sub.add_parser("validate", help="run a validation case, write figure and table")
    v.add_argument("name", choices=VALIDATIONS)
    v.add_argument("--spacing", type=positive("--spacing"),
                   help="particle spacing l0 (m); default: the standard resolution")
    v.add_argument("--out", type=Path, help="output folder (default validation/output/NAME)")
    v.add_argument("--only", action="append", metavar="SCENARIO",
                   help="lab-obstacles only: run just this scenario (repeatable), then "
                        "check what has finished; the long runs can so be made one at a time")
    v.add_argument("--quiet", action="store_true", help="no progress bar")

    rs = sub.add_parser("resume", help="continue a run from its last checkpoint")
    rs.add_argument("run", type=Path, help="run folder")
    rs.add_argument("--quiet", action="store_true", help="no progress bar")

    sub.add_parser("cases", help="list the built-in scenarios and cases")

    cp = sub.add_parser("compare", help="overlay the propagation curves of several runs")
    cp.add_argument("runs", nargs="+", type=Path, metavar="RUN", help="run folders")
    cp.add_argument("--out", type=Path, default=Path("compare"),
                    help="folder for compare_propagation.png/.csv (default ./compare)")

    rp = sub.add_parser("report", help="write RUN/report.html (summary, numbers, mass "
                                       "balance, forces, figures); on an ensemble folder: "
                                       "members, failures, exceedance maps")
    rp.add_argument("folder", type=Path, help="run folder or ensemble folder")

    c = sub.add_parser("check", help="validate a scenario without running it, print a summary")
    c.add_argument("scenario", help="scenario file (.toml), built-in scenario, or ensemble "
                                    "file (a .toml with an [ensemble] table)")
    c.add_argument("--spacing", type=positive("--spacing"), help="override spacing_m (m)")

    sc = sub.add_parser("schema", help="print the scenario JSON schema")
    sc.add_argument("--markdown", action="store_true",
                    help="the scenario reference as Markdown (docs/scenarios-reference.md)")

    pl = sub.add_parser("plot", help="figures: 'rheology' draws the constitutive law (Fig. 4); "
                                     "a run folder gets its figures in RUN/figures/")
    pl.add_argument("what", help="'rheology' or a run folder")
    pl.add_argument("figures", nargs="*", metavar="FIGURE",
                    help=f"for a run folder: some of {', '.join(FIGURES)} (default: all)")
    pl.add_argument("--times", type=non_negative("--times"), nargs="+", default=None,
                    help="times (s) for the snapshots figure (default 1 2 3 4) and the "
                         "deposit map (default: the end only)")
    pl.add_argument("--viscosity", type=non_negative("--viscosity"), default=0.012,
                    help="plastic viscosity eta (Pa s, default 0.012)")
    pl.add_argument("--adhesive-force", type=non_negative("--adhesive-force"), default=100.0,
                    help="adhesive force c (Pa, default 100)")
    pl.add_argument("--friction-angle", type=non_negative("--friction-angle"), default=24.0,
                    help="inner friction angle phi (degrees, default 24)")
    pl.add_argument("--pressure", type=non_negative("--pressure"), default=0.0,
                    help="pressure p in tau0 = c + p tan(phi) (Pa, default 0)")
    pl.add_argument("--stress-growth", type=positive("--stress-growth"), default=None,
                    help="stress growth coefficient m (s, default: the model's)")
    pl.add_argument("--switching-shear-rate", type=positive("--switching-shear-rate"),
                    default=None, help="switching shear rate (1/s, default: the model's)")
    pl.add_argument("--dilatant-coefficient", type=positive("--dilatant-coefficient"),
                    default=None, help="k (Pa s^2; default: continuous stress at the switch)")
    pl.add_argument("--out", type=Path, default=Path("rheology.png"),
                    help="PNG to write (a CSV of the curves goes beside it)")
    from .ensemble.cli import add_parsers

    add_parsers(sub)  # ensemble, report
    return p


def _resume(args) -> int:
    from .simulation import Simulation

    sim = Simulation.resume(args.run, progress=not args.quiet)
    print(f"resuming {sim} from step {sim.steps}", file=sys.stderr)
    return _finish(sim, args.run, args)


def _scenario_case(name: str, spacing=None, end_time=None, dim=None):
    from .scenario import load_scenario, scenario_path
    from .scenario.build import build_case

    sc = load_scenario(name)
    base = scenario_path(name).parent
    changes = {k: v for k, v in (("spacing_m", spacing), ("end_time_s", end_time), ("dim", dim))
               if v is not None}
    if changes:
        from .scenario.load import parse_scenario

        sc = parse_scenario({**sc.model_dump(mode="json", exclude_none=True), **changes},
                            name)
    return build_case(sc, base)


def _is_case(name: str) -> bool:
    from .cases import CASE_NAMES

    return name in CASE_NAMES


def _run(args) -> int:
    from .cases import build
    from .simulation import Simulation

    if _is_case(args.case):
        options = {}
        if args.spacing is not None:
            options["spacing"] = args.spacing
        if args.end_time is not None:
            options["end_time"] = args.end_time
        dim = args.dim or 2
        case = build(args.case, dim=dim, **options)
        default_out = Path("runs") / f"{args.case}-{dim}d"
    else:
        case = _scenario_case(args.case, args.spacing, args.end_time, args.dim)
        default_out = Path("runs") / case.name
    out = args.out or default_out
    check_writable(out)
    sim = Simulation(case, out, output_interval=args.output_interval, progress=not args.quiet,
                     checkpoint_interval=args.checkpoint_interval,
                     allow_unconverged=args.allow_unconverged, command=args.command_line,
                     stop_at_rest=args.stop_at_rest)
    print(sim, file=sys.stderr)
    from .case import snow_masses
    from .state import Kind

    masses = snow_masses(case, case.state.count(Kind.MOVING), case.state.count(Kind.ERODIBLE))
    for line in mass_warnings(masses, case.model.spacing):
        print(f"snowmps: {line}", file=sys.stderr)
    from .validity import outside_validated

    for line in outside_validated(case):
        print(f"snowmps: outside what was validated: {line}", file=sys.stderr)
    return _finish(sim, out, args)


def _finish(sim, out, args) -> int:
    from .simulation import RunInterrupted, SimulationError

    try:
        summary = sim.run()
    except RunInterrupted as e:
        print(f"snowmps: {e}; checkpoint written. Resume with: snowmps resume {out}",
              file=sys.stderr)
        return 130
    except SimulationError as e:
        print(f"snowmps: run failed: {e}", file=sys.stderr)
        return 3
    figures = ""
    if not getattr(args, "no_figures", False):
        from .output.report import write_report
        from .plots.run import all_figures

        figures = ", figures/" if all_figures(out) else ""
        write_report(out, make_figures=False)
        figures += ", report.html"
    if summary.get("stopped"):
        why = {"at rest": "the snow came to rest",
               "left the domain": "no moving snow left: it left the domain"}
        print(f"{why.get(summary['stopped'], summary['stopped'])}: stopped at t = "
              f"{summary['stopped_at_s']:.4g} s (end time {summary['end_time_s']:g} s)",
              file=sys.stderr)
    print(f"finished {summary['steps']} steps in {summary['wall_seconds']:.1f} s; "
          f"results in {out}/ (particles.pvd, timeseries.csv, summary.json{figures})",
          file=sys.stderr)
    return 0


def _validate(args) -> int:
    from .validate import (bingham_poiseuille, coulomb_slope, dam_break, erosion_threshold,
                           hydrostatic, lab_obstacles, sliding_block, stopping)

    modules = {"hydrostatic": hydrostatic, "dam-break": dam_break,
               "bingham-poiseuille": bingham_poiseuille, "coulomb-slope": coulomb_slope,
               "stopping": stopping, "erosion-threshold": erosion_threshold,
               "sliding-block": sliding_block, "lab-obstacles": lab_obstacles}
    if args.only and args.name != "lab-obstacles":
        print(f"snowmps: --only applies to lab-obstacles, not to {args.name}", file=sys.stderr)
        return 2
    options = dict(only=args.only) if args.only else {}
    if args.name == "lab-obstacles":
        kind, dim = args.name, 3
    elif args.name in modules:
        kind, dim = args.name, 2
    else:
        kind, dim = args.name.rsplit("-", 1)
        dim = int(dim[0])
    out = args.out or Path("validation") / "output" / args.name
    check_writable(out)
    from .simulation import SimulationError

    try:
        result = modules[kind].run(dim, out, spacing=args.spacing, progress=not args.quiet,
                                   **options)
    except SimulationError as e:  # the run itself failed: still one JSON line, and a failure
        print(json.dumps({"name": args.name, "passed": False, "errors": None,
                          "error": f"run failed: {e}"}))
        print(f"snowmps: validation {args.name} failed: the run failed: {e}", file=sys.stderr)
        return 1
    print(result.json_line())
    return 0 if result.passed else 1


def _cases(_args) -> int:
    from .cases import CASE_NAMES, describe
    from .scenario import load_scenario
    from .scenario.load import builtin_names

    print("scenarios (snowmps run NAME, snowmps check NAME):")
    for name in builtin_names():
        print(f"  {name:22s} {load_scenario(name).description}")
    print("cases (snowmps run NAME --dim 2|3):")
    for name in CASE_NAMES:
        print(f"  {name:22s} {describe(name)}")
    from .ensemble.expand import builtin_names as ensemble_names, ensemble_path, load_ensemble

    print("ensembles (snowmps ensemble NAME, snowmps check NAME):")
    for name in ensemble_names():
        spec = load_ensemble(ensemble_path(name))
        print(f"  {name:22s} {spec.description or 'varies ' + spec.base}")
    return 0


def _check(args) -> int:
    import json

    from .ensemble.expand import is_ensemble_file
    from .scenario.build import summary

    if is_ensemble_file(args.scenario):
        from .ensemble.cli import check

        return check(args)

    case = _scenario_case(args.scenario, args.spacing)
    s = summary(case)
    print(f"{args.scenario}: valid. {s['particles']:,} particles "
          f"({', '.join(f'{k} {v:,}' for k, v in s['counts'].items())}), "
          f"domain {s['domain_m']['lo']} .. {s['domain_m']['hi']} m, "
          f"estimated memory {s['estimated_memory_MiB']:,} MiB of "
          f"{s['available_memory_MiB']:,} MiB available")
    for line in mass_warnings(s["masses"], case.model.spacing):
        print(f"{args.scenario}: {line}")
    for line in s["outside_validated"]:
        print(f"{args.scenario}: outside what was validated: {line}")
    print(json.dumps(s))
    return 0


def mass_warnings(masses: dict | None, spacing: float, tolerance: float = 0.1) -> list[str]:
    """A line for the release and for the cover whose particles weigh more than ``tolerance``
    off the scenario's definition (area x thickness x density): a thickness laid in whole
    layers of l0."""
    out = []
    for part in ("release", "cover"):
        defined = masses[f"{part}_defined_kg"] if masses else 0.0
        laid = masses[f"{part}_particles_kg"] if masses else 0.0
        if defined > 0 and abs(laid - defined) > tolerance * defined:
            out.append(f"warning: the {part}'s particles weigh {laid:.4g} kg against "
                       f"{defined:.4g} kg as defined ({laid / defined:.2f} x): its thickness "
                       f"is laid in whole layers of spacing_m = {spacing:g} m; a spacing_m "
                       "that divides the thickness keeps its mass")
    return out


def _schema(args) -> int:
    import json

    from .scenario.schema import Scenario

    if args.markdown:
        from .scenario.reference import markdown

        print(markdown())
    else:
        print(json.dumps(Scenario.model_json_schema(), indent=2))
    return 0


def _plot(args) -> int:
    from .physics.rheology import Rheology
    from .plots.rheology import plot_constitutive_law

    if args.what != "rheology":
        from .plots.run import figure

        run = _run_folder(Path(args.what))
        bad = [f for f in args.figures if f not in FIGURES]
        if bad:
            raise UsageError(f"unknown figure {bad[0]!r}; valid: {', '.join(FIGURES)}")
        wrote = 0
        for name in args.figures or FIGURES:
            options = ({"times": args.times} if name in ("snapshots", "deposit") and args.times
                       else {})
            f = figure(run, name, **options)
            if f is None:
                print(f"{name}: nothing to draw in {run}", file=sys.stderr)
            else:
                wrote += 1
                print(f"wrote {f}", file=sys.stderr)
        return 0 if wrote else 1
    if args.figures:
        raise UsageError("'rheology' takes no figure names")
    defaults = Rheology()
    check_writable(args.out.parent if str(args.out.parent) else Path("."))
    png, csv = plot_constitutive_law(
        args.out, viscosity=args.viscosity, adhesive_force=args.adhesive_force,
        friction_angle_deg=args.friction_angle, pressure=args.pressure,
        stress_growth=args.stress_growth or defaults.stress_growth,
        switching_shear_rate=args.switching_shear_rate or defaults.switching_shear_rate,
        dilatant_coefficient=args.dilatant_coefficient)
    print(f"wrote {png} and {csv}", file=sys.stderr)
    return 0


def _run_folder(run: Path) -> Path:
    if not (run / "timeseries.csv").is_file() or not (run / "summary.json").is_file():
        raise UsageError(f"{run} is not a run folder (no timeseries.csv and summary.json); "
                         "give a folder written by snowmps run")
    return run


def _compare(args) -> int:
    from .plots.compare import compare

    runs = [_run_folder(r) for r in args.runs]
    check_writable(args.out)
    png = compare(runs, args.out)
    print(f"wrote {png} and {png.with_suffix('.csv')}", file=sys.stderr)
    return 0


def _report(args) -> int:
    from .output.report import write_report

    if (args.folder / "ensemble.json").is_file():
        from .ensemble.cli import report_command

        return report_command(args)
    if not (args.folder / "summary.json").is_file():
        raise UsageError(f"{args.folder} is not a run folder (no summary.json) nor an ensemble "
                         "folder (no ensemble.json); give a folder written by snowmps run or "
                         "snowmps ensemble")
    run = _run_folder(args.folder)
    check_writable(run)
    print(f"wrote {write_report(run)}", file=sys.stderr)
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = _parser().parse_args(argv)
    args.command_line = ["snowmps", *argv]
    from .ensemble.cli import calibrate, ensemble

    handlers = {"run": _run, "validate": _validate, "cases": _cases, "plot": _plot,
                "check": _check, "schema": _schema, "resume": _resume, "compare": _compare,
                "report": _report, "ensemble": ensemble, "calibrate": calibrate}
    try:
        return handlers[args.command](args)
    except (UsageError, ValueError) as e:
        print(f"snowmps: error: {e}", file=sys.stderr)
        return 2
    except MemoryError:  # a case without its own estimate (the tanks and scenarios have one)
        spacing = getattr(args, "spacing", None)
        hint = f" at --spacing {spacing:g} m; use a coarser spacing" if spacing else ""
        what = getattr(args, "case", None) or getattr(args, "name", None) or "the case"
        print(f"snowmps: error: not enough memory to build or run {what}{hint}",
              file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("snowmps: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # `snowmps cases | head`: the reader left, nothing is wrong
        sys.stdout = None
        return 0


if __name__ == "__main__":
    sys.exit(main())
