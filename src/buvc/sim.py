"""The coverage run: partition, choose targets, move safely, repeat.

Each iteration ``k``: partition the free space at the current positions (grid
engine), record the metrics, choose each robot's target (its centroid, or the
obstacle strategy's substitute), ask the controller for a step, and shorten
that step so the robot stays inside its own convex cell and its safe set.
Every part of the iteration is :mod:`buvc.core.iteration`'s; this module is its
centralized driver.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from buvc.config.scenario import Scenario
from buvc.core.iteration import (
    Recorder,
    StopState,
    advance,
    choose_targets,
    outside_own_cells,
)
from buvc.core.result import RunResult
from buvc.core.stop_rule import update_stop
from buvc.engines.protocol import Engine, make_engine
from buvc.motion.controllers import MotionState
from buvc.world import localization

__all__ = ["run"]


def run(
    scenario: Scenario,
    seed: int | None = None,
    engine: Engine | None = None,
    progress: Callable[[int, float, float], None] | None = None,
    observe: Callable[[Recorder, object], None] | None = None,
) -> RunResult:
    """Run a scenario to convergence or to its iteration limit.

    Parameters
    ----------
    scenario
        The experiment (see :func:`buvc.load`).
    seed
        Replaces the scenario's seed, which seeds the localisation error (the run
        is deterministic for a given seed).
    engine
        A prebuilt grid engine for the scenario's world (saves the set-up).
    progress
        Called as ``progress(iteration, cost, mean_error)`` after each iteration.
    observe
        Called as ``observe(recorder, partition)`` after each recorded iteration (the
        live view, :meth:`buvc.live.server.LiveView.observe`).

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
    if engine is None:
        from buvc.preflight import check_team

        check_team(scenario)  # the grid and the team's record, before any of it
    eng = make_engine(scenario, "grid") if engine is None else engine
    team = scenario.robots
    motion = MotionState.at_rest(team.positions, team.start_headings())
    previous = motion.positions.copy()
    rec = Recorder(scenario, eng)
    stop = StopState()
    clipped = 0
    # Robots plan on estimates (true position + localisation error): cells, targets
    # and the safe step; the step is what the true robot then does. Every safety
    # metric is recorded at the true positions.
    loc = scenario.localization
    noise = localization.generator(loc, scenario.seed)
    fix = localization.start(loc, team.uncertainties, noise)
    radii = scenario.cells.safety_radii(team)
    while True:
        estimate = motion.positions + fix.errors
        robots = team.with_positions(estimate)
        part = eng.partition(robots, scenario.cells)
        targets, _ = choose_targets(scenario, part, estimate, previous)
        sample = rec.record(
            team.with_positions(motion.positions),
            motion.headings,
            targets,
            part,
            clipped,
            localization_errors=np.hypot(*fix.errors.T),
        )
        if observe is not None:
            observe(rec, part)
        if progress is not None:
            progress(sample.iteration, part.cost, float(sample.errors.mean()))
        stop = update_stop(stop, scenario.stop, sample)
        if stop.done:
            break
        previous = estimate
        hold = outside_own_cells(scenario, estimate, part, radii)
        planned, cut = advance(
            scenario,
            MotionState(estimate, motion.velocities, motion.headings),
            targets,
            part,
            radii,
            hold,
        )
        motion = MotionState(planned.positions - fix.errors, planned.velocities, planned.headings)
        fix = localization.advance(loc, team.uncertainties, fix, noise)
        clipped = int(cut.sum())
    rec.keep_last()
    return rec.result(stop, rec.iterations, time.perf_counter() - t0)
