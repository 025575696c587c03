"""Walls as surfaces (walls/geometry.py, walls/stamps.py, walls/surface.py): the walls' part of
the MPS sums from the distance to the surface, checked against the particle layers they
replace, and the runs they give."""

import numpy as np
import pytest

from snowmps.cases.tanks import hydrostatic
from snowmps.simulation import Simulation
from snowmps.walls import geometry as g
from snowmps.walls.stamps import COLUMNS, stamp_offsets, wall_sums
from snowmps.walls.surface import MIN_GAP, keep_out

L0 = 0.02
RHO, GRAV = 1000.0, np.array([0.0, 0.0, -9.81])


def _sums(geometry, points, dim):
    p = np.asarray(points, float)
    return wall_sums(p, np.ones(len(p), bool), *geometry.arrays(),
                     stamp_offsets(3.1 * L0, L0, dim), L0, dim, 2.1 * L0, 3.1 * L0, 2.1 * L0,
                     3.1 * L0, RHO, GRAV, 6.0, -2)


def _lattice_walls(dim, inside):
    """The particle walls of the same geometry: lattice points (the fluid's lattice) outside
    the fluid region ``inside``."""
    ax = (np.arange(-12, 33) + 0.5) * L0
    ys = ax if dim == 3 else np.array([0.0])
    grid = np.array(np.meshgrid(ax, ys, ax, indexing="ij")).reshape(3, -1).T
    return grid[~inside(grid)]


@pytest.mark.parametrize("dim", [2, 3])
def test_a_stamp_is_the_particle_wall_for_a_lattice_particle_at_a_face_and_in_a_corner(dim):
    """For a particle on the fluid's lattice the virtual points are the wall particles of the
    paper's Fig. 2: n, the count, sum w r/r^2 and the hydrostatic wall term are those of the
    lattice, at the floor and in the corner of floor and side wall (where each part of the
    solid is counted once)."""
    tank = g.tank([0, 0, 0], [0.4, 0.4, 0.6], dim)
    walls = _lattice_walls(dim, lambda q: (q[:, 0] > 0) & (q[:, 2] > 0)
                           & ((q[:, 1] > 0) if dim == 3 else True))
    pts = [[0.21, 0.21 if dim == 3 else 0.0, 0.01], [0.01, 0.21 if dim == 3 else 0.0, 0.01],
           [0.03, 0.01 if dim == 3 else 0.0, 0.03]]
    s = _sums(tank, pts, dim)
    for k, p in enumerate(np.asarray(pts)):
        d = walls - p
        r = np.linalg.norm(d, axis=1)
        w = np.where(r < 2.1 * L0, 2.1 * L0 / r - 1, 0.0)
        wl = np.where(r < 3.1 * L0, 3.1 * L0 / r - 1, 0.0)
        assert s[k, COLUMNS["n"]] == pytest.approx(w.sum(), rel=1e-12)
        below = d @ GRAV >= 0  # the guard's count leaves out walls above the particle
        assert s[k, COLUMNS["count"]] == pytest.approx((below & (r < 2.1 * L0)).sum())
        np.testing.assert_allclose(s[k, COLUMNS["g"]], (w / r**2) @ d, atol=1e-9)
        hydro = RHO * 9.81 * (p[2] - walls[:, 2])  # the hydrostatic wall pressure - p_i
        assert s[k, COLUMNS["hl"]] == pytest.approx((wl * hydro).sum(), rel=1e-12)
        assert s[k, COLUMNS["gap"]] == pytest.approx(min(p[0], p[2], p[1] if dim == 3 else 1))


def test_signed_distances_of_the_bodies():
    box = g.box([0, 0, 0], [1, 1, 1])
    stake = g.cylinder(0.0, 0.0, 0.1, -1.0, 0.5)
    dem = g.height_field(0.0, 0.0, 1.0, np.add.outer(np.zeros(5), 0.5 * np.arange(5)))
    geo = g.WallGeometry([box, stake, dem])
    arrays = geo.arrays()
    from snowmps.walls.geometry import body_distance

    def phi(b, x):
        return body_distance(b, *x, *arrays[:7])

    assert phi(0, (0.5, 0.5, 1.25))[0] == pytest.approx(0.25)  # above the box's top
    assert phi(0, (0.5, 0.5, 0.9))[0] == pytest.approx(-0.1)  # inside, 0.1 below the top
    assert phi(0, (0.5, 0.5, 0.9))[1:] == pytest.approx((0, 0, 1))
    assert phi(1, (0.3, 0.0, 0.0))[:2] == pytest.approx((0.2, 1.0))  # beside the stake
    assert phi(1, (0.0, 0.05, 0.0))[0] == pytest.approx(-0.05)  # inside it
    top = phi(1, (0.0, 0.0, 0.8))
    assert top[0] == pytest.approx(0.3) and top[3] == pytest.approx(1.0)
    # a plane z = 0.5 x: the distance is the height over it times cos(slope)
    d, nx, ny, nz = phi(2, (2.0, 2.0, 2.0))
    assert d == pytest.approx(1.0 / np.sqrt(1.25)) and nz == pytest.approx(1 / np.sqrt(1.25))


