"""Algorithm 1 as the paper's listing gives it: a virtual centroid only for a robot in an
obstacle's band whose centroid is hidden behind an obstacle; checked from metrics.json."""

from __future__ import annotations

import json

import numpy as np
import pytest
import shapely
import yaml

import buvc
from buvc.motion.virtual_centroid import virtual_centroid
from buvc.sim import run
from buvc.world.environment import Circle, Environment, Polygon

WALL = Environment(Polygon.rectangle(0, 0, 5, 5), (Polygon.rectangle(1.0, 2.4, 4.0, 2.75),))

UNDER_A_WALL = """
name: under-a-wall
domain: {rectangle: [0.0, 0.0, 5.0, 5.0]}
obstacles: [{rectangle: [1.0, 2.4, 4.0, 2.75]}]
density: {gaussian: {center: [2.5, 3.8], a: 1.0, b: 1.0, delta: 1.0}}
robots:
  defaults: {radius: 0.2, uncertainty: 0.5}
  positions: [[2.8, 2.1], [0.5, 0.5]]
cells: {kind: buvc, visibility: %s}
grid: {resolution: 0.02}
controller: {type: double_integrator, kp: 1.0, kd: 0.95, dt: 0.25, max_speed: 1.0}
obstacle_strategy: %s
stop: {tolerance: 5.0e-3, max_iterations: 800}
"""


def load_text(text: str):
    return buvc.load(yaml.safe_load(text))


def test_a_hidden_centroid_behind_an_obstacle_is_substituted():
    p = np.array([[2.5, 2.1], [0.5, 0.5]])  # 0.3 below the wall: in its band (0.2 + 0.3)
    behind = np.array([2.5, 3.5])
    moving = p - [[0.1, 0.0], [0.0, 0.0]]  # moving right: line 10, along the wall
    choice = virtual_centroid(0, p, moving, behind, 0.2, WALL, 0.3)
    assert choice.part >= 1 and choice.line == 10
    np.testing.assert_allclose(choice.target, [2.8, 2.1])
    # Standing still (a motion perpendicular to the wall): line 9, toward the nearest robot.
    still = virtual_centroid(0, p, p, behind, 0.2, WALL, 0.3)
    assert still.line == 9
    np.testing.assert_allclose(still.target - p[0], 0.3 * (p[1] - p[0]) / np.hypot(*(p[1] - p[0])))
    # Alone, line 9 is undefined: the robot heads for its centroid.
    assert virtual_centroid(0, p[:1], p[:1], behind, 0.2, WALL, 0.3).part == -1


def test_a_visible_centroid_is_never_substituted_however_close_the_wall():
    rng = np.random.default_rng(4)
    for gap in (0.2, 0.201, 0.25, 0.3, 0.45):
        p = np.array([[2.5, 2.4 - gap], [0.5, 0.5]])
        for c in rng.uniform([0.0, 0.0], [5.0, 2.39], (40, 2)):  # all below the wall: visible
            assert virtual_centroid(0, p, p, c, 0.2, WALL, 0.3).part == -1
        # Under the wall's corner: visible, although the body cannot reach it.
        assert virtual_centroid(0, p, p, np.array([0.95, 2.38]), 0.2, WALL, 0.3).part == -1


def test_the_outer_wall_is_no_obstacle_a_convex_room_never_substitutes():
    sc = load_text(
        UNDER_A_WALL.replace("obstacles: [{rectangle: [1.0, 2.4, 4.0, 2.75]}]", "obstacles: []")
        % ("false", "paper")
    )
    result = run(sc)
    assert result.converged and not result.substituted.any()
    assert not result.hidden_areas.any()
    # Pressed against the outer wall, with the centroid anywhere: no virtual centroid.
    env = Environment(Polygon.rectangle(0, 0, 5, 5))
    p = np.array([[0.21, 2.5], [4.0, 4.0]])
    for c in ([0.05, 4.9], [0.1, 0.1], [4.9, 2.5]):
        assert virtual_centroid(0, p, p, np.array(c), 0.2, env, 0.3).part == -1


@pytest.mark.parametrize(("visibility", "strategy"), [("true", "paper"), ("false", "paper-body")])
def test_the_robot_under_a_wall_converges(visibility, strategy):
    result = run(load_text(UNDER_A_WALL % (visibility, strategy)))
    assert result.converged, result.outcome()
    assert result.clearances.min() >= 0 and result.pair_gaps.min() >= 0


