"""Flows periodic along x with analytic steady states, for the rheology validations.

``bingham_poiseuille``
    A plane channel of width 2H between two walls, driven along x by a body force f = rho g_x
    (no vertical gravity). For a Bingham fluid (Eq. 20) the shear stress f |z - z_c| is below
    tau0 in the plug |z - z_c| < z0 = tau0 / f, which moves rigidly; outside it
    u(s) = f/(2 eta) (H^2 - s^2) - tau0/eta (H - s), s = |z - z_c| (Bird, Dai & Yarusso 1983).
``slope_layer``
    A layer of depth h on an infinite plane inclined by theta, periodic along the slope (x),
    no-slip bed, free surface: gravity is tilted, g = |g| (sin theta, 0, -cos theta) in the
    slope's frame. With tau0 = c + p tan(phi) and p = rho g cos(theta) (h - z), the layer
    stays at rest while the shear stress rho g sin(theta) (h - z) stays below tau0 at every
    depth, i.e. for theta < phi when c = 0, and for h < h_c = c / (rho g cos(theta)
    (tan(theta) - tan(phi))) when theta > phi.

Both place particles at (k + 1/2) l0 from the wall faces (geometry.py), so the walls' faces
are the planes of the analytic solutions.
"""

from __future__ import annotations

import numpy as np

from ..geometry import lattice_block, periodic_slab_walls, wall_layout
from ..case import Case
from ..model import MPSModel
from ..physics.rheology import Rheology
from ..state import Kind, ParticleState
from ..walls import geometry, prepare_state
from .tanks import snap

PERIOD_CELLS = 12  # channel length in l0: the neighbour search needs >= 3 cells of r_lap + skin


def _state(fluid, walls):
    pos = np.vstack([fluid] + [w[0] for w in walls])
    kind = np.concatenate([np.full(len(fluid), Kind.MOVING, np.int8)] + [w[1] for w in walls])
    depth = np.concatenate([np.zeros(len(fluid))] + [w[2] for w in walls])
    return ParticleState.from_positions(pos, kind, depth)


def _periodic_box(model_kw, dim, length):
    y_len = length if dim == 3 else 0.0
    model_kw.setdefault("periodic_lo", (0.0, 0.0, 0.0))
    model_kw.setdefault("periodic_length", (length, y_len, 0.0))
    return y_len


def bingham_poiseuille(dim: int = 2, spacing: float = 0.005, half_width: float = 0.05,
                       density: float = 200.0, viscosity: float = 2.0,
                       yield_stress: float = 10.0, plug_fraction: float = 0.5,
                       end_time: float = 1.5, rheology: str = "bingham",
                       **model_options) -> Case:
    """Bingham fluid (eta Pa s, tau0 = ``yield_stress`` Pa, phi = 0) in a channel 2H wide,
    driven so that the plug half-width is ``plug_fraction`` H."""
    h = snap(half_width, spacing, "half_width")
    force = yield_stress / (plug_fraction * h)  # f = rho g_x, N/m^3
    length = PERIOD_CELLS * spacing
    kw = dict(model_options)
    y_len = _periodic_box(kw, dim, length)
    kw.setdefault("rheology", Rheology(rheology, adhesive_force=yield_stress))
    model = MPSModel(dim=dim, spacing=spacing, density=density,
                     kinematic_viscosity=viscosity / density,
                     gravity=(force / density, 0.0, 0.0), **kw)
    inner, layers = wall_layout(model.discretisation)
    fluid = lattice_block([0, 0, 0], [length, y_len or length, 2 * h], spacing, dim)
    bed = periodic_slab_walls(length, y_len, 0.0, spacing, dim, layers, inner, below=True)
    lid = periodic_slab_walls(length, y_len, 2 * h, spacing, dim, layers, inner, below=False)
    return Case(
        name="bingham-poiseuille",
        description=f"{dim}D Bingham channel 2H = {2 * h} m, tau0 = {yield_stress} Pa, "
                    f"eta = {viscosity} Pa s, periodic in x",
        model=model, state=prepare_state(_state(fluid, [bed, lid]), model),
        end_time=end_time, walls=geometry.slabs(0.0, 2 * h, model.re_laplacian),
        output_interval=end_time / 10,
        parameters=dict(half_width=h, body_force=force, yield_stress=yield_stress,
                        viscosity=viscosity, density=density, length=length,
                        plug_half_width=yield_stress / force),
    )


