"""The slow growth of motion in the 2D still-water tank, with changed model options.

    python validation/hydrostatic_growth.py [--end-time 1.5] [OPTION=VALUE ...]

Runs the `hydrostatic-2d` tank (l0 = 1 cm, 0.5 m deep and wide) with the given MPSModel
options and prints, every 0.1 s, the largest rise of any water particle above the initial
surface so far (in l0, the validation's criterion is 0.5), the kinetic energy (J per metre of
width) and the largest speed. It is the tool behind the table of options tried in
docs/validation.md; it has no pass criterion of its own.
"""

from __future__ import annotations

import argparse

import numpy as np

from snowmps.cases.tanks import hydrostatic
from snowmps.diagnostics import kinetic_energy, max_speed
from snowmps.simulation import Simulation, SimulationError
from snowmps.state import Kind
from with_options import parse_options  # validation/ is the script's folder


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("options", nargs="*", help="MPSModel field=value")
    ap.add_argument("--end-time", type=float, default=1.5)
    args = ap.parse_args()
    options = parse_options(args.options)
    l0 = 0.01
    case = hydrostatic(dim=2, spacing=l0, height=0.5, width=0.5, end_time=args.end_time,
                       **options)
    z0 = case.state.position[case.state.kind == Kind.MOVING, 2].max()
    rows = []

    def record(sim, info):
        st = sim.state
        fluid = st.kind == Kind.MOVING
        rows.append((sim.time, (st.position[fluid, 2].max() - z0) / l0,
                     kinetic_energy(st, sim.model.particle_mass),
                     max_speed(st)))

    try:
        Simulation(case, None, progress=False, callbacks=[record]).run()
        status = "finished"
    except SimulationError as e:
        status = f"stopped: {e}"
    r = np.array(rows)
    print(f"options {options or 'defaults'}")
    for t in np.arange(0.1, r[-1, 0] + 1e-9, 0.1):
        k = min(int(np.searchsorted(r[:, 0], t)), len(r) - 1)
        print(f"t {r[k, 0]:5.2f} s  max rise so far {r[:k + 1, 1].max():.3f} l0  "
              f"kinetic energy {r[k, 2]:.3e} J/m  max speed {r[k, 3]:.3e} m/s")
    print(status)


if __name__ == "__main__":
    main()
