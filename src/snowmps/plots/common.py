"""What the run figures share: the snapshot index of a run folder and one snapshot's
points, speeds and snow masks."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from ..state import Kind


def snapshot_index(run: Path) -> list[tuple[float, Path]]:
    """(time, VTU path) of each snapshot of the run, from particles.pvd."""
    pvd = Path(run) / "particles.pvd"
    if not pvd.is_file():
        return []
    return [(float(t), Path(run) / f) for t, f in
            re.findall(r'timestep="([^"]+)"[^>]*file="([^"]+)"', pvd.read_text())]


def read_frame(path: Path) -> dict:
    """Points, kind, speed and obstacle tag of one snapshot, its snow mask (moving or
    erodible) and its deposit mask (erodible particles that have flowed; older snapshots
    without the ``mobilised`` field count every erodible particle)."""
    import meshio

    if _is_empty(path):  # every particle gone (left the domain): meshio cannot read it
        none = np.zeros(0, bool)
        return {"points": np.zeros((0, 3)), "kind": np.zeros(0, np.int8),
                "speed": np.zeros(0), "snow": none, "deposit": none,
                "tag": np.zeros(0, np.int32)}
    m = meshio.read(path)
    kind = m.point_data["kind"]
    erodible = kind == Kind.ERODIBLE
    mobilised = m.point_data.get("mobilised")
    tag = m.point_data.get("tag")  # obstacle index, -1 elsewhere (older snapshots: none)
    return {"points": m.points, "kind": kind, "speed": m.point_data["speed"],
            "snow": (kind == Kind.MOVING) | erodible,
            "deposit": erodible & (mobilised.astype(bool) if mobilised is not None else True),
            "tag": tag if tag is not None else np.full(len(kind), -1, np.int32)}


def _is_empty(path: Path) -> bool:
    """Whether a VTU snapshot holds no points (its header says NumberOfPoints="0")."""
    with open(path, "rb") as f:
        return re.search(rb'NumberOfPoints="0"', f.read(1024)) is not None
