"""Water in a box tank: the hydrostatic column and the dam break of Martin & Moyce (1952).

Both are water (rho = 1000 kg/m^3, nu = 1e-6 m^2/s) in a tank whose walls are
:func:`snowmps.geometry.tank_walls` layers, x along the tank, z up, y across (3D only).
"""

from __future__ import annotations

import numpy as np

from ..geometry import lattice_block, tank_walls, wall_layout
from ..case import Case
from ..memory import BYTES_PER_PARTICLE, estimated_need, require_memory
from ..model import MPSModel
from ..state import Kind, ParticleState
from ..walls import geometry, prepare_state

# The engine's water scheme: the corrected gradient with the half-layer surface pressure
# keeps a still tank still and its pressure hydrostatic from the surface of the particle
# volumes (docs/validation.md, "The half-layer surface pressure"; the snow defaults differ)
WATER = dict(density=1000.0, kinematic_viscosity=1.0e-6, pressure_gradient="corrected",
             surface_pressure="half-layer")


# a tank's fluid is at least this many particle layers across and deep: coarser, the size
# snapped to whole layers would differ from the one asked for by up to a quarter
MIN_TANK_LAYERS = 4


def snap(length: float, spacing: float, name: str, minimum: int = 1) -> float:
    """``length`` rounded to a whole number of particle layers (at least ``minimum``).

    Walls sit on the fluid's lattice, so a box whose size is not a multiple of l0 would leave a
    gap or an overlap between fluid and wall; the case uses the snapped size and records it.
    A length that would round to fewer than ``minimum`` layers is an error naming the spacing
    that would do, never a silently larger box.
    """
    n = int(np.floor(length / spacing + 0.5))
    need = max(minimum, 1)
    if n < need:
        raise ValueError(
            f"{name} = {length:g} m is {length / spacing:.2g} particle spacings at spacing = "
            f"{spacing:g} m; it needs at least {need}: use a spacing of at most "
            f"{length / (need - 0.5):.3g} m")
    return n * spacing


# bytes per lattice point that tank_walls allocates while it carves the walls out of their
# bounding box (positions and depth per axis, float64), beside each kept particle's run cost
_BOX_BYTES_PER_POINT = 128


def check_tank_fits(blocks, box_lo, box_hi, spacing: float, dim: int, layers: int,
                    periodic_y: bool = False) -> None:
    """Raise a ValueError naming ``spacing`` when a tank cannot fit in memory.

    Counts are those of the lattice: the particle blocks (their sizes, m per axis) and the
    walls of :func:`snowmps.geometry.tank_walls`, the outer box (open top) less the inner box;
    memory is the count times the measured run cost per particle (scenario/resources.py)
    plus the wall carving's transient box."""

    def count(lo, hi, l0):
        n = [max(float(np.floor((h - lo_) / l0 + 0.5)), 1.0) for lo_, h in zip(lo, hi)]
        if dim == 2:
            n[1] = 1.0
        return float(np.prod(n))

    def need(l0):
        t = layers * l0
        lo = np.asarray(box_lo, float) - t
        hi = np.asarray(box_hi, float) + t
        hi[2] = box_hi[2]
        if periodic_y or dim == 2:
            lo[1], hi[1] = box_lo[1], box_hi[1]
        outer = count(lo, hi, l0)
        particles = (sum(count([0, 0, 0], size, l0) for size in blocks)
                     + outer - count(box_lo, box_hi, l0))
        return particles, particles * BYTES_PER_PARTICLE + outer * _BOX_BYTES_PER_POINT

    require_memory(need, spacing)


def _state(fluid, walls, wall_kind, wall_depth):
    pos = np.vstack([fluid, walls])
    kind = np.concatenate([np.full(len(fluid), Kind.MOVING, np.int8), wall_kind])
    depth = np.concatenate([np.zeros(len(fluid)), wall_depth])
    return ParticleState.from_positions(pos, kind, depth)