def test_no_particle_crosses_a_thin_plate_at_high_speed():
    """A plate a quarter l0 thick; particles thrown at it at 100 m/s with a step of 0.9 l0
    stop MIN_GAP l0 in front of it, their velocity into it reflected."""
    plate = g.WallGeometry([g.box([0.1, -1, -1], [0.1 + 0.25 * L0, 1, 1])], thinnest=0.25 * L0)
    kinds, params, plane_ptr, planes, grid_ptr, grid_shape, data, _ = plate.arrays()
    before = np.array([[0.1 - 0.5 * L0 - 0.001 * k, 0.0, 0.0] for k in range(5)])
    velocity = np.tile([100.0, 0.0, 0.0], (5, 1))
    after = before + velocity * (0.9 * L0 / 100.0)  # every one would end past the plate
    keep_out(before, after, velocity, np.ones(5, bool), kinds, params, plane_ptr, planes,
             grid_ptr, grid_shape, data, MIN_GAP * L0, 0.2, 0.125 * L0)
    assert (after[:, 0] <= 0.1 - MIN_GAP * L0 + 1e-12).all()
    assert np.allclose(velocity[:, 0], -20.0)  # restitution 0.2


def test_surface_walls_hold_a_still_tank_with_the_snow_only_in_the_state():
    """2D still tank, l0 = 2 cm, 1 s (the standard hydrostatic-2d passes with surface walls,
    docs/walls.md). Measured: floor pressure within 0.3 % of rho g H once settled, surface
    rise under 0.1 l0, no particle beyond a wall; the state holds the water alone."""
    case = hydrostatic(dim=2, spacing=L0, height=0.4, width=0.4, end_time=1.0,
                       wall_model="surface")
    assert case.state.counts() == {"moving": 400, "inner_wall": 0, "dummy_wall": 0,
                                   "erodible": 0}
    floor = []

    def record(sim, info):
        s = sim.state
        z, p = s.position[:, 2], s.pressure
        low = z < L0
        if sim.time > 0.5:
            floor.append((p[low] + RHO * 9.81 * z[low]).mean())

    out = Simulation(case, None, progress=False, callbacks=[record]).run()
    assert np.mean(floor) == pytest.approx(RHO * 9.81 * 0.4, rel=0.005)
    p = case.state.position
    assert p[:, 2].max() < 0.4 + 0.1 * L0 and p[:, 2].min() > 0 and (p[:, 0] > 0).all()
    assert out["final"]["max_speed_m_s"] < 0.01


def test_the_force_on_a_tank_wall_is_the_hydrostatic_one():
    """rho g H^2 / 2 on a side wall as a tagged body: measured 1.0044 of it with surface walls
    (0.978 with the particle layers, tests/test_forces.py)."""
    H = 0.4
    case = hydrostatic(dim=2, spacing=L0, height=H, width=0.4, end_time=1.0,
                       wall_model="surface")
    next(b for b in case.walls.bodies if b.name == "wall x+").tag = 0
    samples = []

    def record(sim, info):
        if sim.time > 0.5:
            f, peak = sim.work.walls.obstacle_forces(sim.state, sim.work.neighbors, sim.model,
                                                     sim.work.period, 1)
            samples.append(f[0].copy())

    Simulation(case, None, progress=False, callbacks=[record]).run()
    exact = RHO * 9.81 * H**2 / 2
    f = np.mean(samples, axis=0)
    assert f[0] == pytest.approx(exact, rel=0.02) and abs(f[2]) < 0.01 * exact


def test_sums_reused_at_the_same_positions_are_those_of_a_fresh_pass():
    """SurfaceWalls.sums serves its last sums again at the same positions for rows among the
    last rows (the erosion stage's pass is the next step's): the same numbers as a pass of
    its own, zeros outside the rows, and a fresh pass once a particle moved or a row is new."""
    from snowmps.walls.surface import SurfaceWalls

    case = hydrostatic(dim=3, spacing=0.05, height=0.2, width=0.2, end_time=0.1,
                       wall_model="surface")
    walls, fresh = SurfaceWalls(case.model, case.walls), SurfaceWalls(case.model, case.walls)
    pos = case.state.position.copy()
    every = np.ones(len(pos), dtype=bool)
    some = every.copy()
    some[::3] = False
    walls.sums(pos, every)
    np.testing.assert_array_equal(walls.sums(pos, some), fresh.sums(pos, some))
    assert not walls.sums(pos, some)[~some].any() and walls.sums(pos, some)[some].any()
    moved = pos.copy()
    moved[0, 2] += 0.3 * 0.05
    np.testing.assert_array_equal(walls.sums(moved, every), fresh.sums(moved, every))
    walls.sums(moved, some)  # the last rows are now `some`: `every` needs a pass
    np.testing.assert_array_equal(walls.sums(moved, every), fresh.sums(moved, every))


def test_a_stake_thinner_than_the_lattice_is_a_surface_but_no_particle_wall():
    """0.02 m stakes at l0 = 3 cm miss every lattice point: as particles they are refused, as
    surfaces they are the cylinders the scenario defines (and the run's force is on them)."""
    from snowmps.scenario import ScenarioError, load_scenario
    from snowmps.scenario.build import build_case
    from snowmps.scenario.load import parse_scenario

    data = load_scenario("lab-stakes-0.02").model_dump(mode="json", exclude_none=True)
    data["spacing_m"] = 0.03
    with pytest.raises(ScenarioError, match=r"obstacles\.0 \(stakes\): smaller than one"):
        build_case(parse_scenario(data))
    data["numerics"]["walls"] = "surface"
    case = build_case(parse_scenario(data))
    stakes = [b for b in case.walls.bodies if b.tag == 0]
    assert len(stakes) == 7  # 0.02 m stakes 0.02 m apart across 0.3 m
    assert case.walls.extent(0, [1.0, 0.0, 0.0]) == pytest.approx((4.61, 4.63))
