"""The vectorised safe step against the per-robot reference, on random worlds; and the
safety it promises: no disc crosses a wall or leaves its cell along the step."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import per_robot
from buvc import kernels
from buvc.cells.convex import convex_cells
from buvc.motion.safe import cast, cell_limits, safe_step, safe_steps
from buvc.world.boundary import Walls
from buvc.world.environment import Circle, Environment, Polygon
from helpers import WORLDS, random_team


def random_world(seed: int) -> Environment:
    """A 5 x 5 square, or a U, with up to four disc obstacles and a triangle."""
    rng = np.random.default_rng(seed)
    base = WORLDS["u"].region if seed % 3 == 0 else Polygon.rectangle(0, 0, 5, 5)
    obstacles = [
        Circle(tuple(rng.uniform(0.8, 4.2, 2)), float(rng.uniform(0.1, 0.5)))
        for _ in range(int(rng.integers(0, 5)))
    ]
    if seed % 2:
        c = rng.uniform(1.0, 4.0, 2)
        obstacles.append(Polygon(c + rng.uniform(-0.4, 0.4, (3, 2))))
    return Environment(base, tuple(obstacles))


def _case(seed: int, n: int):
    env = random_world(seed)
    team = random_team(seed, n, env, r_max=0.25)
    rng = np.random.default_rng(seed + 1)
    steps = rng.normal(0.0, 0.6, (n, 2))
    steps[rng.uniform(size=n) < 0.1] = 0.0  # some robots stand still
    cc = convex_cells(
        team.positions,
        team.radii,
        team.uncertainties,
        env.bounds,
        ranges=np.where(rng.uniform(size=n) < 0.5, rng.uniform(0.3, 2.0, n), np.inf),
    )
    return env, team, steps, cc


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 10_000), st.integers(1, 12), st.floats(0.0, 0.05))
def test_vectorised_step_equals_the_per_robot_step(seed, n, margin):
    env, team, steps, cc = _case(seed, n)
    out, cut = safe_steps(
        team.positions,
        steps,
        team.radii,
        env.walls,
        cc.vertices,
        cc.counts,
        cc.ranges,
        margin=margin,
    )
    for i in range(n):
        ref, ref_cut = per_robot.safe_step(
            team.positions[i],
            steps[i],
            float(team.radii[i]),
            env,
            cc.polygon(i),
            float(cc.ranges[i]),
            margin=margin,
        )
        np.testing.assert_allclose(out[i], ref, rtol=0, atol=1e-12, err_msg=f"robot {i}")
        if not np.allclose(ref, steps[i], rtol=0, atol=1e-12):
            assert cut[i] == ref_cut, i


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 8), st.integers(1, 40))
def test_ray_casts_of_many_robots_equal_one_at_a_time(seed, n, k):
    env = random_world(seed)
    team = random_team(seed, n, env, r_max=0.25)
    rng = np.random.default_rng(seed)
    ang = rng.uniform(0, 2 * np.pi, (n, k))
    u = np.stack([np.cos(ang), np.sin(ang)], axis=-1)
    got = cast(team.positions, u, team.radii, Walls.of(env))
    for i in range(n):
        ref = per_robot.ray_cast(team.positions[i], u[i], float(team.radii[i]), env)
        np.testing.assert_allclose(got[i], ref, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("seed", range(6))
def test_the_allowed_step_keeps_the_disc_clear_and_inside_its_cell(seed):
    """Independent check with shapely: sample points along each allowed path."""
    env, team, steps, cc = _case(seed, 10)
    out, _ = safe_steps(
        team.positions, steps, team.radii, env.walls, cc.vertices, cc.counts, cc.ranges, margin=1e-9
    )
    free = env.free_geometry
    for i in range(10):
        p = team.positions[i]
        path = shapely.LineString([p, p + out[i]]) if np.any(out[i]) else shapely.Point(p)
        # The swept disc stays in F (up to the polygonised circles' chord error).
        swept = path.buffer(team.radii[i] - 1e-3, quad_segs=32)
        assert free.buffer(1e-9).contains(swept), i
        if cc.counts[i] >= 3:
            cell = shapely.Polygon(cc.polygon(i)).buffer(1e-9)
            assert cell.contains(shapely.Point(p + out[i])), i
        if np.isfinite(cc.ranges[i]):
            assert np.hypot(*out[i]) <= cc.ranges[i] + 1e-9


def test_cell_limits_of_the_range_disc_about_another_centre():
    """A driver planning on estimates limits the true robot by the disc about its
    estimated position (the cell's generator)."""
    p = np.array([[0.0, 0.0]])
    step = np.array([[2.0, 0.0]])
    no_cell = np.zeros((1, 0, 2))
    t = cell_limits(
        p, step, no_cell, np.zeros(1, np.int64), np.array([1.0]), centres=np.array([[0.5, 0.0]])
    )
    assert t[0] == pytest.approx(0.75)  # stops at x = 1.5, on the disc about (0.5, 0)


def test_one_robot_wrappers_match():
    env = WORLDS["obstacles"]
    step, cut = safe_step(np.array([2.5, 1.5]), np.array([0.0, 2.0]), 0.2, env, np.zeros((0, 2)))
    # Straight up into the disc obstacle at (2.5, 3.0) of radius 0.6: stop at y = 2.2.
    assert cut and step[1] == pytest.approx(0.7 - 1e-9, abs=1e-9)


@pytest.mark.skipif(kernels.compiled_kernels() is None, reason="compiled kernels not built")
@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 8), st.integers(1, 40))
def test_compiled_ray_casts_equal_the_numpy_ones_exactly(seed, n, k):
    """Element by element the same operations: the same numbers, also from inside a
    wall and on a rim (starts anywhere in the box, any radius)."""
    env = random_world(seed)
    rng = np.random.default_rng(seed)
    p = rng.uniform(-0.5, 5.5, (n, 2))
    ang = rng.uniform(0, 2 * np.pi, (n, k))
    u = np.stack([np.cos(ang), np.sin(ang)], axis=-1)
    radius = rng.uniform(0.0, 0.5, n)
    walls = Walls.of(env)
    fast = kernels.compiled_kernels().cast(p, u, radius, walls)
    np.testing.assert_array_equal(fast, kernels.numpy_kernels().cast(p, u, radius, walls))
