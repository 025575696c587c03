"""Settings grouped by concern, each declared once (snowmps/settings.py, snowmps/params.py):
every option reaches the model from a scenario, its range is the same in Python and in the
scenario, and the options no other test exercises do what they say."""

import copy

import numpy as np
import pytest

from snowmps.model import GROUPS, MPSModel
from snowmps.params import declarations, scenario_key
from snowmps.physics.surface import detect_free_surface
from snowmps.scenario import ScenarioError, load_scenario
from snowmps.scenario.build import build_model
from snowmps.scenario.load import parse_scenario
from snowmps.settings import numerics_options
from snowmps.state import Kind

BASE = load_scenario("lab-slope-only").model_dump(mode="json", exclude_none=True)


def _another_value(p, default):
    """A valid value other than the default (the option's effect must be visible)."""
    if p.choices is not None:
        return next(c for c in p.choices if c != default)
    lo = p.lo if p.lo is not None else 0.0
    hi = p.hi if p.hi is not None else (default or lo + 1.0) * 4.0 + 1.0
    value = 0.5 * (lo + min(hi, lo + 2.0 * max(default or 1.0, 1e-6)))
    if p.integer:
        value = max(int(lo) + 1, int(value) + 1)
    return value if value != default else 0.5 * (value + hi)


@pytest.mark.parametrize("name", sorted(n for n, (p, _) in numerics_options().items()
                                        if p.choices is None or len(p.choices) > 1))
def test_every_numerics_option_reaches_the_model_from_a_scenario(name):
    p, default = numerics_options()[name]
    value = _another_value(p, default)
    data = copy.deepcopy(BASE)
    data.setdefault("numerics", {})[scenario_key(name, p)] = value
    model = build_model(parse_scenario(data, "t.toml"))
    group = next(g for g, cls in GROUPS.items() if name in declarations(cls))
    assert getattr(getattr(model, group), name) == value
    # the same option by name from Python
    assert getattr(getattr(MPSModel(dim=2, spacing=0.01, **{name: value}), group),
                   name) == value


@pytest.mark.parametrize("name", sorted(n for n, (p, _) in numerics_options().items()
                                        if p.choices is not None or p.lo is not None))
def test_a_value_out_of_range_is_refused_alike_in_python_and_in_a_scenario(name):
    p, _ = numerics_options()[name]
    bad = "nope" if p.choices is not None else p.lo - 1.0
    with pytest.raises(ValueError, match=f"^{name} must be "):
        MPSModel(dim=2, spacing=0.01, **{name: bad})
    data = copy.deepcopy(BASE)
    data.setdefault("numerics", {})[scenario_key(name, p)] = bad
    with pytest.raises(ScenarioError, match=f"numerics.{scenario_key(name, p)}"):
        parse_scenario(data, "t.toml")


def test_snow_and_erosion_tables_come_from_the_rheology_and_eq23_declarations():
    from snowmps.physics.erosion import ErosionDeposition
    from snowmps.physics.rheology import Rheology

    data = copy.deepcopy(BASE)
    data["snow"].update(stress_growth_s=500.0, switching_shear_rate_1_s=5.0,
                        bed_friction="coulomb")
    data["erosion"] = {"enabled": True, "support_cone_deg": 45.0, "rule": "paper"}
    m = build_model(parse_scenario(data, "t.toml"))
    assert (m.rheology.stress_growth, m.rheology.switching_shear_rate) == (500.0, 5.0)
    assert m.rheology.bed_friction == "coulomb"
    assert (m.erosion.support_cone_deg, m.erosion.rule) == (45.0, "paper")
    bad = copy.deepcopy(data)
    bad["erosion"]["rule"] = "printed"
    with pytest.raises(ScenarioError, match=r"erosion\.rule"):
        parse_scenario(bad, "t.toml")
    with pytest.raises(ValueError, match=r"^support_cone_deg must be in \(0, 90\] degrees"):
        ErosionDeposition(support_cone_deg=0.0)
    with pytest.raises(ValueError, match=r"^friction_angle_deg must be in \[0, 90\) degrees"):
        Rheology("bingham", friction_angle_deg=90.0)
    bad = copy.deepcopy(BASE)
    bad["snow"]["friction_angle_deg"] = 90.0
    with pytest.raises(ScenarioError, match="snow.friction_angle_deg"):
        parse_scenario(bad, "t.toml")


def test_an_unknown_option_names_the_valid_ones():
    with pytest.raises(ValueError, match=r"unknown model option 'curant'; valid: .*courant"):
        MPSModel(dim=2, spacing=0.01, curant=0.1)
    m = MPSModel(dim=2, spacing=0.01, courant=0.1)
    assert m.with_options(max_dt=0.001).time == m.time.__class__(courant=0.1, max_dt=0.001)


