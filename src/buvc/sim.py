"""The coverage run: partition, choose targets, move safely, repeat.

Each iteration ``k``: partition the free space at the current positions (grid
engine), record the metrics, choose each robot's target (its centroid, or the
obstacle strategy's substitute), ask the controller for a step, and shorten
that step so the robot stays inside its own convex cell and its safe set.
Every part of the iteration is :mod:`buvc.core`'s; this module is its
centralized driver.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from .controllers import MotionState
from .core import (
    COST_SETTLED,
    KEEP_ALL_PARTITIONS,
    STABLE_ITERATIONS,
    STALL_ITERATIONS,
    Recorder,
    StopState,
    advance,
    choose_targets,
    strategy_step,
    update_stop,
    wall_margin,
)
from .engine import make_engine
from .result import RunResult
from .scenario import Scenario

__all__ = ["COST_SETTLED", "KEEP_ALL_PARTITIONS", "STABLE_ITERATIONS", "STALL_ITERATIONS",
           "choose_targets", "run", "strategy_step", "wall_margin"]


def run(
    scenario: Scenario,
    seed: int | None = None,
    engine=None,
    progress: Callable[[int, float, float], None] | None = None,
) -> RunResult:
    """Run a scenario to convergence or to its iteration limit.

    Parameters
    ----------
    scenario
        The experiment (see :func:`buvc.load`).
    seed
        Recorded for reproducibility; the run itself is deterministic.
    engine
        A prebuilt grid engine for the scenario's world (saves the set-up).
    progress
        Called as ``progress(iteration, cost, mean_error)`` after each iteration.

    Examples
    --------
    >>> import buvc
    >>> result = buvc.run(buvc.load("paper-2", ["stop.max_iterations=3"]))
    >>> result.iterations
    3
    """
    t0 = time.perf_counter()
    if seed is not None:
        scenario = scenario.replace(seed=int(seed))
    eng = make_engine(scenario, "grid") if engine is None else engine
    team = scenario.robots
    motion = MotionState.at_rest(team.positions)
    previous = motion.positions.copy()
    rec = Recorder(scenario, eng)
    stop = StopState()
    clipped = 0
    while True:
        robots = team.with_positions(motion.positions)
        part = eng.partition(robots, scenario.cells)
        targets, _ = choose_targets(scenario, part, motion.positions, previous)
        sample = rec.record(robots, motion.headings, targets, part, clipped)
        if progress is not None:
            progress(sample.iteration, part.cost, float(sample.errors.mean()))
        stop = update_stop(stop, scenario.stop, sample)
        if stop.done:
            break
        previous = motion.positions
        motion, cut = advance(scenario, motion, targets, part, team.radii)
        clipped = int(cut.sum())
    rec.keep_last()
    return rec.result(stop, rec.iterations, time.perf_counter() - t0)
