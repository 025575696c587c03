"""The scenario schema (pydantic): every field with its unit in its name and a valid range.

Unknown or misspelled keys are errors (``extra="forbid"``). Lengths are metres, angles
degrees, times seconds. ``snowmps schema`` prints the JSON schema; docs/scenarios.md is
generated from it (``snowmps schema --markdown``).
"""

from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, create_model, model_validator

from ..params import declarations, scenario_key
from ..physics.erosion import ErosionDeposition
from ..physics.rheology import Rheology
from ..settings import (Discretisation, Performance, PressureScheme, Solvers, TimeStepping,
                        ViscousScheme, WallSettings)


class Strict(BaseModel):
    # strict: no silent conversions (true -> 1.0, "0.1" -> 0.1); integers count as floats
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True)


def _declared(group, defaults: dict | None = None, skip=()) -> dict:
    """Pydantic fields from a group's parameter declarations (snowmps/params.py): each under
    its scenario key, with the declared range or choices and documentation, and the
    scenario's own default where ``defaults`` (by parameter name) gives one."""
    fields = {}
    for name, (p, default) in declarations(group).items():
        if name in skip:
            continue
        default = (defaults or {}).get(name, default)
        info = {"description": p.doc + (f" ({p.unit})" if p.unit and p.unit not in p.doc
                                        else "")}
        if p.choices is not None:
            annotation = Literal[p.choices]
        else:
            annotation = int if p.integer else float
            if p.lo is not None:
                info["gt" if p.lo_open else "ge"] = p.lo
            if p.hi is not None:
                info["lt" if p.hi_open else "le"] = p.hi
            if p.lo is None or p.hi is None:
                info["allow_inf_nan"] = False
        if p.optional:
            annotation = annotation | None
        fields[scenario_key(name, p)] = (annotation, Field(default, **info))
    return fields


# the paper's chute snow (Saito et al. 2012, artificial slope): the scenario defaults
SNOW_DEFAULTS = {"name": "bingham_dilatant", "friction_angle_deg": 24.0}

Snow = create_model(
    "Snow", __base__=Strict,
    __doc__="The snow and its constitutive law (Saito et al. 2012, Eqs. 20-22; "
            "docs/rheology.md).",
    density_kg_m3=(float, Field(200.0, gt=0, le=1000, description="snow density")),
    plastic_viscosity_pa_s=(float, Field(0.012, ge=0, le=1e6, description="plastic (or "
                                         "Newtonian) viscosity eta")),
    **_declared(Rheology, SNOW_DEFAULTS))

Erosion = create_model(
    "Erosion", __base__=Strict, __doc__="Erosion-deposition (Eq. 23; docs/erosion.md).",
    **_declared(ErosionDeposition, {"enabled": True}))

Numerics = create_model(
    "Numerics", __base__=Strict,
    __doc__="Numerical scheme, time step, solvers and walls (docs/numerics.md); each key is "
            "one option of the model's settings groups (snowmps/settings.py).",
    **_declared(PressureScheme), **_declared(ViscousScheme), **_declared(TimeStepping),
    **_declared(Solvers), **_declared(Performance), **_declared(WallSettings),
    **_declared(Discretisation))


class Chute(Strict):
    """A straight inclined chute with a flat runout, side walls, a back wall at the top and an
    end wall at the end of the runout. x runs down the chute (horizontal), y across, z up;
    the top of the slope is at x = 0."""

    type: Literal["chute"]
    slope_deg: float = Field(40.0, gt=0, lt=90, description="inclination of the slope")
    slope_length_m: float = Field(5.4, gt=0, le=100, description="length along the slope")
    runout_length_m: float = Field(1.0, ge=0, le=100, description="flat runout length")
    width_m: float = Field(0.3, gt=0, le=20, description="clear width between side walls")
    side_wall_height_m: float = Field(0.2, gt=0, le=10, description="side and end wall "
                                      "height above the bed")


