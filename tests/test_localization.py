"""Localisation models, robust cells and their safety property (docs/method.md)."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

import buvc
from buvc.cells.convex import convex_cells
from buvc.config.scenario import CellSettings
from buvc.errors import ScenarioError
from buvc.world import localization as loc

LAM = np.array([0.2, 0.5, 1.0])


@pytest.mark.parametrize(
    "model, kw",
    [
        ("uniform", {"bound": 0.3}),
        ("drift", {"bound": 0.05, "drift": 0.02, "period": 4}),
        ("drift", {"bound": 0.0, "drift": 0.1, "period": 3}),
    ],
)
def test_bounded_models_stay_within_their_bound(model, kw):
    s = loc.LocalizationSettings(model=model, **kw)
    rng = loc.generator(s, 3)
    state = loc.start(s, LAM, rng)
    bound = loc.error_bounds(s, LAM)
    worst = np.zeros(3)
    for _ in range(200):
        worst = np.maximum(worst, np.hypot(*state.errors.T))
        state = loc.advance(s, LAM, state, rng)
    assert (worst <= bound + 1e-12).all()
    # Not trivially small: uniform nears its bound, drift walks past its fix bound.
    if model == "uniform":
        assert (worst >= 0.8 * bound).all()
    else:
        assert (worst > LAM * kw["bound"]).all()


def test_uniform_is_uniform_in_the_disc():
    s = loc.LocalizationSettings(model="uniform", bound=1.0, scale_by_uncertainty=False)
    rng = loc.generator(s, 0)
    e = np.vstack(
        [
            loc.advance(s, np.ones(100), loc.start(s, np.ones(100), rng), rng).errors
            for _ in range(50)
        ]
    )
    r = np.hypot(*e.T)
    # P(|e| <= 1/2) = 1/4 for a uniform point of the unit disc; mean zero.
    assert abs((r <= 0.5).mean() - 0.25) < 0.03
    assert np.abs(e.mean(axis=0)).max() < 0.05


def test_gaussian_sigma_scales_with_uncertainty():
    s = loc.LocalizationSettings(model="gaussian", sigma=0.1)
    rng = loc.generator(s, 1)
    lam = np.full(4000, 0.5)
    e = loc.start(s, lam, rng).errors
    assert abs(e.std() - 0.05) < 0.003
    assert np.isinf(loc.error_bounds(s, lam)).all()


def test_drift_is_a_random_walk_reset_by_fixes():
    s = loc.LocalizationSettings(
        model="drift", bound=0.0, drift=0.01, period=5, scale_by_uncertainty=False
    )
    rng = loc.generator(s, 2)
    state = loc.start(s, [1.0], rng)
    norms = []
    for _ in range(10):
        norms.append(float(np.hypot(*state.errors[0])))
        state = loc.advance(s, [1.0], state, rng)
    assert norms[0] == 0.0 and norms[5] == 0.0  # fixes (bound 0) at 0 and 5
    assert all(x > 0 for x in norms[1:5])


def test_same_seed_same_noise_and_seed_override():
    s = loc.LocalizationSettings(model="gaussian", sigma=1.0)
    a = loc.start(s, LAM, loc.generator(s, 5)).errors
    b = loc.start(s, LAM, loc.generator(s, 5)).errors
    c = loc.start(s, LAM, loc.generator(s, 6)).errors
    assert np.array_equal(a, b) and not np.array_equal(a, c)
    fixed = loc.LocalizationSettings(model="gaussian", sigma=1.0, seed=5)
    assert np.array_equal(loc.start(fixed, LAM, loc.generator(fixed, 99)).errors, a)


def test_chance_margin_is_the_b_uavc_margin():
    s = loc.LocalizationSettings(model="gaussian", sigma=0.1, delta=0.05)
    pair, wall = loc.robust_margins(s, np.array([0.3, 0.3, 0.3]))
    z = 1.6448536269514722
    assert pair[0] + pair[1] == pytest.approx(z * np.sqrt(2 * 0.03**2))
    assert wall[0] == pytest.approx(z * 0.03)
    # Unequal sigmas: every pair's buffer is at least z sqrt(s_i^2 + s_j^2).
    lam = np.array([0.1, 0.4, 1.0])
    pair, _ = loc.robust_margins(s, lam)
    sig = 0.1 * lam
    for i in range(3):
        for j in range(3):
            assert pair[i] + pair[j] >= z * np.hypot(sig[i], sig[j]) - 1e-15


def test_scenario_section_and_overrides():
    sc = buvc.load(
        "paper-2", ["localization.model=uniform", "localization.bound=0.1", "cells.kind=robust"]
    )
    assert sc.localization.model == "uniform" and sc.cells.localization == sc.localization
    np.testing.assert_allclose(sc.cells.effective_radii(sc.robots), 0.2 + 0.5 * 0.1)
    with pytest.raises(ScenarioError, match="localization.bound"):
        buvc.load("paper-2", ["localization.bound=-1"])
    with pytest.raises(ScenarioError, match="did you mean 'sigma'"):
        buvc.load("paper-2", ["localization.sigmaa=1"])
    assert buvc.load("paper-2").localization.model == "exact"


def test_exact_localization_is_the_plain_run():
    sc = buvc.load("paper-2", ["grid.resolution=0.1", "stop.max_iterations=15"])
    a = buvc.run(sc)
    b = buvc.run(sc.replace(localization=loc.LocalizationSettings(model="uniform", bound=0.0)))
    assert np.array_equal(a.positions, b.positions)
    assert not a.localization_errors.any()


def test_noisy_run_records_errors_and_true_metrics():
    sc = buvc.load(
        "paper-2",
        [
            "grid.resolution=0.1",
            "stop.max_iterations=10",
            "localization.model=uniform",
            "localization.bound=0.2",
        ],
    )
    res = buvc.run(sc, seed=4)
    e = res.localization_errors
    assert e.shape == (11, 9) and 0 < e.max() <= 0.1 + 1e-12
    gaps = [buvc.core.metrics.min_pair_gap(p, sc.robots.radii) for p in res.positions]
    assert np.array_equal(gaps, res.pair_gaps)  # measured on the true positions
    m = res.metrics()
    assert len(m["series"]["localization_error"]) == 11
    assert m["summary"]["max_localization_error"] == pytest.approx(e.max())
    assert not np.array_equal(res.positions, buvc.run(sc, seed=5).positions)


def _robust_pairs_clear(pos, err, radii, lam, bound):
    """Robust cells of the estimates, moved back by each robot's error, never come
    closer than r_i + r_j: whatever point of its cell a robot's estimate ends at, its
    true disc keeps clear of every other true disc."""
    s = loc.LocalizationSettings(model="uniform", bound=bound)
    cells = CellSettings(kind="robust", localization=s)
    team = buvc.Robots(pos + err, radii, lam)
    cc = convex_cells(
        team.positions,
        cells.effective_radii(team),
        cells.effective_uncertainties(team),
        (-1, -1, 6, 6),
    )
    polys = [
        shapely.Polygon(cc.polygon(i) - err[i]) if cc.counts[i] else None for i in range(team.n)
    ]
    for i in range(team.n):
        for j in range(i + 1, team.n):
            if polys[i] is not None and polys[j] is not None:
                assert polys[i].distance(polys[j]) >= radii[i] + radii[j] - 1e-9


@settings(max_examples=60, deadline=None)
@given(st.integers(0, 2**31 - 1), st.integers(2, 7), st.floats(0.0, 0.6))
def test_property_bounded_error_true_discs_never_overlap(seed, n, bound):
    rng = np.random.default_rng(seed)
    pos = rng.random((n, 2)) * 5
    radii = rng.uniform(0.0, 0.3, n)
    lam = rng.random(n)
    e = loc.error_bounds(loc.LocalizationSettings(model="uniform", bound=bound), lam)
    ang = rng.random(n) * 2 * np.pi
    err = (e * np.sqrt(rng.random(n)))[:, None] * np.column_stack([np.cos(ang), np.sin(ang)])
    _robust_pairs_clear(pos, err, radii, lam, bound)


def test_world_and_agents_use_the_scenario_section():
    """The distributed run (world + one agent per robot, in memory) plans on the same
    estimates: the world publishes noisy poses, records their errors and true gaps."""
    from buvc.runtime.inmemory import run_inmemory

    over = [
        "grid.resolution=0.1",
        "stop.max_iterations=12",
        "localization.model=uniform",
        "localization.bound=0.3",
        "cells.kind=robust",
    ]
    sc = buvc.load("paper-2", over)
    res = run_inmemory(sc, seed=3)
    e = res.localization_errors
    assert e.shape == (13, 9) and 0 < np.nanmax(e) <= 0.15 + 1e-12
    assert res.pair_gaps.min() >= 0 and res.clearances.min() >= 0
    # The world's --noise R_u is localization: {model: uniform, bound: R_u}.
    from buvc.runtime.world import World

    plain = buvc.load("paper-2", over[:2])
    world = World(plain, noise=0.3)
    assert world.scenario.localization == loc.LocalizationSettings(model="uniform", bound=0.3)
    assert World(plain).scenario.localization.model == "exact"


def _agent_command(sc, noise):
    """Robot 0's command at the start, having heard every team mate (fresh states)."""
    from buvc.comms.messages import Pose
    from buvc.runtime.agent import AgentSettings, AgentState, agent_step, announce

    eng = buvc.make_engine(sc)
    pos = sc.robots.positions
    heard = [
        announce(AgentState.initial(sc, j), Pose(j, tuple(pos[j]))) for j in range(1, sc.robots.n)
    ]
    _, cmd, _ = agent_step(
        AgentState.initial(sc, 0),
        Pose(0, tuple(pos[0])),
        heard,
        0.0,
        sc,
        eng,
        AgentSettings(noise=noise),
    )
    return np.array(cmd.velocity)