def _tank_step(**options):
    from snowmps.cases.tanks import hydrostatic
    from snowmps.stages.context import StepContext
    from snowmps.stages.pressure import assemble, density
    from snowmps.stages.rheology import rheology
    from snowmps.stages.viscous import predict
    from snowmps.timestep import STAGES, Workspace

    case = hydrostatic(dim=2, spacing=0.02, height=0.2, width=0.2, **options)
    work = Workspace(case.model)
    work.prepare(case.state)
    ctx = StepContext.begin(case.state, case.model, work, 1e-3, dict.fromkeys(STAGES, 0.0))
    rheology(ctx)
    predict(ctx)
    work.refresh(case.state, ctx.r_star)
    density(ctx)
    assemble(ctx)
    return ctx


def test_compressibility_adds_its_diagonal_to_the_pressure_equation():
    """kappa > 0 (Ikeda et al. 2001): every unknown row gains c = (lambda n0 / 2d) rho kappa
    / dt^2 on its diagonal, the Dirichlet rows keep theirs."""
    kappa = 1e-6
    plain, soft = _tank_step(), _tank_step(compressibility=kappa)
    ll = plain.model.lattice_laplacian
    c = ll.lam * ll.n0 / 4.0 * 1000.0 * kappa / 1e-3**2
    a0, a1 = plain.system[0].diagonal(), soft.system[0].diagonal()
    unknown = ~plain.system[3][plain.system[2]] & plain.has_pressure[plain.system[2]]
    assert c > 0.1 * a0[unknown].mean()  # large enough to matter
    np.testing.assert_allclose(a1[unknown] - a0[unknown], c, rtol=1e-9)
    np.testing.assert_array_equal(a1[~unknown], a0[~unknown])


def test_negative_pressures_are_clipped_unless_asked_not_to():
    """A water block pulled apart (a divergent velocity) has tension: with the default the
    solved pressures stay >= 0, with clip_negative_pressure = false the tension remains."""
    from snowmps.cases.tanks import hydrostatic
    from snowmps.timestep import Workspace, step

    lows = {}
    for clip in (True, False):
        case = hydrostatic(dim=2, spacing=0.02, height=0.2, width=0.2,
                           clip_negative_pressure=clip)
        s = case.state
        fluid = s.kind == Kind.MOVING
        centre = s.position[fluid].mean(axis=0)
        s.velocity[fluid] = 2.0 * (s.position[fluid] - centre)  # expanding at 4 1/s
        step(s, case.model, Workspace(case.model), 1e-3)
        lows[clip] = s.pressure[fluid].min()
    assert lows[True] == 0.0 and lows[False] < -100.0


def test_all_inner_walls_in_the_pressure_equation_give_the_same_fluid_pressures():
    """active_walls_only = false: every inner wall is an unknown (more rows), and the fluid's
    pressures are those of the default within 0.05 %: walls out of the snow's reach influence
    no fluid particle directly."""
    from snowmps.cases.tanks import dam_break
    from snowmps.timestep import Workspace, step

    out = {}
    for only in (True, False):
        case = dam_break(dim=2, spacing=0.02, active_walls_only=only, solver_rtol=1e-12)
        work = Workspace(case.model)
        for _ in range(3):
            info = step(case.state, case.model, work, 1e-3)
        s = case.state
        order = np.argsort(s.particle_id)
        out[only] = (s.pressure[order], (s.kind[order] == Kind.MOVING), info)
    p1, fluid, _ = out[True]
    p2, _, _ = out[False]
    carriers = [int(((out[k][0] != 0) & ~out[k][1]).sum()) for k in (True, False)]
    assert carriers[1] > carriers[0]
    # the active walls' own Laplacian at the edge of the active zone differs (walls.particles):
    # measured 2e-4 relative after 3 steps
    np.testing.assert_allclose(p2[fluid], p1[fluid], rtol=5e-4, atol=5e-4 * p1.max())


def test_the_neighbour_count_guard_keeps_a_dense_interior_particle_interior():
    n0, count0 = 10.0, 20
    n = np.array([9.0, 9.0, 9.9])  # the first two below beta n0 = 9.7
    count = np.array([19.0, 10.0, 10.0])  # the first has nearly all its neighbours
    has = np.ones(3, bool)
    assert detect_free_surface(n, count, has, n0, count0, 0.97, 0.85).tolist() == [False, True,
                                                                                 False]
    assert detect_free_surface(n, count, has, n0, count0, 0.97, 1.0).tolist() == [True, True,
                                                                                False]


def test_particles_are_reordered_every_resort_interval_builds():
    from snowmps.cases.tanks import dam_break
    from snowmps.timestep import Workspace

    case = dam_break(dim=2, spacing=0.02, resort_interval=3)
    work = Workspace(case.model)
    rng = np.random.default_rng(0)
    reordered = []
    for _ in range(6):
        work.neighbors = None  # force a build
        case.state.permute(rng.permutation(case.state.size))
        shuffled = case.state.particle_id.copy()
        work.prepare(case.state)
        reordered.append(not np.array_equal(case.state.particle_id, shuffled))
    assert reordered == [True, False, False, True, False, False]  # builds 0 and 3
