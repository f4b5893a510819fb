"""Per-robot communication ranges r_c,i: the neighbour relation (mutual hearing),
the safe cell range (the team's smallest r_c), and safety of the cells."""

from __future__ import annotations

import numpy as np
import pytest
import shapely

import buvc
from buvc.cells.convex import convex_cells
from buvc.config.scenario import CellSettings, Scenario
from buvc.engines.protocol import make_engine
from buvc.sim import run
from buvc.world.robots import Robots
from helpers import SQUARE, random_team


def _team(seed, n=9):
    team = random_team(seed, n, SQUARE, r_max=0.2)
    rc = np.random.default_rng(seed + 100).uniform(0.8, 3.0, n)
    return Robots(team.positions, team.radii, team.uncertainties, rc)


def _brute_cell(team, i, rho):
    """Robot i's cell from the definition: the box, every mutual-range pair's
    half-plane, the range disc (shapely, independent of buvc.cells.convex)."""
    p, r, lam, rc = team.positions, team.radii, team.uncertainties, team.communication_ranges
    cell = shapely.box(0, 0, 5, 5)
    big = 20.0
    for j in range(team.n):
        d = float(np.hypot(*(p[j] - p[i])))
        if j == i or d > min(rc[i], rc[j]):
            continue
        u = (p[j] - p[i]) / d
        t = (1 + (lam[i] - lam[j]) / 2) * (d - r[i] - r[j]) / 2
        base = p[i] + t * u
        w = np.array([-u[1], u[0]])
        cell = cell.intersection(
            shapely.Polygon(
                [base + big * w, base - big * w, base - big * w - big * u, base + big * w - big * u]
            )
        )
    return cell.intersection(shapely.Point(p[i]).buffer(rho, quad_segs=256))


@pytest.mark.parametrize("seed", range(8))
def test_cells_match_the_definition_and_stay_apart(seed):
    team = _team(seed)
    cells = CellSettings(kind="buvc")
    rho = cells.ranges(team)
    # The safe default: the team's smallest range, rho_i = min_k r_c,k / 2 - r_i.
    np.testing.assert_allclose(rho, np.maximum(team.communication_ranges.min() / 2 - team.radii, 0))
    cc = convex_cells(
        team.positions, team.radii, team.uncertainties, (0, 0, 5, 5), cells.link_ranges(team), rho
    )
    shapes = []
    for i in range(team.n):
        ours = shapely.Polygon(cc.polygon(i)).intersection(
            shapely.Point(team.positions[i]).buffer(rho[i], quad_segs=256)
        )
        brute = _brute_cell(team, i, rho[i])
        assert ours.symmetric_difference(brute).area < 1e-6 * max(brute.area, 1e-3), (seed, i)
        shapes.append(brute)
    # Safety: any two cells, neighbours or not, are r_i + r_j apart.
    for i in range(team.n):
        for j in range(i + 1, team.n):
            if shapes[i].is_empty or shapes[j].is_empty:
                continue
            gap = shapes[i].distance(shapes[j])
            assert gap >= team.radii[i] + team.radii[j] - 1e-6, (seed, i, j, gap)


def test_a_robot_heard_one_way_is_no_neighbour():
    # Robot 1 hears robot 0 (D = 1.5 <= r_c,0 = 3) but 0 does not hear 1 (r_c,1 = 1).
    # A cell range of 1.0 (set, not the default) would let their half-plane (0.55
    # from each) cut both cells if they were neighbours.
    team = Robots([[1.0, 2.5], [2.5, 2.5]], 0.2, 0.5, [3.0, 1.0])
    cells = CellSettings(kind="buvc", cell_range=1.0)
    sc = Scenario("x", SQUARE, team, cells=cells, resolution=0.02)
    for engine in ("grid", "exact"):
        part = make_engine(sc, engine).partition(team, sc.cells)
        assert tuple(part.neighbors) == ((), ()), engine
        assert part.areas[0] == pytest.approx(np.pi, rel=0.02), engine  # the whole disc
    both = Robots(team.positions, 0.2, 0.5, [3.0, 2.0])
    sc2 = sc.replace(robots=both)
    for engine in ("grid", "exact"):
        part = make_engine(sc2, engine).partition(both, sc2.cells)
        assert tuple(part.neighbors) == ((1,), (0,)), engine
        assert part.areas[0] < 0.9 * np.pi, engine


def test_scenario_key_and_run(tmp_path):
    sc = buvc.load(
        {
            "domain": {"rectangle": [0, 0, 5, 5]},
            "cells": {"kind": "buvc", "communication_range": 2.0},
            "robots": {
                "defaults": {"radius": 0.2, "uncertainty": 0.5},
                "list": [
                    {"position": [0.4, 1.0], "communication_range": 3.0},
                    {"position": [1.0, 0.5], "communication_range": 1.2},
                    {"position": [2.0, 1.0]},
                    {"position": [2.5, 2.0]},
                    {"position": [3.0, 0.5], "communication_range": 2.5},
                ],
            },
            "grid": {"resolution": 0.02},
            "controller": {"dt": 0.25},
            "stop": {"tolerance": 5e-3, "max_iterations": 600},
        }
    )
    # A robot without its own range takes the cells' one.
    np.testing.assert_allclose(sc.cells.link_ranges(sc.robots), [3.0, 1.2, 2.0, 2.0, 2.5])
    np.testing.assert_allclose(sc.cells.ranges(sc.robots), 1.2 / 2 - 0.2)
    result = run(sc)
    assert result.converged
    assert result.pair_gaps.min() >= 0 and result.clearances.min() >= 0
    with pytest.raises(buvc.ScenarioError, match="communication_range"):
        buvc.load(
            {
                "domain": {"rectangle": [0, 0, 5, 5]},
                "robots": {"list": [{"position": [1, 1], "communication_range": -1}]},
            }
        )


def test_the_distributed_runtime_refuses_per_robot_ranges(tmp_path):
    from buvc.runtime.world import World

    sc = buvc.load(
        {
            "domain": {"rectangle": [0, 0, 5, 5]},
            "grid": {"resolution": 0.1},
            "robots": {"defaults": {"communication_range": 2.0}, "positions": [[1, 1], [3, 3]]},
        }
    )
    with pytest.raises(buvc.ScenarioError, match="per-robot ranges"):
        World(sc)
    path = tmp_path / "ranges.yaml"
    path.write_text(
        "domain: {rectangle: [0, 0, 5, 5]}\ngrid: {resolution: 0.1}\n"
        "robots: {defaults: {communication_range: 2.0}, positions: [[1, 1], [3, 3]]}\n"
    )
    from buvc.cli import main

    assert main(["swarm", str(path), "--local"]) == 2