def slope_layer(dim: int = 2, spacing: float = 0.005, depth: float = 0.05,
                slope_deg: float = 30.0, density: float = 200.0, viscosity: float = 2.0,
                adhesive_force: float = 0.0, friction_angle_deg: float = 24.0,
                end_time: float = 1.0, rheology: str | Rheology = "bingham",
                **model_options) -> Case:
    """A snow layer ``depth`` m deep on an infinite slope, periodic along the slope.
    ``rheology``: a law's name (with ``adhesive_force`` and ``friction_angle_deg``) or a
    :class:`Rheology` with its own parameters (as :func:`snowmps.cases.slope.snow_block`)."""
    h = snap(depth, spacing, "depth")
    length = PERIOD_CELLS * spacing
    kw = dict(model_options)
    if isinstance(rheology, Rheology):
        kw["rheology"], rheology = rheology, rheology.name
        adhesive_force = kw["rheology"].adhesive_force  # recorded in the parameters
        friction_angle_deg = kw["rheology"].friction_angle_deg
    y_len = _periodic_box(kw, dim, length)
    kw.setdefault("rheology", Rheology(rheology, adhesive_force=adhesive_force,
                                       friction_angle_deg=friction_angle_deg))
    theta = np.radians(slope_deg)
    g = 9.81
    model = MPSModel(dim=dim, spacing=spacing, density=density,
                     kinematic_viscosity=viscosity / density,
                     gravity=(g * np.sin(theta), 0.0, -g * np.cos(theta)), **kw)
    inner, layers = wall_layout(model.discretisation)
    fluid = lattice_block([0, 0, 0], [length, y_len or length, h], spacing, dim)
    bed = periodic_slab_walls(length, y_len, 0.0, spacing, dim, layers, inner, below=True)
    return Case(
        name="slope-layer",
        description=f"{dim}D layer {h} m deep on a {slope_deg} deg slope, c = {adhesive_force}"
                    f" Pa, phi = {friction_angle_deg} deg, periodic along the slope",
        model=model, state=prepare_state(_state(fluid, [bed]), model),
        end_time=end_time, walls=geometry.slabs(0.0, None, model.re_laplacian),
        output_interval=end_time / 10,
        parameters=dict(depth=h, slope_deg=slope_deg, density=density, viscosity=viscosity,
                        adhesive_force=adhesive_force, friction_angle_deg=friction_angle_deg,
                        length=length),
    )


def covered_slope(dim: int = 2, spacing: float = 0.005, snow_depth: float = 0.05,
                  cover_thickness: float = 0.03, slope_deg: float = 35.0,
                  density: float = 200.0, viscosity: float = 4.0,
                  adhesive_force: float = 0.0, friction_angle_deg: float = 24.0,
                  end_time: float = 1.0, rheology: str = "bingham", erosion_rule: str = "supported",
                  **model_options) -> Case:
    """A snow layer ``snow_depth`` m deep over an erodible cover ``cover_thickness`` m thick on
    an infinite slope (periodic along it), erosion-deposition on (Eq. 23, read as
    ``erosion_rule``: physics/erosion.py). The cover has the snow's strength (c, phi)."""
    from ..physics.erosion import ErosionDeposition

    kw = dict(model_options)
    kw.setdefault("erosion", ErosionDeposition(enabled=True, rule=erosion_rule))
    case = slope_layer(dim=dim, spacing=spacing, depth=snow_depth + cover_thickness,
                       slope_deg=slope_deg, density=density, viscosity=viscosity,
                       adhesive_force=adhesive_force, friction_angle_deg=friction_angle_deg,
                       end_time=end_time, rheology=rheology, **kw)
    cover = snap(cover_thickness, spacing, "cover_thickness")
    s = case.state
    in_cover = (s.kind == Kind.MOVING) & (s.position[:, 2] < cover)
    s.kind[in_cover] = Kind.ERODIBLE
    case.name = "covered-slope"
    case.description = (f"{dim}D snow layer {snow_depth} m over an erodible cover {cover} m on a "
                        f"{slope_deg} deg slope, c = {adhesive_force} Pa, "
                        f"phi = {friction_angle_deg} deg, periodic along the slope")
    case.parameters.update(cover_thickness=cover, snow_depth=case.parameters["depth"] - cover)
    return case
