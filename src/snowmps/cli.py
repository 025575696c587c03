"""Command line: ``snowmps run CASE``, ``snowmps validate NAME``, ``snowmps cases``.

A thin layer over the Python API: it parses options, reports errors in one line (exit status
2 for bad input), and never shows a traceback for a user mistake.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

VALIDATIONS = ("hydrostatic-2d", "hydrostatic-3d", "dam-break-2d", "dam-break-3d",
               "bingham-poiseuille", "coulomb-slope", "stopping", "erosion-threshold")


class UsageError(Exception):
    pass


def _positive(name):
    def parse(text):
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if not value > 0:
            raise argparse.ArgumentTypeError(f"{name} must be > 0, got {text}")
        return value
    return parse


def _non_negative(name):
    def parse(text):
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{name} must be a number, got {text!r}") from None
        if not value >= 0:
            raise argparse.ArgumentTypeError(f"{name} must be >= 0, got {text}")
        return value
    return parse


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="snowmps", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)

    from .cases import CASE_NAMES

    r = sub.add_parser("run", help="run a built-in case into an output folder")
    r.add_argument("case", choices=CASE_NAMES, help="built-in case")
    r.add_argument("--dim", type=int, choices=(2, 3), default=2, help="dimension (default 2)")
    r.add_argument("--spacing", type=_positive("--spacing"), help="particle spacing l0 (m)")
    r.add_argument("--end-time", type=_positive("--end-time"), help="simulated time (s)")
    r.add_argument("--output-interval", type=_positive("--output-interval"),
                   help="simulated time between VTU snapshots (s)")
    r.add_argument("--out", type=Path, help="output folder (default runs/CASE-DIMd)")
    r.add_argument("--quiet", action="store_true", help="no progress bar")

    v = sub.add_parser("validate", help="run a validation case, write figure and table")
    v.add_argument("name", choices=VALIDATIONS)
    v.add_argument("--spacing", type=_positive("--spacing"),
                   help="particle spacing l0 (m); default: the standard resolution")
    v.add_argument("--out", type=Path, help="output folder (default validation/output/NAME)")
    v.add_argument("--quiet", action="store_true", help="no progress bar")

    sub.add_parser("cases", help="list the built-in cases")

    pl = sub.add_parser("plot", help="figures: 'rheology' draws the constitutive law (Fig. 4)")
    pl.add_argument("what", choices=("rheology",))
    pl.add_argument("--viscosity", type=_non_negative("--viscosity"), default=0.012,
                    help="plastic viscosity eta (Pa s, default 0.012)")
    pl.add_argument("--adhesive-force", type=_non_negative("--adhesive-force"), default=100.0,
                    help="adhesive force c (Pa, default 100)")
    pl.add_argument("--friction-angle", type=_non_negative("--friction-angle"), default=24.0,
                    help="inner friction angle phi (degrees, default 24)")
    pl.add_argument("--pressure", type=_non_negative("--pressure"), default=0.0,
                    help="pressure p in tau0 = c + p tan(phi) (Pa, default 0)")
    pl.add_argument("--stress-growth", type=_positive("--stress-growth"), default=None,
                    help="stress growth coefficient m (s, default: the model's)")
    pl.add_argument("--switching-shear-rate", type=_positive("--switching-shear-rate"),
                    default=None, help="switching shear rate (1/s, default: the model's)")
    pl.add_argument("--dilatant-coefficient", type=_positive("--dilatant-coefficient"),
                    default=None, help="k (Pa s^2; default: continuous stress at the switch)")
    pl.add_argument("--out", type=Path, default=Path("rheology.png"),
                    help="PNG to write (a CSV of the curves goes beside it)")
    return p


def _run(args) -> int:
    from .cases import build
    from .simulation import Simulation

    options = {}
    if args.spacing is not None:
        options["spacing"] = args.spacing
    if args.end_time is not None:
        options["end_time"] = args.end_time
    case = build(args.case, dim=args.dim, **options)
    out = args.out or Path("runs") / f"{args.case}-{args.dim}d"
    _check_writable(out)
    sim = Simulation(case, out, output_interval=args.output_interval, progress=not args.quiet)
    print(sim, file=sys.stderr)
    summary = sim.run()
    print(f"finished {summary['steps']} steps in {summary['wall_seconds']:.1f} s; "
          f"results in {out}/ (particles.pvd, timeseries.csv, summary.json)", file=sys.stderr)
    return 0


def _validate(args) -> int:
    from .validate import (bingham_poiseuille, coulomb_slope, dam_break, erosion_threshold,
                           hydrostatic, stopping)

    modules = {"hydrostatic": hydrostatic, "dam-break": dam_break,
               "bingham-poiseuille": bingham_poiseuille, "coulomb-slope": coulomb_slope,
               "stopping": stopping, "erosion-threshold": erosion_threshold}
    if args.name in modules:
        kind, dim = args.name, 2
    else:
        kind, dim = args.name.rsplit("-", 1)
        dim = int(dim[0])
    out = args.out or Path("validation") / "output" / args.name
    _check_writable(out)
    result = modules[kind].run(dim, out, spacing=args.spacing, progress=not args.quiet)
    print(result.json_line())
    return 0 if result.passed else 1


def _cases(_args) -> int:
    from .cases import CASE_NAMES, describe

    for name in CASE_NAMES:
        print(f"{name:14s} {describe(name)}")
    return 0


def _plot(args) -> int:
    from .physics.rheology import Rheology
    from .plots.rheology import plot_constitutive_law

    defaults = Rheology()
    _check_writable(args.out.parent if str(args.out.parent) else Path("."))
    png, csv = plot_constitutive_law(
        args.out, viscosity=args.viscosity, adhesive_force=args.adhesive_force,
        friction_angle_deg=args.friction_angle, pressure=args.pressure,
        stress_growth=args.stress_growth or defaults.stress_growth,
        switching_shear_rate=args.switching_shear_rate or defaults.switching_shear_rate,
        dilatant_coefficient=args.dilatant_coefficient)
    print(f"wrote {png} and {csv}", file=sys.stderr)
    return 0


def _check_writable(folder: Path) -> None:
    try:
        folder.mkdir(parents=True, exist_ok=True)
        probe = folder / ".snowmps-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as e:
        raise UsageError(f"output folder {folder} is not writable: {e.strerror}") from None


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    handlers = {"run": _run, "validate": _validate, "cases": _cases, "plot": _plot}
    try:
        return handlers[args.command](args)
    except (UsageError, ValueError) as e:
        print(f"snowmps: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("snowmps: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
