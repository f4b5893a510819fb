"""Reachability and the ``project`` strategy for all robots at once, against the per-robot
reference on random worlds; the dispatch sends only unreachable centroids to a strategy."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import buvc
import per_robot
from buvc.cells.convex import convex_cells
from buvc.core import iteration as core
from buvc.motion.strategies import project_targets, reachable_all
from helpers import random_team
from test_motion import random_world


def _case(seed: int, n: int):
    env = random_world(seed)
    team = random_team(seed, n, env, r_max=0.25)
    rng = np.random.default_rng(seed + 2)
    # Far goals, so that many cross an obstacle or the U's dent.
    goals = rng.uniform(0.2, 4.8, (n, 2))
    cc = convex_cells(
        team.positions,
        team.radii,
        team.uncertainties,
        env.bounds,
        ranges=np.where(rng.uniform(size=n) < 0.5, rng.uniform(0.5, 3.0, n), np.inf),
    )
    return env, team, goals, cc


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10_000), st.integers(1, 10))
def test_reachability_of_all_robots_equals_one_at_a_time(seed, n):
    env, team, goals, _ = _case(seed, n)
    got = reachable_all(team.positions, goals, team.radii, env)
    ref = [
        per_robot.reachable(team.positions[i], goals[i], float(team.radii[i]), env)
        for i in range(n)
    ]
    assert got.tolist() == ref


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10_000), st.integers(1, 8))
def test_project_targets_of_all_robots_equal_one_at_a_time(seed, n):
    env, team, goals, cc = _case(seed, n)
    far = ~reachable_all(team.positions, goals, team.radii, env)
    rows = np.flatnonzero(far)
    got = project_targets(
        team.positions[rows],
        goals[rows],
        team.radii[rows],
        env,
        cc.vertices[rows],
        cc.counts[rows],
        cc.ranges[rows],
    )
    for k, i in enumerate(rows):
        ref = per_robot.project_target(
            team.positions[i],
            goals[i],
            float(team.radii[i]),
            env,
            cc.polygon(i),
            float(cc.ranges[i]),
        )
        # Same search, same arithmetic up to rounding: the same point, or (where two
        # directions tie to rounding) one equally close to the goal.
        d_got = np.hypot(*(got[k] - goals[i]))
        d_ref = np.hypot(*(ref - goals[i]))
        assert abs(d_got - d_ref) <= 1e-9, (i, got[k], ref)


def test_only_unreachable_centroids_get_a_substitute():
    sc = buvc.load("u-turn", ["grid.resolution=0.05"])
    eng = buvc.make_engine(sc)
    part = eng.partition(sc.robots, sc.cells)
    p = sc.robots.positions
    radii = sc.robots.radii + core.wall_margin(sc)
    ok = reachable_all(p, part.centroids, radii, sc.environment)
    assert not ok.all()
    for strategy in ("project", "paper"):
        targets, subst = core.choose_targets(sc.replace(obstacle_strategy=strategy), part, p, p)
        # A reachable centroid is the target itself; only the others may get a
        # substitute (Algorithm 1 keeps the centroid away from an obstacle's band).
        np.testing.assert_array_equal(targets[ok], part.centroids[ok])
        assert not subst[ok].any()
        if strategy == "project":
            assert subst.tolist() == (~ok).tolist()
            # Every substitute is reachable straight and safely.
            assert reachable_all(p[~ok], targets[~ok], radii[~ok] - 1e-9, sc.environment).all()


def test_a_gain_the_controller_never_reads_is_an_error(tmp_path):
    import pytest

    from buvc.errors import ScenarioError

    path = tmp_path / "uni.yaml"
    path.write_text(
        "domain: {rectangle: [0, 0, 5, 5]}\nrobots: {positions: [[1, 1], [3, 3]]}\n"
        "controller: {type: unicycle, kp: 2.0}\n"
    )
    with pytest.raises(ScenarioError, match=r"controller\.kp.*not used by a unicycle"):
        buvc.load(path)
    # Switching a file's controller by an override keeps its other gains: no error.
    assert buvc.load("paper-2", ["controller.type=unicycle"]).controller.type == "unicycle"
    for name in ("turtlebot-cvt", "turtlebot-buvc", "turtlebot-buvc-obstacle", "turtlebot-room"):
        assert buvc.load(name).controller.type == "unicycle"
