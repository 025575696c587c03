"""A snow block released on an inclined chute (the benchmark of the snow rheology).

The chute is a flat-bottomed channel inclined by ``slope_deg``; the case works in the chute's
frame (x down the slope, z normal to the bed), so gravity is tilted,
g = |g| (sin theta, 0, -cos theta). Walls: bed, side walls and both end walls
(:func:`snowmps.geometry.tank_walls`, open top); with ``periodic_span`` (3D) no side walls,
the chute periodic across its width: a block of infinite width. Snow parameters default to the paper's chute
experiments (Saito et al. 2012): rho = 200 kg/m^3, c = 0 Pa, phi = 24 deg, eta = 0.012 Pa s,
with the Bingham-dilatant law of Eq. 22.
"""

from __future__ import annotations

import numpy as np

from ..geometry import lattice_block, tank_walls, wall_layout
from ..case import Case
from ..memory import estimated_need, require_memory
from ..model import MPSModel
from ..physics.rheology import Rheology
from ..state import Kind, ParticleState
from ..walls import geometry, prepare_state
from .tanks import check_tank_fits, snap

SNOW = dict(density=200.0, viscosity=0.012, adhesive_force=0.0, friction_angle_deg=24.0)


def snow_block(dim: int = 3, spacing: float = 0.01, slope_deg: float = 35.0,
               block_length: float = 0.3, block_height: float = 0.1, width: float = 0.2,
               chute_length: float = 1.5, rheology: str | Rheology = "bingham_dilatant",
               cover_thickness: float = 0.0, end_time: float = 2.0, block_start: float = 0.0,
               periodic_span: bool = False, **model_options) -> Case:
    """Bingham-dilatant snow block sliding down a 35 deg chute (3D or 2D). ``rheology``: a law's
    name (with the paper's snow parameters) or a :class:`Rheology`; ``block_start`` (m): the
    gap between the chute's upper end wall and the block; ``periodic_span`` (3D): no side
    walls, the chute and the block periodic across the ``width``.

    ``cover_thickness`` (m) lays an erodible cover over the whole chute floor; the block
    then rests on it."""
    if periodic_span and dim != 3:
        raise ValueError(f"periodic_span needs dim = 3 (a 2D chute has no span), got dim = {dim}")
    kw = dict(model_options)
    if isinstance(rheology, Rheology):  # a law with its own parameters
        kw["rheology"], rheology = rheology, rheology.name
    kw.setdefault("rheology", Rheology(rheology, adhesive_force=SNOW["adhesive_force"],
                                       friction_angle_deg=SNOW["friction_angle_deg"]))
    w = snap(width, spacing, "width")
    if periodic_span:
        kw["periodic_length"] = (0.0, w, 0.0)
    theta = np.radians(slope_deg)
    g = 9.81
    model = MPSModel(dim=dim, spacing=spacing, density=SNOW["density"],
                     kinematic_viscosity=SNOW["viscosity"] / SNOW["density"],
                     gravity=(g * np.sin(theta), 0.0, -g * np.cos(theta)), **kw)
    inner, layers = wall_layout(model.discretisation)
    lb = snap(block_length, spacing, "block_length")
    hb = snap(block_height, spacing, "block_height")
    length = snap(chute_length, spacing, "chute_length")
    height = snap(2 * block_height, spacing, "chute wall height")
    tc = snap(cover_thickness, spacing, "cover_thickness") if cover_thickness > 0 else 0.0
    x0 = snap(block_start, spacing, "block_start") if block_start > 0 else 0.0
    check_tank_fits([[x0 + lb, w, hb], [length, w, tc]] if tc else [[x0 + lb, w, hb]],
                    [0, 0, 0], [length, w, height], spacing, dim, layers, periodic_span)
    snow = lattice_block([x0, 0, tc], [x0 + lb, w, tc + hb], spacing, dim)
    cover = lattice_block([0, 0, 0], [length, w, tc], spacing, dim) if tc else np.zeros((0, 3))
    walls, kind, depth = tank_walls([0, 0, 0], [length, w, height], spacing, dim, layers, inner,
                                    with_depth=True, periodic_y=periodic_span)
    pos = np.vstack([snow, cover, walls])
    kinds = np.concatenate([np.full(len(snow), Kind.MOVING, np.int8),
                            np.full(len(cover), Kind.ERODIBLE, np.int8), kind])
    state = ParticleState.from_positions(
        pos, kinds, np.concatenate([np.zeros(len(snow) + len(cover)), depth]))
    return Case(
        name="snow-block",
        description=f"{dim}D snow block {lb} x {w} x {hb} m on a {slope_deg} deg chute "
                    f"{length} m long ({rheology})",
        model=model, state=prepare_state(state, model), end_time=end_time,
        output_interval=0.1,
        walls=geometry.tank([0, 0, 0], [length, w, height], dim, periodic_y=periodic_span,
                            margin=model.re_laplacian),
        parameters=dict(slope_deg=slope_deg, block_length=lb, block_height=hb, width=w,
                        chute_length=length, **SNOW, rheology=rheology,
                        cover_thickness=tc, periodic_span=periodic_span),
    )