class DemTerrain(Strict):
    """Terrain from a DEM (ESRI ASCII grid or GeoTIFF, projected coordinates in metres).
    Walls are generated only inside ``extent_m``, where the snow can reach; gravity is -z."""

    type: Literal["dem"]
    path: str = Field(min_length=1, description="DEM file, relative to the scenario file's "
                      "folder, else to the package's data or $SNOWMPS_DATA")
    extent_m: list[float] = Field(min_length=4, max_length=4, description="xmin, xmax, ymin, "
                                  "ymax of the region with walls")

    @model_validator(mode="after")
    def _ordered(self):
        xmin, xmax, ymin, ymax = self.extent_m
        if not (xmax > xmin and ymax > ymin):
            raise ValueError("extent_m must be xmin < xmax, ymin < ymax")
        return self


class Tank(Strict):
    """A closed box tank open at the top (the water cases: hydrostatic column, dam break):
    x along the tank from its back wall at x = 0, y across (3D), z up from the floor."""

    type: Literal["tank"]
    length_m: float = Field(gt=0, le=100, description="inner length along x")
    width_m: float = Field(1.0, gt=0, le=100, description="inner width along y (3D)")
    height_m: float = Field(gt=0, le=100, description="wall height above the floor")


Terrain = Annotated[Union[Chute, DemTerrain, Tank], Field(discriminator="type")]


# a release's answer to a thickness under one particle layer (scenario/layering.py)
BelowOneLayer = Literal["refuse", "one-layer"]
BELOW_ONE_LAYER = Field(
    "refuse", description="a release thinner than one particle layer (by more than 10 %): "
    "\"refuse\" (an error naming the spacing that lays it) or \"one-layer\" (one layer, "
    "heavier than the release; scenario/layering.py)")


class BoxRelease(Strict):
    """A block of snow lying on the slope: its extent along the slope, across it (centred) and
    its thickness normal to the slope."""

    type: Literal["box"]
    distance_from_top_m: float = Field(0.0, ge=0, description="along the slope, from the "
                                       "back wall to the block's upper end")
    length_m: float = Field(gt=0, le=100, description="along the slope")
    width_m: float | None = Field(None, gt=0, description="across; omitted: the chute width")
    thickness_m: float = Field(gt=0, le=20, description="normal to the slope")
    below_one_layer: BelowOneLayer = BELOW_ONE_LAYER


def _check_polygon(coordinates) -> None:
    """coordinates_m of a polygon: None (not given) or at least three [x, y] pairs."""
    if coordinates is not None and (len(coordinates) < 3 or any(len(c) != 2
                                                                 for c in coordinates)):
        raise ValueError("coordinates_m must be at least 3 [x, y] pairs")


class PolygonRelease(Strict):
    """A release area on DEM terrain: a polygon (shapefile, GeoJSON, or coordinates) filled
    with snow ``thickness_m`` thick normal to the slope (the AvaFrame convention)."""

    type: Literal["polygon"]
    path: str | None = Field(None, description="shapefile (.shp) or GeoJSON with polygons")
    coordinates_m: list[list[float]] | None = Field(None, description="[[x, y], ...] instead "
                                                    "of a file")
    thickness_m: float | None = Field(None, gt=0, le=50, description="normal to the slope; "
                                      "omitted: the file's 'thickness' attribute")
    below_one_layer: BelowOneLayer = BELOW_ONE_LAYER

    @model_validator(mode="after")
    def _one_source(self):
        if (self.path is None) == (self.coordinates_m is None):
            raise ValueError("give exactly one of path and coordinates_m")
        _check_polygon(self.coordinates_m)
        return self


class _Corners(Strict):
    """Two opposite corners of an axis-aligned box, lo_m below hi_m on every axis."""

    lo_m: list[float] = Field(min_length=3, max_length=3, description="x, y, z")
    hi_m: list[float] = Field(min_length=3, max_length=3, description="x, y, z")

    @model_validator(mode="after")
    def _ordered(self):
        if not all(h > lo for lo, h in zip(self.lo_m, self.hi_m)):
            raise ValueError("hi_m must exceed lo_m on every axis")
        return self


class BlockRelease(_Corners):
    """An axis-aligned block of fluid in a tank, from corner lo_m to corner hi_m (x, y, z;
    y ignored in 2D), on the particle lattice of the tank."""

    type: Literal["block"]


Release = Annotated[Union[BoxRelease, PolygonRelease, BlockRelease],
                    Field(discriminator="type")]