CROWD = """\
name: crowd
domain: {rectangle: [0.0, 0.0, 2.0, 2.0]}
density: {gaussian: {center: [1.0, 1.0], delta: 30}}
robots:
  defaults: {radius: 0.15, uncertainty: 1.0}
  positions: [[0.55, 1.0], [1.45, 1.0]]
grid: {resolution: 0.05}
controller: {type: lloyd, max_speed: 5.0}
"""


def test_agent_applies_the_noise_margin_once(tmp_path):
    """``buvc agent --noise R_u`` with robust cells whose own margins already hold the
    world's noise grows no neighbour again (the step is the one without --noise); with
    buvc cells the noise margin is applied (the step is cut), with robust cells and a
    smaller own bound only the difference is."""
    (tmp_path / "crowd.yaml").write_text(CROWD)
    crowd = str(tmp_path / "crowd.yaml")
    over = ["localization.model=uniform", "localization.bound=0.2"]
    robust = buvc.load(crowd, [*over, "cells.kind=robust"])
    once = _agent_command(robust, 0.2)
    assert np.array_equal(once, _agent_command(robust, 0.0))
    # The robust cell with its margins is the buvc cell whose neighbours grew by them.
    plain = buvc.load(crowd, [*over, "cells.kind=buvc"])
    assert not np.allclose(_agent_command(plain, 0.2), _agent_command(plain, 0.0))
    smaller = buvc.load(crowd, [*over[:-1], "localization.bound=0.1", "cells.kind=robust"])
    assert not np.allclose(_agent_command(smaller, 0.2), _agent_command(smaller, 0.0))


@pytest.mark.parametrize("level", [0.0, 0.1, 0.35])
def test_campaign_noise_levels_mean_the_same_error_in_every_model(level):
    """One noise level L: bounded models reach |e_i| <= lambda_i L exactly, Gaussian has
    sigma_i = lambda_i L / 2 (buvc.experiments.campaign, docs/method.md)."""
    from buvc.experiments.campaign import noise_overrides

    for model in ("uniform", "drift", "gaussian"):
        sc = buvc.load("paper-2", noise_overrides(model, level, delta=0.02))
        lam = sc.robots.uncertainties
        if model == "gaussian":
            assert sc.localization.sigma == pytest.approx(level / 2)
            assert sc.localization.delta == 0.02
        else:
            assert loc.error_bounds(sc.localization, lam) == pytest.approx(lam * level, abs=1e-6)
