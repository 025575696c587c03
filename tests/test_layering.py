"""A thickness as layers of particles (scenario/layering.py): a cover keeps its mass with a sparse
top layer spread evenly, a release thinner than one layer is refused or accepted as one layer."""

import tomllib

import numpy as np
import pytest
from scipy.spatial import cKDTree

from snowmps.cli import main
from snowmps.scenario import ScenarioError, scenario_path
from snowmps.scenario.build import build_case
from snowmps.scenario.layering import cover_layers, evenly_spread
from snowmps.scenario.load import parse_scenario
from snowmps.scenario.resources import estimate_particles
from snowmps.state import Kind

LAB = tomllib.loads(scenario_path("lab-slope-only").read_text())


def _lab(spacing, dim=3, cover=None, release=None):
    data = {**LAB, "spacing_m": spacing, "dim": dim}
    if cover is not None:
        data["cover"] = cover
    if release is not None:
        data["release"] = [{**LAB["release"][0], **release}]
    return parse_scenario(data)


def test_layer_counts_for_each_reading():
    assert cover_layers(0.25, 0.5, "sparse") == (0, 0.5)
    assert cover_layers(0.04, 0.02, "sparse") == (2, 0.0)
    full, fraction = cover_layers(0.07, 0.02, "sparse")
    assert full == 3 and fraction == pytest.approx(0.5)
    assert cover_layers(0.25, 0.5, "round") == (1, 0.0)  # half a layer rounds up
    assert cover_layers(0.07, 0.02, "round") == (4, 0.0)
    with pytest.raises(ScenarioError, match="cover.thickness_m = 0.2 m is less than half"):
        cover_layers(0.2, 0.5, "round")


def test_evenly_spread_sites():
    i, j = (a.ravel() for a in np.meshgrid(np.arange(30), np.arange(30), indexing="ij"))
    half = evenly_spread(0.5, i, j)
    assert half.sum() == 450
    # a checkerboard: no two chosen sites side by side
    assert len(cKDTree(np.column_stack([i, j])[half]).query_pairs(1.0)) == 0
    third = evenly_spread(1 / 3, i, j)
    assert third.sum() == 300
    # spread at every scale: each 6 x 6 block holds 12 of them, within 2
    blocks = np.bincount((i // 6) * 5 + j // 6, weights=third)
    assert np.abs(blocks - 12).max() <= 2
    line = evenly_spread(0.25, np.arange(40))
    assert line.sum() == 10 and set(np.diff(np.flatnonzero(line))) == {4}


def test_a_cover_thinner_than_a_layer_keeps_its_mass_on_the_chute():
    # 0.03 m at l0 = 0.02 m: one full layer and a checkerboard half layer above it, 1.5 layers'
    # mass; rounding gave two full layers (4/3 of the mass)
    l0 = 0.02
    cover = {"thickness_m": 0.03, "from_x_m": 4.5}
    sparse = build_case(_lab(l0, cover=cover)).state
    rounded = build_case(_lab(l0, cover={**cover, "partial_layer": "round"})).state
    one_layer = build_case(_lab(l0, cover={**cover, "thickness_m": 0.02})).state
    n1 = one_layer.count(Kind.ERODIBLE)
    assert sparse.count(Kind.ERODIBLE) == pytest.approx(1.5 * n1, abs=2)
    assert rounded.count(Kind.ERODIBLE) == 2 * n1
    pos = sparse.position[sparse.kind == Kind.ERODIBLE]
    heights = np.unique(pos[:, 2].round(6))
    assert np.allclose(heights, [0.5 * l0, 1.5 * l0])  # on the flat runout
    top = pos[np.isclose(pos[:, 2], 1.5 * l0)]
    assert cKDTree(top).query(top, k=2)[0][:, 1].min() == pytest.approx(np.sqrt(2) * l0)
    est = estimate_particles(_lab(l0, cover=cover))["cover"]
    assert est == pytest.approx(sparse.count(Kind.ERODIBLE), rel=0.05)
    # 2D: every other site of the line
    line = build_case(_lab(l0, dim=2, cover={**cover, "thickness_m": 0.01})).state
    assert line.count(Kind.ERODIBLE) == pytest.approx(
        0.5 * build_case(_lab(l0, dim=2, cover={**cover, "thickness_m": 0.02})).state.count(
            Kind.ERODIBLE), abs=1)


def test_a_release_over_a_sparse_cover_starts_above_it():
    l0 = 0.02
    s = build_case(_lab(l0, dim=2, cover={"thickness_m": 0.01})).state
    a = np.radians(LAB["terrain"]["slope_deg"])
    n = np.array([np.sin(a), 0.0, np.cos(a)])
    plane = np.array([LAB["terrain"]["slope_length_m"] * np.cos(a), 0.0, 0.0])
    h = (s.position[s.kind == Kind.MOVING] - plane) @ n
    assert h.min() == pytest.approx(1.5 * l0, abs=1e-9)  # the cover's slot is below it


def test_a_release_thinner_than_a_layer_is_refused_naming_the_spacing(capsys):
    with pytest.raises(ScenarioError, match=r"release.0: 0.015 m thick, less than one "
                       r"particle layer at spacing_m = 0.02 m, which would weigh 1.33 times "
                       r"the release; use spacing_m <= 0.015"):
        build_case(_lab(0.02, dim=2, release={"thickness_m": 0.015}))
    case = build_case(_lab(0.02, dim=2, release={"thickness_m": 0.015,
                                                  "below_one_layer": "one-layer"}))
    assert case.state.count(Kind.MOVING) == 15  # one layer of the 0.3 m block
    build_case(_lab(0.02, dim=2, release={"thickness_m": 0.019}))  # within 10 %: one layer
    # the field track's 1.5 m release at l0 = 2 m (it was laid as one 2 m layer, 1.31 x)
    assert main(["check", "field-parabola", "--spacing", "2"]) == 2
    err = capsys.readouterr().err
    assert "release.0: 1.5 m thick" in err and "use spacing_m <= 1.5" in err