class Cover(Strict):
    """An erodible snow cover on the bed between two horizontal positions x and, if given,
    inside polygons (a file or coordinates; 3D only) — on a DEM also inside the terrain's
    extent. AvaFrame's entrainment areas (ENT/*.shp) can be read as they are."""

    thickness_m: float = Field(gt=0, le=10, description="normal to the bed")
    partial_layer: Literal["sparse", "round"] = Field(
        "sparse", description="the part of the thickness short of a whole layer of l0: "
        "\"sparse\" (a layer with that fraction of its sites filled, spread evenly: the cover "
        "keeps its mass) or \"round\" (whole layers, half rounds up, at least one; "
        "scenario/layering.py)")
    from_x_m: float = Field(0.0, description="start (horizontal x)")
    to_x_m: float = Field(1e9, description="end (horizontal x); default: to the end")
    path: str | None = Field(None, description="shapefile (.shp) or GeoJSON with the polygons "
                             "the cover lies in (3D), relative to the scenario file or the "
                             "data folder")
    coordinates_m: list[list[float]] | None = Field(None, description="[[x, y], ...]: one "
                                                    "polygon instead of a file (3D)")

    @model_validator(mode="after")
    def _ordered(self):
        if not self.to_x_m > self.from_x_m:
            raise ValueError("to_x_m must be greater than from_x_m")
        if self.path is not None and self.coordinates_m is not None:
            raise ValueError("give at most one of path and coordinates_m")
        _check_polygon(self.coordinates_m)
        return self


class Stakes(Strict):
    """A row of cylindrical stakes across the runout, centred on the chute axis."""

    type: Literal["stakes"]
    name: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.-]+$")
    position_x_m: float = Field(description="horizontal x of the row (on the runout)")
    diameter_m: float = Field(gt=0, le=10)
    gap_m: float = Field(gt=0, le=10, description="clear gap between neighbouring stakes")
    height_m: float = Field(gt=0, le=50)


class Board(Strict):
    """A board across the runout with rectangular notches cut from its top edge."""

    type: Literal["board"]
    name: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.-]+$")
    position_x_m: float = Field(description="horizontal x of the board's upstream face")
    thickness_m: float = Field(gt=0, le=10)
    height_m: float = Field(gt=0, le=50)
    notch_width_m: float = Field(0.0, ge=0, le=10)
    notch_depth_m: float = Field(0.0, ge=0, le=50)
    notch_spacing_m: float = Field(0.1, gt=0, le=10, description="centre to centre")

    @model_validator(mode="after")
    def _notches_fit(self):
        if self.notch_depth_m > self.height_m:
            raise ValueError("notch_depth_m must not exceed height_m")
        if self.notch_width_m >= self.notch_spacing_m and self.notch_width_m > 0:
            raise ValueError("notch_width_m must be smaller than notch_spacing_m")
        return self


class Box(_Corners):
    """An axis-aligned solid box. On the chute x, y, z are in the chute's frame. On DEM terrain
    x, y are map coordinates and z heights above the highest terrain point under the box:
    lo_m[2] = 0 stands on the terrain (its base reaches into it), lo_m[2] > 0 floats."""

    type: Literal["box"]
    name: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.-]+$")

class Wall(Strict):
    """A wall or dam along a polyline in plan (the crest's centre line): a flat crest
    crest_thickness_m wide, height_m above the terrain, faces falling from the crest's edges at
    upstream_slope_deg (on the left of the line, walking from its first point to its last:
    AvaFrame's convention) and downstream_slope_deg; square ends. On the chute x, y are the
    chute's frame, the wall must stand on the runout and is clipped to the clear width."""

    type: Literal["wall"]
    name: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.-]+$")
    points_m: list[list[float]] | None = Field(None, description="[[x, y], ...] of the crest's "
                                               "centre line, at least 2 points")
    path: str | None = Field(None, description="line shapefile (.shp) instead of points_m: "
                             "a PolyLineZ's z is the crest elevation, a 'slope' attribute the "
                             "faces' slope (AvaFrame's dam files)")
    height_m: float | None = Field(None, gt=0, le=200, description="crest height above the "
                                   "terrain on the line; needed with points_m; with path it "
                                   "replaces the file's z")
    crest_thickness_m: float = Field(gt=0, le=100, description="width of the flat crest "
                                     "across the line")
    upstream_slope_deg: float | None = Field(None, gt=0, le=90, description="left face, from "
                                             "the horizontal; omitted: the file's 'slope', "
                                             "else 90 (vertical)")
    downstream_slope_deg: float | None = Field(None, gt=0, le=90, description="right face, "
                                               "from the horizontal; omitted: the file's "
                                               "'slope', else 90 (vertical)")

    @model_validator(mode="after")
    def _one_line(self):
        import math

        if (self.path is None) == (self.points_m is None):
            raise ValueError("give exactly one of path and points_m")
        if self.points_m is not None:
            if len(self.points_m) < 2 or any(len(p) != 2 or not all(map(math.isfinite, p))
                                             for p in self.points_m):
                raise ValueError("points_m must be at least 2 [x, y] pairs of finite numbers")
            if self.height_m is None:
                raise ValueError("height_m is needed with points_m")
        return self


