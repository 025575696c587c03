"""The paper's Fig. 9 in 3D: the Bingham-only and the improved model on AvaFrame's parabolic
track, side by side (issue 23, item 2; docs/validation.md, "Fig. 9 in 3D").

    NUMBA_NUM_THREADS=1 python validation/fig9_parabola.py [--out DIR] [--spacing 1.5]
        [--walls surface] [--end-time 150] [--rest-s 5] [--only MODEL]

Saito et al. (2012) ran their two models on the field slope of their case 1 and found that
"the improved model reproduced the final state much better, while the Bingham-only approach
resulted in overwidening of the avalanche area" (Fig. 9). Their slope is not available; the
nearest shipped field case is `field-parabola-paper`: the paper's field parameter set
(320 kg/m^3, c = 100 Pa, phi = 24 deg, eta = 0.01 Pa s, dt <= 0.01 s) and its 0.25 m erodible
cover on AvaFrame's parabolic test track, with its 1.5 m release. This script runs it with
the two models of the paper's switch, as `stopping` does (physics/rheology.py):

* **bingham-only**: `rheology = "bingham"`, erosion off, the cover kept as a static bed of
  erodible particles (the engine's meaning of erosion off: they act as inner-wall particles);
* **bingham-only-bare**: the same without the cover, the snow on the terrain's surface wall
  (the paper's Bingham-only model "does not support particle deposition", and whether its
  run had the cover is not said);
* **improved**: `rheology = "bingham_dilatant"` with erosion-deposition (Eq. 23);
* **improved-coulomb-bed** (not the paper's; a sensitivity, outside the criterion): the
  improved model with `bed_friction = "coulomb"`, the Coulomb bed of docs/rheology.md ("The
  Coulomb bed"), since a single layer of snow has no Coulomb strength at the defaults.

Changed from the shipped scenario, so that a run fits 2 cores (both written into DIR):
`spacing_m` (default 1.5 m, one layer of the release; the paper's 0.5 m needs a bigger
machine), `[numerics] walls` (default "surface": the terrain as a height field, since particle
walls over the whole runout would be 1.7 million particles at 1.5 m), the extent widened to
the whole track down to its flat end and 200 m to either side (x 2880-4490 m, y -4200 to
-3800 m), so that the snow neither leaves it nor meets its edge, and the cover kept where the
shipped scenario has it (x 2950-3400 m, y -4060 to -3940 m). Each run ends when the snow's
kinetic energy has stayed below 0.1 % of its peak for `--rest-s` s, or at `--end-time`.

Measured on the final state (the avalanche's snow: moving particles and deposits, not the
untouched cover) on the DEM's 5 m cells:

* runout: the largest x, and its 99th percentile;
* deposit area: the cells holding at least one particle;
* affected area: the cells the flow passed (peak flow depth > 0, `rasters/*_pft.asc`), and
  the cells where it was at least two particles deep (peak flow depth >= 2 l0^3 / cell^2:
  0.27 m at l0 = 1.5 m), which leaves out single particles sprayed ahead and aside;
* width: the deposit's extent across the track (y, 1st to 99th percentile), each affected
  area's (the same over its cells), and the widest band of the first (cells across one x
  column).
  Snow that runs beyond the extent is removed (ParticleRemoval) and counted in
  `left_extent`; where none is left, the deposit's measures are NaN.

Pass criterion, the paper's statement ("overwidening of the avalanche area") as a number:
both Bingham-only avalanche areas are wider across the track (1st to 99th percentile of y over
the cells the flow passed at least two particles deep) than the improved model's. Writes
DIR/fig9_parabola.csv and DIR/fig9_parabola.png; a run folder that holds a finished run is
read, not run again.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import tomli_w

from snowmps.output.figures import plt, save_figure, write_table
from snowmps.plots.common import read_frame, snapshot_index
from snowmps.scenario import scenario_path
from snowmps.scenario.paths import resolve_path
from snowmps.scenario.terrain import read_dem

# model: (rheology, erosion-deposition, erodible cover, other [snow] keys)
MODELS = {"bingham-only": ("bingham", False, True, {}),
          "bingham-only-bare": ("bingham", False, False, {}),
          "improved": ("bingham_dilatant", True, True, {}),
          # not the paper's: thin snow's friction (issue 22), a sensitivity beside the criterion
          "improved-coulomb-bed": ("bingham_dilatant", True, True, {"bed_friction": "coulomb"})}
EXTENT = [2880.0, 4490.0, -4200.0, -3800.0]
COVER = [[2950.0, -4060.0], [3400.0, -4060.0], [3400.0, -3940.0], [2950.0, -3940.0]]
CELL = 5.0  # m: the DEM's cells


def shipped(name: str) -> Path:
    """A data file of the shipped scenario, found where the scenario's own paths are."""
    return resolve_path(name, scenario_path("field-parabola-paper").parent)