def slope_runout(spacing: float = 0.01, slope_deg: float = 35.0, slope_length: float = 1.0,
                 runout_length: float = 1.5, block_length: float = 0.2,
                 block_height: float = 0.1, rheology: str = "bingham_dilatant",
                 erosion: bool = True, cover_thickness: float = 0.0,
                 cover_x_range: tuple | None = None, end_time: float = 4.0,
                 erosion_rule: str = "supported", **model_options) -> Case:
    """2D: a snow block released at the top of a slope that ends in a flat runout.

    The bed is a polyline (vertical back wall, slope of ``slope_length`` m along the slope,
    flat runout, vertical end wall) with wall layers normal to it
    (:func:`snowmps.geometry.profile_bed_2d`); gravity is vertical. ``rheology`` and
    ``erosion`` select the paper's two models: "bingham" without erosion-deposition (the
    Bingham-only model) or "bingham_dilatant" with it (the improved model, Figs. 9-10);
    ``erosion_rule`` is Eq. 23's reading (physics/erosion.py).
    ``cover_thickness`` (m, normal to the bed) lays an erodible cover on the slope and the
    runout (only where ``cover_x_range[0] <= x < cover_x_range[1]`` if given; the block
    then starts on top of the cover).
    """
    from ..geometry import profile_bed_2d, profile_cover_2d, rotated_block
    from ..physics.erosion import ErosionDeposition

    kw = dict(model_options)
    kw.setdefault("rheology", Rheology(rheology, adhesive_force=SNOW["adhesive_force"],
                                       friction_angle_deg=SNOW["friction_angle_deg"]))
    kw.setdefault("erosion", ErosionDeposition(enabled=erosion, rule=erosion_rule))
    model = MPSModel(dim=2, spacing=spacing, density=SNOW["density"],
                     kinematic_viscosity=SNOW["viscosity"] / SNOW["density"],
                     gravity=(0.0, 0.0, -9.81), **kw)
    inner, layers = wall_layout(model.discretisation)
    a = np.radians(slope_deg)
    x0, z0 = -slope_length * np.cos(a), slope_length * np.sin(a)
    wall_h = 3 * block_height
    xs = [x0, x0, 0.0, runout_length, runout_length]
    zs = [z0 + wall_h, z0, 0.0, 0.0, wall_h]
    bed_length = float(np.sum(np.hypot(np.diff(xs), np.diff(zs))))
    require_memory(estimated_need(volume=block_length * block_height
                                  + bed_length * max(cover_thickness, 0.0),
                                  wall_area=bed_length, layers=layers, dim=2), spacing)
    walls, kind, depth = profile_bed_2d(xs, zs, spacing, layers, inner)
    cover = np.zeros((0, 3))
    lift = 0.0
    if cover_thickness > 0.0:
        cover = profile_cover_2d(xs[1:-1], zs[1:-1], spacing, cover_thickness, cover_x_range)
        lift = round(cover_thickness / spacing) * spacing
        if cover_x_range is not None and not cover_x_range[0] <= x0 + spacing < cover_x_range[1]:
            lift = 0.0  # the block does not start over the cover
    start = spacing  # one l0 below the back wall's corner
    snow = rotated_block([x0 + start * np.cos(a) + lift * np.sin(a),
                          z0 - start * np.sin(a) + lift * np.cos(a)], block_length,
                         block_height, slope_deg, spacing)
    pos = np.vstack([snow, cover, walls])
    kinds = np.concatenate([np.full(len(snow), Kind.MOVING, np.int8),
                            np.full(len(cover), Kind.ERODIBLE, np.int8), kind])
    state = ParticleState.from_positions(
        pos, kinds, np.concatenate([np.zeros(len(snow) + len(cover)), depth]))
    model_name = "improved" if erosion else "bingham-only"
    return Case(
        name="slope-runout",
        description=f"2D snow block {block_length} x {block_height} m on a {slope_deg} deg "
                    f"slope {slope_length} m long with a {runout_length} m flat runout "
                    f"({rheology}, erosion-deposition {'on' if erosion else 'off'})",
        model=model, state=prepare_state(state, model), end_time=end_time,
        output_interval=0.1,
        flow_direction=np.array([1.0, 0.0, 0.0]), front_origin=float(x0),
        walls=geometry.profile(xs, zs, 2, margin=model.re_laplacian),
        parameters=dict(slope_deg=slope_deg, slope_length=slope_length,
                        runout_length=runout_length, block_length=block_length,
                        block_height=block_height, **SNOW, rheology=rheology,
                        erosion=erosion, model_name=model_name,
                        cover_thickness=float(lift if cover_thickness > 0 else 0.0)),
    )
