"""The iteration core: the stop rule's state machine, the record (with absent robots),
and a driver written only with the core equals :func:`buvc.sim.run` bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

import buvc
from buvc.config.scenario import StopSettings
from buvc.core import iteration as core
from buvc.core import stop_rule
from buvc.motion.controllers import MotionState, desired_steps

COARSE = ["grid.resolution=0.05"]


def _sample(k, cost=1.0, err=0.0, moved=1.0, n=3):
    return core.Sample(k, cost, np.full(n, err), np.full(n, err), moved)


RULE = StopSettings(tolerance=1e-3, max_iterations=100)


def _run_rule(samples, settings=RULE, holds=(), rules=stop_rule.CONVERGENCE):
    state = core.StopState()
    for s in samples:
        state = stop_rule.update_stop(state, settings, s, hold=s.iteration in holds, rules=rules)
        if state.done:
            break
    return state


def test_converges_after_three_low_iterations_not_before():
    state = _run_rule([_sample(k, err=1.0 if k < 5 else 0.0) for k in range(20)])
    assert state.converged and state.done and not state.stalled
    assert state.stable == stop_rule.STABLE_ITERATIONS
    # Converged at the third low sample: iterations 5, 6, 7.
    assert state.cost == 1.0


def test_falling_cost_or_hold_postpone_convergence():
    falling = [_sample(k, cost=100.0 * 0.9**k) for k in range(10)]
    assert not _run_rule(falling).done  # low error, but the cost still falls by 10 %
    settled = [_sample(k, cost=1.0 - 1e-5 * k) for k in range(10)]
    assert _run_rule(settled).converged  # a fall below COST_SETTLED counts as settled
    state = _run_rule([_sample(k) for k in range(10)], holds=set(range(6)))
    assert state.converged  # the streak counts through the hold, declared after it


def test_stall_and_limit():
    stalled = _run_rule([_sample(k, err=1.0, moved=0.0) for k in range(100)])
    assert stalled.stalled and not stalled.converged and stalled.still == stop_rule.STALL_ITERATIONS
    limit = _run_rule([_sample(k, err=1.0) for k in range(100)], StopSettings(max_iterations=7))
    assert limit.done and not limit.stalled and not limit.converged
    assert stop_rule.update_stop(limit, StopSettings(), _sample(8)) is limit  # done stays done


def test_a_rule_variant_is_a_predicate():
    def every_centroid(settings, state, sample):
        return bool(sample.errors.max() < settings.tolerance)

    rules = {**stop_rule.CONVERGENCE, "test-every-centroid": every_centroid}
    settings = StopSettings(rule="test-every-centroid")
    s = [core.Sample(k, 1.0, np.array([0.0, 0.5]), np.zeros(2), 1.0) for k in range(10)]
    assert not _run_rule(s, settings, rules=rules).done  # the mean-target rule would converge
    assert _run_rule(s).converged
    with pytest.raises(TypeError):  # the registry itself is read-only
        stop_rule.CONVERGENCE["x"] = every_centroid  # type: ignore[index]


@pytest.fixture(scope="module")
def paper6():
    sc = buvc.load("paper-6", [*COARSE, "stop.max_iterations=12"])
    return sc, buvc.make_engine(sc)


def test_a_driver_made_of_the_core_equals_the_simulation(paper6):
    sc, eng = paper6
    motion = MotionState.at_rest(sc.robots.positions)
    rec, stop, previous, clipped = core.Recorder(sc, eng), core.StopState(), None, 0
    while not stop.done:
        robots = sc.robots.with_positions(motion.positions)
        part = eng.partition(robots, sc.cells)
        prev = motion.positions if previous is None else previous
        targets, _ = core.choose_targets(sc, part, motion.positions, prev)
        stop = stop_rule.update_stop(
            stop, sc.stop, rec.record(robots, motion.headings, targets, part, clipped)
        )
        if not stop.done:
            previous = motion.positions
            motion, cut = core.advance(sc, motion, targets, part, robots.radii)
            clipped = int(cut.sum())
    rec.keep_last()
    mine = rec.result(stop, rec.iterations, 0.0).metrics()
    ref = buvc.run(sc, engine=eng).metrics()
    mine["summary"].pop("compute_seconds")
    ref["summary"].pop("compute_seconds")
    assert mine == ref


def test_absent_robots_are_nan_and_moved_counts_only_robots_present_twice(paper6):
    sc, eng = paper6
    rec = core.Recorder(sc, eng, n=sc.robots.n + 1, masked=True)
    n = sc.robots.n
    alive = np.zeros(n + 1, dtype=bool)
    alive[:n] = True
    robots = sc.robots
    part = eng.partition(robots, sc.cells)
    first = rec.record(robots, np.zeros(n), part.centroids, part, 0, alive=alive)
    assert first.moved == np.inf and first.iteration == 0
    # Robot 0 leaves, the joiner (column n) arrives far away, robot 1 moves by 0.01.
    alive2 = alive.copy()
    alive2[0], alive2[n] = False, True
    p = np.vstack([robots.positions[1:], [[4.5, 0.5]]])
    p[0] += [0.01, 0.0]
    team = buvc.Robots(p, np.r_[robots.radii[1:], 0.2], np.r_[robots.uncertainties[1:], 0.5])
    part2 = eng.partition(team, sc.cells)
    second = rec.record(team, np.zeros(n), part2.centroids, part2, 2, alive=alive2)
    assert second.moved == pytest.approx(0.01)
    res = rec.result(core.StopState(), 1, 0.0, events=("x",))
    assert isinstance(res, buvc.core.result.SwarmResult)
    assert np.isnan(res.positions[1, 0]).all() and np.isnan(res.areas[0, n])
    assert res.alive.tolist() == [alive.tolist(), alive2.tolist()]
    assert res.clipped.tolist() == [0, 2] and res.events == ("x",)
    assert res.partition_ids[0] == tuple(range(n))


def test_planning_on_estimates_the_safe_step_on_truth_keeps_clear(paper6):
    """The noise driver's split: cells and targets from estimated positions, the step
    shortened from the true ones, so no wall is touched whatever the estimate."""
    sc, eng = paper6
    rng = np.random.default_rng(4)
    true = sc.robots.positions.copy()
    shortened = 0
    for _ in range(30):
        est = true + rng.uniform(-0.05, 0.05, true.shape)
        robots = sc.robots.with_positions(est)
        part = eng.partition(robots, sc.cells)
        targets, _ = core.choose_targets(sc, part, est, est)
        want, _, _ = desired_steps(sc.controller, MotionState.at_rest(est), targets)
        # Deliberately large steps, some toward the walls.
        want = want + rng.normal(0.0, 0.5, want.shape)
        step, cut = core.safe_steps(sc.environment, true, want, sc.robots.radii, 0.0)
        true = true + step
        clear = sc.environment.clearance(true) - sc.robots.radii
        assert clear.min() >= -1e-12
        shortened += int(cut.sum())
    assert shortened > 0
