"""Algorithm 1 as written: a virtual centroid only on the blocking obstacle's band,
a step tangent to that obstacle; centroids behind the wall of paper-wall."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

import buvc
from buvc.motion.virtual_centroid import hidden_areas, virtual_centroid
from buvc.sim import run
from buvc.world.environment import Circle, Environment, Polygon

SAMPLES = 600  # points along p -> c for the independent blocking test


def _parts(env):
    """The boundary's pieces, independently of the module: rings and circles."""
    rings = list(env.region.rings)
    for o in env.obstacles:
        if isinstance(o, Polygon):
            rings.extend(o.rings)
    parts = [("ring", shapely.LinearRing(r)) for r in rings]
    parts += [("circle", o) for o in env.obstacles if isinstance(o, Circle)]
    return parts


def _distance(part, pts):
    kind, g = part
    if kind == "ring":
        return shapely.distance(g, shapely.points(pts))
    return np.abs(np.hypot(*(pts - np.asarray(g.center)).T) - g.radius)


def _nearest(part, p):
    kind, g = part
    if kind == "ring":
        q = shapely.get_coordinates(shapely.shortest_line(shapely.Point(p), g))[1]
    else:
        off = p - np.asarray(g.center)
        q = np.asarray(g.center) + off / np.hypot(*off) * g.radius
    return q, float(np.hypot(*(p - q)))


def _blocker(parts, p, c, r):
    """The piece a disc of radius ``r`` swept along ``p -> c`` meets first, by sampling."""
    pts = p + np.linspace(0, 1, SAMPLES)[:, None] * (c - p)
    first = []
    for part in parts:
        hit = np.flatnonzero(_distance(part, pts) < r)
        first.append(hit[0] if len(hit) else SAMPLES)
    k = int(np.argmin(first))
    return (k, first[k]) if first[k] < SAMPLES else (None, SAMPLES)


def _settings(sc):
    delta = sc.obstacle_step or 0.05 * sc.environment.size
    margin = 1e-3 * sc.environment.size  # the wall margin the run keeps (buvc.sim)
    return delta, margin


@pytest.fixture(scope="module")
def runs():
    names = ("paper-wall", "hole-detour", "u-turn")
    return {n: run(buvc.load(n, ["obstacle_strategy=paper"])) for n in names}


@pytest.mark.parametrize("name", ["paper-wall", "hole-detour", "u-turn"])
def test_virtual_centroid_only_on_the_blockers_band_and_tangent_to_it(runs, name):
    result = runs[name]
    sc = result.scenario
    delta, margin = _settings(sc)
    parts = _parts(sc.environment)
    used = 0
    for k in range(result.iterations + 1):
        p_all, c_all, t_all = result.positions[k], result.centroids[k], result.targets[k]
        for i in range(sc.robots.n):
            p, c, t = p_all[i], c_all[i], t_all[i]
            r = sc.robots.radii[i] + margin
            if not result.substituted[k, i]:
                continue
            used += 1
            blocker, _ = _blocker(parts, p, c, r + 1e-6)
            assert blocker is not None, (name, k, i, "virtual centroid but c_i reachable")
            q, dist = _nearest(parts[blocker], p)
            # On the band: within r_i plus one step of the obstacle that blocks c_i.
            assert dist <= r + delta + 1e-9, (name, k, i, dist)
            step = t - p
            assert np.hypot(*step) == pytest.approx(delta, rel=1e-9)
            # Tangent to that obstacle: no component along its normal at the nearest point.
            normal = (p - q) / dist
            assert abs(step @ normal) <= 1e-6 * delta, (name, k, i, step @ normal)
    assert used > 0, name


@pytest.mark.parametrize("name", ["paper-wall", "hole-detour"])
def test_off_the_band_the_robot_heads_for_its_centroid(runs, name):
    result = runs[name]
    sc = result.scenario
    delta, margin = _settings(sc)
    parts = _parts(sc.environment)
    env_geom = sc.environment.free_geometry.boundary
    for k in range(result.iterations + 1):
        for i in range(sc.robots.n):
            if result.substituted[k, i]:
                continue
            p, c = result.positions[k, i], result.centroids[k, i]
            r = sc.robots.radii[i] + margin - 1e-3
            if env_geom.distance(shapely.LineString([p, c])) >= r:
                continue  # nothing within r of the straight path: not blocked
            blocker, _ = _blocker(parts, p, c, r)
            if blocker is not None:  # clearly blocked, yet the centroid was pursued
                assert _nearest(parts[blocker], p)[1] > sc.robots.radii[i] + margin + delta - 1e-3
            np.testing.assert_allclose(result.targets[k, i], c)


def test_paper_wall_puts_centroids_behind_the_wall(runs):
    result = runs["paper-wall"]
    sc = result.scenario
    assert result.converged
    assert np.all(result.clearances >= 0) and np.all(result.pair_gaps >= 0)
    # Virtual centroids were needed, by more than one robot.
    assert result.substituted.sum() >= 10
    assert result.substituted.any(axis=0).sum() >= 2
    # The cells start with points hidden behind the wall (S_i is not empty).
    hidden = hidden_areas(result.engine, sc.robots, sc.cells)
    assert hidden.sum() > 0.1
    assert (hidden > 1e-3).sum() >= 2


def test_sense_follows_own_motion_then_nearest_robot():
    env = Environment(Polygon.rectangle(0, 0, 4, 4), (Circle((2.0, 2.0), 1.0),))
    c = np.array([3.5, 2.0])
    p = np.array([[0.75, 2.0], [0.75, 0.5]])
    # Own motion with a downward component: the step goes down the tangent.
    down = virtual_centroid(0, p, p + [[-0.1, 0.05], [0, 0]], c, 0.2, env, 0.3)
    np.testing.assert_allclose(down.target, [0.75, 1.7])
    # Own motion straight at the disc (perpendicular): the nearest robot's motion decides.
    prev = p + [[-0.1, 0.0], [0.0, -0.1]]
    np.testing.assert_allclose(virtual_centroid(0, p, prev, c, 0.2, env, 0.3).target, [0.75, 2.3])
    # Neither gives a sense: toward the centroid's side (here none: +tangent).
    still = virtual_centroid(0, p, p, c, 0.2, env, 0.3)
    assert abs(still.target[0] - 0.75) < 1e-12 and abs(still.target[1] - 2.0) == pytest.approx(0.3)
