"""Whole distributed runs in memory: equal to the centralized simulation without faults;
safe and convergent with loss and delay; re-covering after a crash; admitting a joiner.

Grid resolution 0.02 (250 x 250) for speed, the same for both sides of each comparison.
Iteration counts are printed (``pytest -s``) for the record.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

import buvc
from buvc.runtime.inmemory import run_inmemory
from buvc.runtime.world import SwarmResult

COARSE = ["grid.resolution=0.02"]


@pytest.fixture(scope="module")
def paper6():
    sc = buvc.load("paper-6", COARSE)
    eng = buvc.make_engine(sc)
    return sc, eng, buvc.run(sc, engine=eng), run_inmemory(sc, engine=eng)


def _within_tolerance(sc, eng, run) -> np.ndarray:
    """Each robot's distance to the target buvc's own partition gives it at the end (an
    independent computation of the world's per-robot convergence test)."""
    from buvc.core.iteration import choose_targets

    p = run.final_positions
    robots = buvc.Robots(p, sc.robots.radii, sc.robots.uncertainties)
    part = eng.partition(robots, sc.cells)
    targets, _ = choose_targets(sc.replace(robots=robots), part, p, run.positions[-2])
    return np.hypot(*(p - targets).T)


def _same_run(central, distributed, sc, eng, atol):
    # Step for step the centralized run; the world stops only once *every* robot is
    # within tolerance of its target (buvc run: the mean), so it may go on a little.
    m = len(central.positions)
    assert distributed.iterations >= central.iterations
    np.testing.assert_allclose(distributed.positions[:m], central.positions, rtol=0, atol=atol)
    errors = _within_tolerance(sc, eng, distributed)
    if distributed.converged:
        assert central.converged
        assert errors.max() < sc.stop.tolerance, errors
    elif central.converged:  # out of iterations with a robot still above tolerance
        assert distributed.iterations == sc.stop.max_iterations
        assert errors.max() >= sc.stop.tolerance
    if central.converged:
        assert central.target_errors[-1].max() > sc.stop.tolerance  # buvc run: the mean only


def test_paper3_distributed_equals_centralized():
    # paper-3 needs ~1300 iterations; the first 250 exercise the same code (the full run
    # was checked to agree exactly as well).
    sc = buvc.load("paper-3", [*COARSE, "stop.max_iterations=250"])
    eng = buvc.make_engine(sc)
    central, distributed = buvc.run(sc, engine=eng), run_inmemory(sc, engine=eng)
    _same_run(central, distributed, sc, eng, atol=0.0)


def test_paper6_distributed_equals_centralized(paper6):
    sc, eng, central, distributed = paper6
    assert central.converged
    _same_run(central, distributed, sc, eng, atol=0.0)  # bit for bit
    print(
        f"\npaper-6 without faults: {distributed.iterations} iterations "
        f"(centralized {central.iterations}: its mean error was below tolerance, "
        f"the largest {central.target_errors[-1].max():.4f})"
    )


def test_metrics_json_has_the_run_layout(paper6, tmp_path):
    _, _, central, distributed = paper6
    assert isinstance(distributed, buvc.RunResult)
    distributed.save(tmp_path)
    m = json.loads(
        (tmp_path / "metrics.json").read_text(),
        parse_constant=lambda c: pytest.fail(f"non-JSON constant {c}"),
    )
    ref = central.metrics()
    assert set(ref) <= set(m) and set(ref["series"]) == set(m["series"])
    assert set(ref["summary"]) <= set(m["summary"])
    assert m["summary"]["iterations"] == distributed.iterations >= ref["summary"]["iterations"]
    k = len(ref["trajectories"])
    np.testing.assert_allclose(np.array(m["trajectories"])[:k], ref["trajectories"], atol=1e-12)
    assert (tmp_path / "summary.md").is_file()


def test_loss_and_delay_keep_robots_apart_and_still_converge(paper6):
    sc, eng, _, clean = paper6
    faulty = run_inmemory(sc, drop=0.3, delay=(0, 3), seed=1, engine=eng)
    assert faulty.converged
    assert np.all(faulty.pair_gaps >= 0), faulty.pair_gaps.min()
    assert np.all(faulty.clearances >= 0)
    assert faulty.messages["dropped"] > 0.25 * (
        faulty.messages["dropped"] + faulty.messages["delivered"]
    )
    # Every robot (not the mean) within tolerance of its true target takes longer when
    # a third of the states are lost: each small late move shifts a neighbour's target.
    assert faulty.iterations < 3 * clean.iterations
    final = np.abs(faulty.final_positions - clean.final_positions).max()
    print(
        f"\npaper-6, 30 % loss, delay 0-3 steps: {faulty.iterations} iterations "
        f"(no faults: {clean.iterations}); final positions within {final:.3f}"
    )


def _small(n_positions, rc=2.8):
    return buvc.load(
        {
            "name": "small",
            "domain": {"rectangle": [0, 0, 3, 3]},
            "robots": {"defaults": {"radius": 0.15, "uncertainty": 0.5}, "positions": n_positions},
            "cells": {"kind": "buvc", "communication_range": rc},  # cell range 1.25
            "grid": {"resolution": 0.03},
            "stop": {"tolerance": 3.0e-3, "max_iterations": 600},
        }
    )


def _uncovered(engine, positions, reach):
    """Free grid points farther than ``reach`` from every robot present."""
    xs = engine.x0 + (np.arange(engine.nx) + 0.5) * engine.h
    ys = engine.y0 + (np.arange(engine.ny) + 0.5) * engine.h
    X, Y = np.meshgrid(xs, ys)
    pts = np.column_stack([X[engine.free], Y[engine.free]])
    p = positions[~np.isnan(positions[:, 0])]
    d = np.hypot(*(pts[:, None, :] - p[None]).transpose(2, 0, 1)).min(axis=1)
    return int(np.count_nonzero(d > reach))


def test_survivors_recover_a_crashed_robots_region():
    sc = _small([[0.5, 0.5], [1.5, 0.5], [2.5, 0.5], [0.5, 2.5], [1.5, 2.5], [2.5, 2.5]])
    eng = buvc.make_engine(sc)
    reach = float(sc.cells.ranges(sc.robots)[0])
    clean = run_inmemory(sc, engine=eng)
    run = run_inmemory(sc, kills=[(0, 3.0)], engine=eng)
    assert isinstance(run, SwarmResult)
    removed = [e for e in run.events if "robot 0 removed" in e]
    assert removed, run.events
    k = int(removed[0].split(":")[0][2:])
    assert not run.alive[k + 1, 0] and run.alive[k + 1, 1:].all()
    assert _uncovered(eng, run.positions[k + 1], reach) > 0  # a hole right after the crash
    assert run.converged and _uncovered(eng, run.positions[-1], reach) == 0
    assert np.all(run.pair_gaps >= 0)
    s = run.summary()
    assert s["alive"] == [1, 2, 3, 4, 5] and s["areas"][0] == 0.0
    print(
        f"\ncrash of robot 0 at t = 3 s: {run.iterations} iterations (no crash: {clean.iterations})"
    )


@pytest.mark.parametrize("faults", [{}, {"drop": 0.3, "delay": (0, 3)}], ids=["clean", "lossy"])
def test_a_joining_robot_gets_a_cell_and_nobody_collides(faults):
    sc = _small([[0.5, 0.5], [1.0, 0.5], [0.5, 1.0], [1.0, 1.0]])
    run = run_inmemory(sc, joins=[((1.5, 1.5), 1.0)], seed=2, **faults)
    assert run.events and "robot 4 joined" in run.events[0]
    k = int(run.events[0].split(":")[0][2:])
    assert np.isnan(run.areas[:k, 4]).all() and (run.areas[k:, 4] > 0).all()
    assert run.alive[-1].all() and run.converged
    assert np.all(run.pair_gaps >= 0) and np.all(run.clearances >= 0)
    assert len(run.final_positions) == 5 and not np.isnan(run.final_positions).any()


def test_a_joiner_among_moving_robots_is_announced_before_it_enters(paper6):
    # paper-6 with a crash, a join next to moving robots, 30 % loss and 0-3 steps delay.
    # Put there without warning, robot 9 is hit by neighbours that hear of it late (with
    # join_lead=0 these seeds overlap by 0.2 to 46 mm); announced join_lead steps before
    # it enters, its spot is kept clear.
    sc, eng, _, _ = paper6
    sc = sc.replace(stop=buvc.StopSettings(sc.stop.tolerance, max_iterations=70))
    run = run_inmemory(
        sc, drop=0.3, delay=(0, 3), seed=1, kills=[(4, 3.0)], joins=[((1.0, 2.5), 5.0)], engine=eng
    )
    assert any("robot 9 joined" in e for e in run.events)
    assert np.all(run.pair_gaps >= 0), run.pair_gaps.min()
    enters = round(5.0 / sc.controller.dt)  # the join's step: announced join_lead before
    assert np.isnan(run.positions[:enters, 9]).all()
    assert not np.isnan(run.positions[enters:, 9]).any()


def test_inmemory_runs_are_reproducible_and_noise_is_safe():
    sc = _small([[0.5, 0.5], [1.0, 0.5], [0.5, 1.0], [1.0, 1.0]])
    sc = sc.replace(stop=buvc.StopSettings(tolerance=1e-3, max_iterations=40))
    a = run_inmemory(sc, drop=0.3, delay=(0, 2), seed=5, noise=0.05)
    b = run_inmemory(sc, drop=0.3, delay=(0, 2), seed=5, noise=0.05)
    np.testing.assert_array_equal(a.positions, b.positions)
    assert a.messages == b.messages
    assert np.all(a.pair_gaps >= 0) and np.all(a.clearances >= 0)
