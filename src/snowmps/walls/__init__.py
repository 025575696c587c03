"""Wall models behind one interface (walls/base.py): the particle layers of the paper's
Figs. 2-3 (walls/particles.py) and walls as surfaces (walls/surface.py, walls/geometry.py)."""

from .base import WallModel  # noqa: F401
from .particles import ParticleWalls
from .surface import SurfaceWalls

WALL_MODELS = {"particles": ParticleWalls, "surface": SurfaceWalls}


def make_walls(model, geometry=None) -> WallModel:
    """The wall model of ``model`` (``model.walls``); the surface model needs the case's
    wall geometry."""
    if model.walls.wall_model == "surface":
        return SurfaceWalls(model, geometry)
    return WALL_MODELS[model.walls.wall_model](model)


def prepare_state(state, model):
    """The initial particles as the wall model wants them (particle layers: the Fig. 3 face
    refinement when ``wall_refinement = 2``); every case builder passes its state here."""
    return WALL_MODELS[model.walls.wall_model].prepare_state(state, model)