def test_the_robot_under_a_wall_does_not_cycle_with_the_paper_strategy():
    # Cells of Sec. 4.1 (hidden points kept): Algorithm 1 walks the robot along the wall
    # until its centroid is visible. It then rests where that centroid is closer than
    # r_i to the wall (out of the body's reach, which the paper's test does not look
    # at): no cycling between two places (the old toward-centroid fallback did, 800
    # iterations between x = 2.72 and 2.92).
    result = run(load_text(UNDER_A_WALL % ("false", "paper")))
    assert result.substituted[:, 0].any() and not result.substituted[-20:].any()
    tail = result.positions[-20:, 0]
    assert np.ptp(tail, axis=0).max() < 1e-6, tail


def _check_from_metrics(metrics: dict, env: Environment) -> tuple[int, float]:
    """Every substitution in ``metrics.json`` meets Algorithm 1's condition: the robot
    within r_i + delta of an obstacle or hole (not the outer ring), its centroid hidden
    (the segment crosses an obstacle or a hole); the target delta away. Independent of
    the module: shapely geometry of the obstacles and holes. Returns the count and the
    largest hidden share of a cell."""
    series = metrics["series"]
    p_all = np.array(metrics["trajectories"])
    c_all = np.array(series["centroids"])
    t_all = np.array(metrics["targets"])
    sub = np.array(series["substituted"], bool)
    hidden = np.array(series["hidden_area"])
    area = np.array(series["area"])
    radii = np.array(metrics["radii"]) + metrics["wall_margin"]
    delta = metrics["obstacle_step"]
    solids = [o.to_shapely(256) for o in env.obstacles]
    solids += [shapely.Polygon(h) for h in env.region.holes]
    blocked = shapely.union_all(solids)
    inner = blocked.buffer(-1e-9)
    for k, i in zip(*np.nonzero(sub), strict=True):
        p, c, t = p_all[k, i], c_all[k, i], t_all[k, i]
        assert blocked.distance(shapely.Point(p)) <= radii[i] + delta + 1e-3, (k, i)
        assert shapely.LineString([p, c]).intersects(inner), (k, i, "visible centroid")
        assert np.hypot(*(t - p)) == pytest.approx(delta, rel=1e-9)
    whole = area + (hidden if metrics["visibility"] else 0.0)
    share = np.where(whole > 1e-9, hidden / np.maximum(whole, 1e-12), 0.0)
    return int(sub.sum()), float(share.max())


@pytest.mark.parametrize(
    ("name", "extra"),
    [
        ("paper-wall", []),
        ("hole-detour", []),
        ("turtlebot-buvc-obstacle", ["cells.visibility=false"]),
    ],
)
def test_substitutions_in_the_non_convex_built_ins_meet_the_papers_condition(name, extra, tmp_path):
    sc = buvc.load(name, ["obstacle_strategy=paper", "grid.resolution=0.02", *extra])
    result = run(sc)
    result.save(tmp_path)
    metrics = json.loads((tmp_path / "metrics.json").read_text())
    metrics["visibility"] = sc.cells.visibility
    count, share = _check_from_metrics(metrics, sc.environment)
    assert count > 0, name  # virtual centroids in the run
    assert share > 0.01, name  # hidden parts above 1 % of a cell
    assert result.clearances.min() >= 0 and result.pair_gaps.min() >= 0


def test_hidden_area_series_against_the_exact_engine():
    sc = buvc.load("paper-wall", ["grid.resolution=0.02", "stop.max_iterations=2"])
    result = run(sc)
    from buvc.engines.exact import ExactEngine
    from buvc.motion.virtual_centroid import hidden_areas

    exact = ExactEngine(sc.environment, sc.density)
    robots = sc.robots.with_positions(result.positions[0])
    ref = hidden_areas(exact, robots, sc.cells)
    np.testing.assert_allclose(result.hidden_areas[0], ref, atol=0.02 * ref.max() + 0.01)
    assert ref.max() > 0.1


def test_a_disc_centroid_seen_past_its_rim_is_visible():
    env = Environment(Polygon.rectangle(0, 0, 4, 4), (Circle((2.0, 2.0), 1.0),))
    p = np.array([[0.75, 2.0], [0.5, 0.5]])
    # Past the tangent from p (53 degrees up): visible, although the body would graze it.
    assert virtual_centroid(0, p, p, np.array([1.5, 3.3]), 0.2, env, 0.3).part == -1
    assert virtual_centroid(0, p, p, np.array([3.5, 2.0]), 0.2, env, 0.3).part == 1