def scenario(model: str, spacing: float, walls: str, end_time: float, out: Path) -> Path:
    data = tomllib.loads(scenario_path("field-parabola-paper").read_text())
    rheology, erosion, cover, extra = MODELS[model]
    data.update(name=f"fig9-{model}", spacing_m=spacing, end_time_s=end_time)
    data["snow"]["rheology"] = rheology
    data["snow"].update(extra)
    data["erosion"]["enabled"] = erosion
    data["numerics"]["walls"] = walls
    data["terrain"]["extent_m"] = EXTENT
    data["terrain"]["path"] = str(shipped(data["terrain"]["path"]))
    data["release"][0]["path"] = str(shipped(data["release"][0]["path"]))
    if cover:
        data["cover"].update(to_x_m=3400.0, coordinates_m=COVER)
    else:
        del data["cover"]
    path = out / f"fig9-{model}.toml"
    path.write_text(tomli_w.dumps(data))
    return path


def run(model: str, args) -> Path:
    folder = args.out / model
    summary = folder / "summary.json"
    if summary.is_file() and json.loads(summary.read_text()).get("status") == "finished":
        return folder
    cmd = [sys.executable, "-m", "snowmps.cli", "run",
           str(scenario(model, args.spacing, args.walls, args.end_time, args.out)),
           "--out", str(folder), "--quiet", "--no-figures", "--stop-at-rest", str(args.rest_s),
           "--output-interval", "5"]
    subprocess.run(cmd, check=True)
    return folder


def final_snow(folder: Path) -> np.ndarray:
    """Positions of the avalanche's snow in the run's last snapshot."""
    _, last = snapshot_index(folder)[-1]
    f = read_frame(last)
    return f["points"][avalanche(f)]


def measure(folder: Path, p: np.ndarray) -> dict:
    """The final state's runout, areas and widths (module docstring); ``p`` the final snow."""
    s = json.loads((folder / "summary.json").read_text())
    cells = {(int(np.floor(x / CELL)), int(np.floor(y / CELL))) for x, y in p[:, :2]}
    pft = read_dem(next((folder / "rasters").glob("*_pft.asc")))
    depth = np.nan_to_num(pft.z)
    passed = depth > 0.0
    deep = depth >= 2.0 * s["model"]["spacing"] ** 3 / pft.cellsize ** 2  # two particles
    band = passed.sum(axis=0).max() * pft.cellsize  # cells across (y) in the widest x column
    y_cells = np.broadcast_to(pft.y[:, None], passed.shape)
    # none left: every particle ran beyond the extent (its runout is past the track's end)
    none = len(p) == 0
    lo, hi = np.percentile(p[:, 1], [1, 99]) if not none else (np.nan, np.nan)
    return dict(stopped=s.get("stopped"), end_s=round(float(s["time_s"]), 2),
                steps=s["steps"], wall_s=round(float(s["wall_seconds"]), 1),
                particles=int(len(p)),
                runout_max_x_m=round(float(p[:, 0].max()), 1) if not none else np.nan,
                runout_p99_x_m=round(float(np.percentile(p[:, 0], 99)), 1) if not none
                else np.nan,
                deposit_area_m2=len(cells) * CELL ** 2,
                affected_area_m2=round(float(passed.sum()) * pft.cellsize ** 2),
                width_p1_p99_m=round(float(hi - lo), 1),
                affected_width_p1_p99_m=_width(y_cells[passed]),
                deep_area_m2=round(float(deep.sum()) * pft.cellsize ** 2),
                deep_width_p1_p99_m=_width(y_cells[deep]),
                widest_affected_band_m=round(float(band), 1),
                entrained_particles=s["mass_balance"]["entrained_particles"],
                # moving particles that left the extent (ParticleRemoval): beyond the runout
                left_extent=s["mass_balance"]["removed_particles"]["moving"])