class Mesh(Strict):
    """A solid from a closed (watertight) triangle mesh, an STL file (ASCII or binary): its
    vertices scaled by scale about the origin, then shifted by offset_m, in the terrain's frame
    (the chute's x, y, z, or a DEM's map coordinates and elevation)."""

    type: Literal["mesh"]
    name: str = Field(min_length=1, max_length=64, pattern=r"^[A-Za-z0-9_.-]+$")
    path: str = Field(min_length=1, description="STL file, relative to the scenario file (or "
                      "to the data folder)")
    offset_m: list[float] = Field([0.0, 0.0, 0.0], min_length=3, max_length=3,
                                  description="x, y, z added after scaling")
    scale: float = Field(1.0, gt=0, le=1e4, description="factor on the file's coordinates "
                         "(0.001 for a mesh in millimetres)")
    on_terrain: bool = Field(False, description="drop the mesh vertically onto the terrain "
                             "(the chute's bed) and fill under it, so no gap opens")

    @model_validator(mode="after")
    def _finite(self):
        import math

        if not all(map(math.isfinite, self.offset_m)):
            raise ValueError("offset_m must be finite")
        return self


Obstacle = Annotated[Union[Stakes, Board, Box, Wall, Mesh], Field(discriminator="type")]


class Output(Strict):
    interval_s: float = Field(0.1, gt=0, description="simulated time between snapshots")
    front_percentile: float = Field(99.0, ge=50, le=100, description="the propagation front "
                                    "is this percentile of the snow's downslope coordinate "
                                    "(docs/results.md); 100: the farthest particle")
    stop_at_rest_s: float | None = Field(None, gt=0, le=1e5, description="end the run once the "
                                         "snow's kinetic energy has stayed below "
                                         "rest_fraction of its peak for this long (simulated "
                                         "s); omitted: run to end_time_s")
    rest_fraction: float = Field(1e-3, gt=0, lt=1, description="kinetic energy, as a share of "
                                 "its peak, below which the snow counts as at rest")


class Scenario(Strict):
    """A snowmps scenario."""

    name: str = Field(min_length=1, max_length=80, pattern=r"^[A-Za-z0-9_.-]+$")
    description: str = ""
    dim: Literal[2, 3] = Field(3, description="3D, or 2D in the x-z plane (a strip)")
    spacing_m: float = Field(gt=0, le=10, description="particle spacing l0")
    end_time_s: float = Field(gt=0, le=1e5, description="simulated time")
    snow: Snow = Snow()
    erosion: Erosion = Erosion()
    numerics: Numerics = Numerics()
    terrain: Terrain
    release: list[Release] = Field(min_length=1)
    cover: Cover | None = None
    obstacles: list[Obstacle] = Field(default_factory=list)
    output: Output = Output()

    @model_validator(mode="after")
    def _unique_obstacle_names(self):
        names = [o.name for o in self.obstacles]
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise ValueError(f"obstacle names must be unique, repeated: {sorted(dup)}")
        return self


def type_tags() -> set[str]:
    """The values of every ``type`` discriminator (chute, dem, box, ...): pydantic puts them in
    an error's location, where they say nothing about the field."""
    import typing

    tags = set()
    for union in (Terrain, Release, Obstacle):
        for model in typing.get_args(typing.get_args(union)[0]):
            tags.update(typing.get_args(model.model_fields["type"].annotation))
    return tags
