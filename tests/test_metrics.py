"""Metrics against brute force."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial import cKDTree

from buvc.config.scenario import CellSettings
from buvc.core.metrics import clearances, coverage_cost, min_pair_gap
from buvc.engines.grid import GridEngine
from buvc.world.density import GaussianDensity
from helpers import WORLDS, random_team

ENG = GridEngine.build(WORLDS["obstacles"], GaussianDensity((3.5, 3.5)), 0.02)


@pytest.mark.parametrize("seed", range(5))
@pytest.mark.parametrize("rc", [None, 1.5])
def test_coverage_cost_is_the_capped_nearest_robot_cost(seed, rc):
    team = random_team(seed, 7, ENG.environment)
    cells = CellSettings(kind="buvc", communication_range=rc)
    xs = ENG.x0 + (np.arange(ENG.nx) + 0.5) * ENG.h
    ys = ENG.y0 + (np.arange(ENG.ny) + 0.5) * ENG.h
    X, Y = np.meshgrid(xs, ys)
    q = np.stack([X[ENG.free], Y[ENG.free]], 1)
    d, i = cKDTree(team.positions).query(q)
    d2 = d**2
    ranges = cells.ranges(team)
    if ranges is not None:
        d2 = np.minimum(d2, ranges[i] ** 2)
    rho = GaussianDensity((3.5, 3.5))(q[:, 0], q[:, 1])
    expect = float((rho * d2).sum() * ENG.h**2)
    assert coverage_cost(ENG, team, cells) == pytest.approx(expect, rel=1e-6)


def test_pair_gap_and_clearance_brute_force():
    rng = np.random.default_rng(0)
    p = rng.uniform(0, 5, (200, 2))
    r = rng.uniform(0, 0.1, 200)
    d = np.hypot(*(p[:, None] - p[None]).transpose(2, 0, 1)) - r[:, None] - r[None]
    assert min_pair_gap(p, r) == pytest.approx(d[np.triu_indices(200, 1)].min())
    env = WORLDS["obstacles"]
    c = clearances(np.array([[1.0, 1.0], [2.5, 3.8]]), np.array([0.1, 0.1]), env)
    # (1, 1): nearest wall 1 away; (2.5, 3.8): 0.2 above the disc of radius 0.6 at (2.5, 3).
    np.testing.assert_allclose(c, [0.9, 0.1], atol=1e-12)


@pytest.mark.parametrize("visibility", [True, False])
def test_metrics_json_centroids_and_hidden_area(tmp_path, visibility):
    """The series ``centroids`` (K, n, 2) and ``hidden_area`` (K, n) in metrics.json:
    the run's cells' centroids, and each cell's hidden part recomputed here by two
    partitions of the exact engine (visibility off minus on)."""
    import json
    from dataclasses import replace

    import buvc
    from buvc.engines.exact import ExactEngine
    from buvc.sim import run

    vis = "true" if visibility else "false"
    sc = buvc.load(
        "paper-wall", [f"cells.visibility={vis}", "grid.resolution=0.02", "stop.max_iterations=3"]
    )
    result = run(sc)
    result.save(tmp_path)
    m = json.loads((tmp_path / "metrics.json").read_text())
    cent, hidden = np.array(m["series"]["centroids"]), np.array(m["series"]["hidden_area"])
    k, n = len(m["trajectories"]), sc.robots.n
    assert cent.shape == (k, n, 2) and hidden.shape == (k, n)
    np.testing.assert_allclose(cent, result.centroids)
    exact = ExactEngine(sc.environment, sc.density)
    robots = sc.robots.with_positions(np.array(m["trajectories"][0]))
    whole = exact.partition(robots, replace(sc.cells, visibility=False)).areas
    seen = exact.partition(robots, replace(sc.cells, visibility=True)).areas
    np.testing.assert_allclose(hidden[0], whole - seen, atol=0.05)
    assert (whole - seen).max() > 0.1
    # A convex room without obstacles: nothing is ever hidden.
    room = buvc.load("paper-2", ["grid.resolution=0.05", "stop.max_iterations=2"])
    assert not run(room).hidden_areas.any()