def _width(y: np.ndarray) -> float:
    """The 1st to 99th percentile range of ``y`` (m); NaN for none."""
    return round(float(np.subtract(*np.percentile(y, [99, 1]))), 1) if len(y) else np.nan


def avalanche(frame: dict) -> np.ndarray:
    """The avalanche's snow: moving particles and the deposits (erodible particles that have
    flowed), not the cover that it never touched."""
    from snowmps.state import Kind
    return (frame["kind"] == Kind.MOVING) | frame["deposit"]


def figure(folders: dict, snow: dict, rows: dict, path: Path) -> None:
    pyplot = plt()
    fig, axes = pyplot.subplots(len(folders), 1, figsize=(10, 3.0 * len(folders)), sharex=True,
                                layout="constrained")
    dem = read_dem(shipped("terrain/avaframe-testCom1DFA/DEM_PF_Topo.asc"))
    for ax, (model, folder) in zip(axes, folders.items()):
        pft = read_dem(next((folder / "rasters").glob("*_pft.asc")))
        ax.contour(dem.x, dem.y, dem.z, levels=np.arange(0, 450, 20), colors="0.75",
                   linewidths=0.5)
        ax.pcolormesh(pft.x, pft.y, np.ma.masked_less_equal(np.nan_to_num(pft.z), 0.0),
                      cmap="Blues", shading="nearest", alpha=0.8)
        p = snow[model]
        ax.plot(p[:, 0], p[:, 1], ".", ms=1.5, color="C3", label="snow at the end")
        r = rows[model]
        ax.set(title=f"{model}: runout {r['runout_max_x_m']:.0f} m, width passed two "
                     f"particles deep {r['deep_width_p1_p99_m']:.0f} m, "
                     f"{r['stopped'] or 'ended'} at {r['end_s']:.0f} s",
               ylabel="y (m)", xlim=EXTENT[:2], ylim=EXTENT[2:], aspect="equal")
        ax.legend(fontsize=7, loc="lower left")
    axes[-1].set_xlabel("x (m)")
    fig.suptitle("Fig. 9 in 3D: peak flow depth (blue) and the final snow (red) on "
                 "AvaFrame's parabolic track", fontsize=10)
    save_figure(fig, path)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("validation/output/fig9-parabola"))
    ap.add_argument("--spacing", type=float, default=1.5)
    ap.add_argument("--walls", choices=("surface", "particles"), default="surface")
    ap.add_argument("--end-time", type=float, default=150.0)
    ap.add_argument("--rest-s", type=float, default=5.0)
    ap.add_argument("--only", choices=tuple(MODELS),
                    help="run this model only and stop (to run the two side by side)")
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    if args.only:
        run(args.only, args)
        return 0
    folders = {m: run(m, args) for m in MODELS}
    snow = {m: final_snow(folder) for m, folder in folders.items()}
    rows = {m: measure(folder, snow[m]) for m, folder in folders.items()}
    header = ["model"] + list(rows["improved"])
    write_table(args.out / "fig9_parabola.csv", header,
                [[m] + list(r.values()) for m, r in rows.items()])
    figure(folders, snow, rows, args.out / "fig9_parabola.png")
    wider = all(rows[m]["deep_width_p1_p99_m"] > rows["improved"]["deep_width_p1_p99_m"]
                for m in MODELS if m.startswith("bingham-only"))
    for m, r in rows.items():
        print(json.dumps({"model": m, **r}))
    print(json.dumps({"criterion": "both bingham-only avalanche areas wider than the improved "
                                   "model's (1-99 % of y over the cells passed two "
                                   "particles deep)",
                      "passed": bool(wider)}))
    return 0 if wider else 1


if __name__ == "__main__":
    sys.exit(main())