def hydrostatic(dim: int = 2, spacing: float = 0.02, height: float = 0.5, width: float = 0.5, freeboard: float = 3.0,
                end_time: float = 2.0, **model_options) -> Case:
    """Still water of depth ``height`` (m) in a tank ``width`` (m) wide (and deep in 3D)."""
    model = MPSModel(dim=dim, spacing=spacing, **{**WATER, **model_options})
    inner, layers = wall_layout(model.discretisation)
    height = snap(height, spacing, "height", MIN_TANK_LAYERS)
    width = snap(width, spacing, "width", MIN_TANK_LAYERS)
    check_tank_fits([[width, width, height]], [0, 0, 0],
                    [width, width, height + freeboard * spacing], spacing, dim, layers)
    fluid = lattice_block([0, 0, 0], [width, width, height], spacing, dim)
    walls, wall_kind, wall_depth = tank_walls([0, 0, 0], [width, width, height + freeboard * spacing],
                                              spacing, dim, layers, inner, with_depth=True)
    return Case(
        name="hydrostatic",
        description=f"{dim}D still water {height} m deep in a {width} m tank",
        model=model, end_time=end_time,
        state=prepare_state(_state(fluid, walls, wall_kind, wall_depth), model),
        output_interval=end_time / 20,
        walls=geometry.tank([0, 0, 0], [width, width, height + freeboard * spacing], dim,
                            margin=model.re_laplacian),
        parameters=dict(height=height, width=width, wall_layers=layers),
    )


DAM_BREAK_A = 0.2  # m: column width a (height 2a); see docs/cases.md
SURGE_COURANT = 0.025  # the dam break's default Courant number (validity.WATER_COURANT)


def dam_break(dim: int = 2, spacing: float = 0.01, a: float = DAM_BREAK_A,
              tank_length_factor: float = 4.0, width: float | None = None,
              end_time: float = 1.0, periodic_span: bool = False, **model_options) -> Case:
    """Water column ``a`` wide and ``2a`` high at the closed end of a tank ``4a`` long.

    This is the geometry of Koshizuka & Oka (1996) and the n^2 = 2 series of Martin & Moyce
    (1952). In 3D the tank is ``width`` wide (default a) with the column across its width.
    With ``periodic_span`` (3D) the tank has no side walls and is periodic across its width:
    a plane dam break whose particle mix (fluid, each wall kind) does not change with the
    width, which is what the scaling benchmark needs (benchmarks/bench_dam_break.py).
    """
    if periodic_span and dim != 3:
        raise ValueError(f"periodic_span needs dim = 3 (a 2D tank has no span), got dim = {dim}")
    a = snap(a, spacing, "a", MIN_TANK_LAYERS)
    width = snap(a if width is None else width, spacing, "width",
                 MIN_TANK_LAYERS if dim == 3 else 1)
    if periodic_span:
        model_options = {"periodic_length": (0.0, width, 0.0), **model_options}
    # the surge's own default step: Courant 0.025, at which dam-break-2d is validated (the
    # engine's 0.2 puts the front 14-18 % ahead of Martin & Moyce at a/20-a/40;
    # docs/validation.md, "Accuracy at the defaults")
    model = MPSModel(dim=dim, spacing=spacing,
                     **{**WATER, "courant": SURGE_COURANT, **model_options})
    inner, layers = wall_layout(model.discretisation)
    length = snap(tank_length_factor * a, spacing, "tank length")
    tank_height = snap(2.5 * a, spacing, "tank height")
    check_tank_fits([[a, width, 2 * a]], [0, 0, 0], [length, width, tank_height], spacing, dim,
                    layers, periodic_span)
    fluid = lattice_block([0, 0, 0], [a, width, 2 * a], spacing, dim)
    walls, wall_kind, wall_depth = tank_walls([0, 0, 0], [length, width, tank_height], spacing,
                                              dim, layers, inner, with_depth=True,
                                              periodic_y=periodic_span)
    return Case(
        name="dam-break",
        description=f"{dim}D dam break, water column {a} m x {2 * a} m in a {length} m tank",
        model=model, end_time=end_time,
        state=prepare_state(_state(fluid, walls, wall_kind, wall_depth), model),
        output_interval=0.02,
        walls=geometry.tank([0, 0, 0], [length, width, tank_height], dim,
                            periodic_y=periodic_span, margin=model.re_laplacian),
        parameters=dict(a=a, tank_length=length, width=width, tank_height=tank_height,
                        wall_layers=layers, periodic_span=periodic_span),
    )


