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
    if state.volumes.shape[0] > 0:  # 0 marks the guards of a dense wall face (Fig. 3)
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


def write_surface(path: Path, triangles: np.ndarray, tags: np.ndarray) -> None:
    """Triangles (n, 3, 3) as a VTK PolyData file (.vtp, ASCII) with each triangle's obstacle
    tag (-1: terrain or container): the walls of a run, drawn beside its particles."""
    n = len(triangles)
    points = triangles.reshape(-1, 3)
    fmt = lambda a: " ".join(f"{v:.9g}" for v in np.ravel(a))  # noqa: E731
    text = ('<?xml version="1.0"?>\n<VTKFile type="PolyData" version="0.1">\n<PolyData>\n'
            f'<Piece NumberOfPoints="{3 * n}" NumberOfPolys="{n}">\n'
            '<Points><DataArray type="Float64" NumberOfComponents="3" format="ascii">'
            f"{fmt(points)}</DataArray></Points>\n"
            '<Polys><DataArray type="Int64" Name="connectivity" format="ascii">'
            f"{fmt(np.arange(3 * n))}</DataArray>\n"
            '<DataArray type="Int64" Name="offsets" format="ascii">'
            f"{fmt(3 * np.arange(1, n + 1))}</DataArray></Polys>\n"
            '<CellData Scalars="tag"><DataArray type="Int32" Name="tag" format="ascii">'
            f"{fmt(tags)}</DataArray></CellData>\n"
            "</Piece>\n</PolyData>\n</VTKFile>\n")
    write_text(path, text)


def read_surface(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Triangles (n, 3, 3) and tags of a file written by :func:`write_surface`."""
    import re

    text = Path(path).read_text()
    arrays = re.findall(r"<DataArray[^>]*>([^<]*)</DataArray>", text)
    points = np.array(arrays[0].split(), float).reshape(-1, 3, 3)
    tags = np.array(arrays[-1].split(), int)
    return points, tags
