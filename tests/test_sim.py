"""Coverage runs: convergence, the paper's claims, safety along every path."""

from __future__ import annotations

import numpy as np
import pytest

import buvc
from buvc.config.scenario import CellSettings, ControllerSettings, Scenario, StopSettings
from buvc.sim import run
from helpers import WORLDS, random_team

BUILTINS = buvc.builtin_names()


def _check_safe(result, h=0.0, what=""):
    assert np.all(result.pair_gaps >= -1e-9 - h), (what, result.pair_gaps.min())
    assert np.all(result.clearances >= -1e-9), (what, result.clearances.min())


@pytest.mark.parametrize("name", BUILTINS)
@pytest.mark.parametrize("controller", [None, "lloyd", "double_integrator"])
def test_every_builtin_scenario_converges_safely(name, controller):
    overrides = [] if controller is None else [f"controller.type={controller}"]
    sc = buvc.load(name, overrides)
    result = run(sc)
    assert result.converged, (name, result.iterations, result.mean_errors[-1])
    assert result.iterations <= sc.stop.max_iterations
    # Converged means the mean error is below 1e-3 of the region's size.
    assert result.mean_errors[-1] < 1e-3 * sc.environment.size
    if sc.cells.communication_range is None:
        # With a limited range the cells grow as the robots spread out, so the
        # cost summed over the cells need not fall; unlimited, it must.
        assert result.costs[-1] < result.costs[0]
    # The cost over the whole free space (nearest robot, capped at the range) falls.
    assert result.coverage_costs[-1] < result.coverage_costs[0]
    _check_safe(result)


def test_paper_1_reaches_the_square_optimum():
    result = run(buvc.load("paper-1"))
    s = 5 / 3
    optimum = 9 * s**4 / 6  # nine square cells of side s, rho = 1
    assert result.costs[-1] == pytest.approx(optimum, rel=0.01)
    areas = result.areas[-1]
    assert np.all(np.abs(areas / areas.mean() - 1) < 0.10)


def test_lloyd_on_voronoi_cells_never_raises_the_cost():
    result = run(buvc.load("paper-1", ["controller.type=lloyd"]))
    # Grid noise: a cost change of a few grid cells' worth.
    assert np.diff(result.costs).max() <= 1e-6 * result.costs[0]


@pytest.mark.parametrize("name", ["turtlebot-buvc", "turtlebot-buvc-obstacle"])
def test_more_uncertain_robots_end_with_larger_cells(name):
    result = run(buvc.load(name))
    lam = result.scenario.robots.uncertainties
    order = np.argsort(lam)
    assert np.all(np.diff(result.areas[-1][order]) > 0), (lam, result.areas[-1])


def test_runs_are_deterministic():
    sc = buvc.load("paper-6", ["stop.max_iterations=40"])
    a, b = run(sc, seed=3), run(sc, seed=3)
    np.testing.assert_array_equal(a.positions, b.positions)
    np.testing.assert_array_equal(a.costs, b.costs)
    assert a.summary() | {"compute_seconds": 0} == b.summary() | {"compute_seconds": 0}


def _random_scenario(world: str, seed: int, kind: str, ctrl: str, rc) -> Scenario:
    env = WORLDS[world]
    team = random_team(seed, 2 + seed % 7, env, r_max=0.3)
    return Scenario(
        name=f"{world}-{seed}",
        environment=env,
        robots=team,
        density=buvc.GaussianDensity((1 + seed % 4, 4 - seed % 3)),
        cells=CellSettings(kind=kind, communication_range=rc),
        resolution=0.05,
        controller=ControllerSettings(type=ctrl, max_speed=1.5, kp=2.0, kd=0.5),
        obstacle_strategy=("paper", "project")[seed % 2],
        stop=StopSettings(tolerance=1e-3, max_iterations=30),
    )


@pytest.mark.parametrize("world", ["square", "hole", "u", "obstacles"])
def test_two_hundred_random_starts_stay_safe(world):
    """No touching robots, no touching walls, at any iteration, whatever the start."""
    kinds = ("buvc", "buffered")
    ctrls = ("double_integrator", "lloyd", "unicycle", "single_integrator")
    for seed in range(200):
        rc = (None, 1.5)[seed % 2]
        sc = _random_scenario(world, seed, kinds[seed % 2], ctrls[seed % 4], rc)
        result = run(sc)
        _check_safe(
            result,
            what=f"unsafe at seed {seed} ({sc.name}, {sc.cells.kind}, "
            f"{sc.controller.type}, {sc.obstacle_strategy}, r_c={rc})",
        )


@pytest.mark.parametrize("strategy", ["paper", "project"])
def test_boxed_in_robot_does_not_hang(strategy):
    """A robot exactly as wide as its room cannot move toward its centroid."""
    env = buvc.Environment(buvc.Polygon.rectangle(0, 0, 1, 1))
    team = buvc.Robots.make([[0.5, 0.5]], radius=0.5)
    sc = Scenario(
        "boxed",
        env,
        team,
        cells=CellSettings(),
        resolution=0.01,
        density=buvc.LinearDensity((1.0, 0.0), 0.0),
        obstacle_strategy=strategy,
        stop=StopSettings(tolerance=1e-6, max_iterations=10_000),
    )
    result = run(sc)
    assert result.iterations < 100
    np.testing.assert_allclose(result.final_positions, [[0.5, 0.5]], atol=1e-9)
    # The centroid (x = 2/3) stays out of reach: not converged to it.
    assert result.errors[-1][0] > 0.1
    if strategy == "paper":
        assert result.stalled and not result.converged


@pytest.mark.parametrize("strategy", ["paper", "project"])
def test_both_strategies_go_round_a_dent_and_a_hole(strategy):
    """Centroids behind a wall: each strategy reaches the far side, never touching it."""
    u = run(buvc.load("u-turn", [f"obstacle_strategy={strategy}"]))
    assert u.converged
    assert u.final_positions[1][0] > 3.2  # the lower robot is in the right arm
    assert u.substituted.any()  # its centroid was out of straight reach at first
    hole = run(buvc.load("hole-detour", [f"obstacle_strategy={strategy}"]))
    assert hole.converged
    assert np.all(hole.final_positions[:, 0] > 3.2)  # both went round the hole
    for r in (u, hole):
        assert r.clearances.min() > 0
        assert r.pair_gaps.min() > 0