def tilted_tank(dim: int = 2, spacing: float = 0.01, height: float = 0.3, width: float = 0.3,
                angle_deg: float = 30.0, freeboard: float = 3.0, end_time: float = 2.0,
                **model_options) -> Case:
    """Still water in a tank turned by ``angle_deg`` about y against the particle lattice,
    gravity turned with it (so the water is at rest at depth ``height`` over the floor).

    The water fills the lattice points inside the turned tank. Particle walls are the lattice
    points outside it within the wall thickness: a staircase along each face (inner walls
    within ``inner`` l0 of a face, each with its distance to the faces as its depth). Surface
    walls are the tank's turned faces. Tests walls that are not aligned with the lattice
    (validate/tilted_tank.py)."""
    a = np.radians(angle_deg)
    axes = np.array([[np.cos(a), 0.0, -np.sin(a)], [0.0, 1.0, 0.0],
                     [np.sin(a), 0.0, np.cos(a)]])  # rows: the tank's x, y, z in the lattice
    g = 9.81
    model = MPSModel(dim=dim, spacing=spacing, gravity=tuple(-g * axes[2]),
                     **{**WATER, **model_options})
    inner, layers = wall_layout(model.discretisation)
    height = snap(height, spacing, "height", MIN_TANK_LAYERS)
    width = snap(width, spacing, "width", MIN_TANK_LAYERS)
    top = height + freeboard * spacing
    t = layers * spacing
    span = np.array([width, width if dim == 3 else 0.0, top])
    corners = np.array([[u, v, w] for u in (-t, width + t) for v in (-t, span[1] + t)
                        for w in (-t, top)]) @ axes
    lo, hi = corners.min(axis=0), corners.max(axis=0)
    require_memory(estimated_need(volume=np.prod(hi[[0, 2]] - lo[[0, 2]])
                                  * ((hi[1] - lo[1]) if dim == 3 else 1.0), wall_area=0.0,
                                  layers=0, dim=dim), spacing)
    grid = lattice_block(np.floor(lo / spacing) * spacing, np.ceil(hi / spacing) * spacing,
                         spacing, dim)
    local = grid @ axes.T  # the tank's coordinates of each lattice point
    below = np.maximum(-local, 0.0)
    above = np.maximum(local - span, 0.0)
    if dim == 2:
        below[:, 1] = above[:, 1] = 0.0
    above[:, 2] = 0.0  # open top
    outside = np.sqrt((below ** 2).sum(axis=1) + (above ** 2).sum(axis=1))
    in_height = local[:, 2] < top
    fluid = grid[(outside == 0) & (local[:, 2] < height)]
    wall = (outside > 0) & (outside < t) & in_height
    walls, depth = grid[wall], outside[wall]
    kind = np.where(depth < inner * spacing, Kind.INNER_WALL, Kind.DUMMY_WALL).astype(np.int8)
    return Case(
        name="tilted-tank",
        description=f"{dim}D still water {height} m deep in a {width} m tank turned "
                    f"{angle_deg} deg against the lattice",
        model=model, end_time=end_time, output_interval=end_time / 20,
        state=prepare_state(_state(fluid, walls, kind, depth), model),
        walls=geometry.tank_turned(width, span[1], top, axes, dim, model.re_laplacian),
        parameters=dict(height=height, width=width, angle_deg=angle_deg, wall_layers=layers,
                        axes=axes.tolist()),
    )
