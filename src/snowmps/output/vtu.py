"""Particle snapshots as VTU files (one per output time) with a PVD index for ParaView."""

from __future__ import annotations

from pathlib import Path

import meshio
import numpy as np

from ..state import ParticleState
from .atomic import atomic_path, write_text


def write_vtu(path: Path, state: ParticleState) -> None:
    """Write all particles as VTK vertex cells with their fields (SI units)."""
    n = state.size
    cells = [("vertex", np.arange(n, dtype=np.int64).reshape(-1, 1))]
    point_data = {
        "velocity": state.velocity,
        "speed": np.linalg.norm(state.velocity, axis=1),
        "pressure": state.pressure,
        "number_density": state.number_density,
        "kind": state.kind.astype(np.int32),
        "particle_id": state.particle_id,
        "free_surface": state.free_surface.astype(np.int8),
        "shear_rate": state.shear_rate,
        "viscosity": state.viscosity,
        "mobilised": state.mobilised.astype(np.int8),
        "tag": state.tag.astype(np.int32),  # obstacle index, -1 elsewhere
    }
    if state.volumes is not None:  # 0 marks the guards of a dense wall face (Fig. 3)
        point_data["relative_volume"] = state.relative_volume
    mesh = meshio.Mesh(state.position, cells, point_data=point_data)
    with atomic_path(path) as tmp:
        meshio.write(tmp, mesh, file_format="vtu", binary=True, compression=None)


class SnapshotSeries:
    """VTU files ``particles_NNNNN.vtu`` and their index ``particles.pvd`` in one folder."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.entries: list[tuple[float, str]] = []

    def write(self, time: float, state: ParticleState) -> Path:
        name = f"particles_{len(self.entries):05d}.vtu"
        write_vtu(self.folder / name, state)
        self.entries.append((time, name))
        self._write_index()
        return self.folder / name

    def _write_index(self) -> None:
        rows = "\n".join(f'    <DataSet timestep="{t:.9g}" part="0" file="{f}"/>'
                         for t, f in self.entries)
        write_text(self.folder / "particles.pvd",
                   '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n'
                   f"  <Collection>\n{rows}\n  </Collection>\n</VTKFile>\n")
