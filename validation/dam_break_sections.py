"""The front of the 3D dam break section by section: why `dam-break-3d` judges the mean.

    python validation/dam_break_sections.py [--width-factor 2] [--end-T 1.3] [--spacing L0]
                                            [OPTION=VALUE ...]

Runs the `dam-break-3d` case (its standard l0 = a/30 unless `--spacing`, Courant 0.025, the
tank `width-factor` times a wide) up to T = `end-T` and prints, at each Martin & Moyce time passed, the front of
every section l0 wide across the tank (leading body particle + l0/2, as the validation) and
three summaries of them against the experiment: the leading particle of the whole width, the
median and the mean of the sections. Writes nothing but its output.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from tempfile import TemporaryDirectory

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
from with_options import parse_options  # noqa: E402

from snowmps.cases.tanks import DAM_BREAK_A, dam_break, snap  # noqa: E402
from snowmps.diagnostics import section_fronts  # noqa: E402
from snowmps.simulation import Simulation  # noqa: E402
from snowmps.validate.dam_break import STANDARD, reference_curves  # noqa: E402


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--width-factor", type=float, default=1.0)
    p.add_argument("--end-T", type=float, default=1.3)
    p.add_argument("--spacing", type=float, default=STANDARD[3]["spacing"], help="l0 (m)")
    p.add_argument("options", nargs="*", help="MPSModel options NAME=VALUE")
    args = p.parse_args(argv)
    spacing = args.spacing
    a = snap(DAM_BREAK_A, spacing, "a")
    t_scale = np.sqrt(2 * 9.81 / a)
    options = {"courant": STANDARD[3]["courant"], **parse_options(args.options)}
    case = dam_break(dim=3, spacing=spacing, a=a, width=args.width_factor * a,
                     end_time=args.end_T / t_scale, **options)
    mm_t, mm_z, _, _ = reference_curves()
    pending = [(t, z) for t, z in zip(mm_t, mm_z) if t <= args.end_T]
    across = np.array([0.0, 1.0, 0.0])

    def record(sim, info):
        while pending and sim.time * t_scale >= pending[0][0]:
            t_exp, z_exp = pending.pop(0)
            z = (section_fronts(sim.state, case.flow_direction, across, spacing,
                                case.front_origin, sim.body()) + 0.5 * spacing) / a
            print(f"T = {sim.time * t_scale:.3f} (Martin & Moyce {t_exp}: Z = {z_exp}), "
                  f"{z.size} sections")
            print("  section fronts Z:", " ".join(f"{v:.3f}" for v in z))
            for name, v in (("leading particle", z.max()), ("median", np.median(z)),
                            ("mean", z.mean())):
                print(f"  {name:>16}: Z = {v:.4f} ({v / z_exp - 1:+.2%})")
            sys.stdout.flush()

    with TemporaryDirectory() as tmp:
        Simulation(case, Path(tmp), progress=False, callbacks=[record],
                   output_interval=case.end_time).run()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
