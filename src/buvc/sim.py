"""The coverage run: partition, choose targets, move safely, repeat.

Each iteration ``k``: partition the free space at the current positions (grid
engine), record the metrics, choose each robot's target (its centroid, or the
obstacle strategy's substitute), ask the controller for a step, and shorten
that step so the robot stays inside its own convex cell and its safe set.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from . import localization
from .controllers import MotionState, desired_steps
from .engine import make_engine
from .metrics import clearances, coverage_cost, min_pair_gap
from .motion import safe_step
from .result import RunResult
from .robots import Robots
from .scenario import Scenario
from .strategies import paper_target, project_target

STABLE_ITERATIONS = 3  # the error must stay below tolerance this long
COST_SETTLED = 1e-3  # a relative fall of the cost per iteration still counts as falling
STALL_ITERATIONS = 25  # no robot moving for this long ends a run
KEEP_ALL_PARTITIONS = 64  # keep every iteration's cells for teams up to this size


def strategy_step(scenario: Scenario) -> float:
    """Algorithm 1's ``delta``: the scenario's ``obstacle_step`` or 5 % of the region."""
    step = scenario.obstacle_step
    return float(step) if step else 0.05 * scenario.environment.size


def wall_margin(scenario: Scenario) -> float:
    """Gap kept between a robot and walls, beyond its radius: 1e-3 of the region.

    Steps stop this far short of contact, so robots never touch a wall, and
    targets are chosen with the same margin so they stay reachable.
    """
    return 1e-3 * scenario.environment.size


def choose_targets(
    scenario, partition, positions, previous, rows=None
) -> tuple[np.ndarray, np.ndarray]:
    """Each robot's target and whether it is a substitute for the centroid.

    ``rows`` (default: every robot) limits the work to those robots; the partition
    then needs rows only for them (a distributed agent passes ``rows=(0,)`` with its
    own one-robot cell, and itself plus its neighbours as ``positions``).
    """
    env = scenario.environment
    radii = scenario.cells.safety_radii(scenario.robots) + wall_margin(scenario)
    ranges = partition.ranges
    targets = partition.centroids.copy()
    for i in range(len(positions)) if rows is None else rows:
        c = partition.centroids[i]
        if scenario.obstacle_strategy == "paper":
            targets[i] = paper_target(
                i, positions, previous, c, radii[i], env, strategy_step(scenario)
            )
        else:
            rng = np.inf if ranges is None else ranges[i]
            targets[i] = project_target(positions[i], c, radii[i], env, partition.polygons[i], rng)
    substituted = np.hypot(*(targets - partition.centroids).T) > 1e-12
    return targets, substituted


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
        Replaces the scenario's seed; it seeds the localisation noise (the run
        is deterministic for a given seed).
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
    env = scenario.environment
    tol = scenario.stop.tolerance
    n = team.n
    state = MotionState.at_rest(team.positions)
    previous = state.positions.copy()
    series: dict[str, list] = {k: [] for k in (
        "positions", "headings", "targets", "centroids", "costs", "errors", "target_errors",
        "areas", "masses", "gaps", "clear", "clipped", "subst", "coverage", "loc_errors")}
    # Robots plan on estimates (true position + localisation error); safety
    # metrics and the motion itself use the true positions.
    loc = scenario.localization
    noise_rng = localization.generator(loc, scenario.seed)
    fix = localization.start(loc, team.uncertainties, noise_rng)
    partitions, part_iters = [], []
    stable = still = 0
    converged = stalled = False
    clipped = 0
    k = 0
    while True:
        estimate = state.positions + fix.errors
        robots = team.with_positions(estimate)
        part = eng.partition(robots, scenario.cells)
        targets, subst = choose_targets(scenario, part, estimate, previous)
        terr = np.hypot(*(estimate - targets).T)
        _record(series, state, targets, part, terr, subst, clipped, team, env)
        series["loc_errors"].append(np.hypot(*fix.errors.T))
        series["coverage"].append(coverage_cost(eng, robots, scenario.cells))
        if n <= KEEP_ALL_PARTITIONS or k == 0:
            partitions.append(part)
            part_iters.append(k)
        if progress is not None:
            progress(k, part.cost, float(part.position_errors.mean()))
        costs = series["costs"]
        # Stable: the error is below tolerance and the cost has stopped falling.
        settled = len(costs) < 2 or costs[-2] - costs[-1] <= COST_SETTLED * abs(costs[-1])
        stable = stable + 1 if terr.mean() < tol and settled else 0
        if stable >= STABLE_ITERATIONS:
            converged = True
            break
        if k >= scenario.stop.max_iterations or still >= STALL_ITERATIONS:
            stalled = still >= STALL_ITERATIONS
            break
        planned, clipped = _advance(
            scenario, MotionState(estimate, state.velocities, state.headings), targets, part,
            robots)
        # The step planned from the estimate is what the true robot does.
        state = MotionState(planned.positions - fix.errors, planned.velocities, planned.headings)
        moved = np.hypot(*(state.positions - series["positions"][-1]).T).max()
        still = still + 1 if moved < 1e-9 else 0
        previous = estimate
        fix = localization.advance(loc, team.uncertainties, fix, noise_rng)
        k += 1
    if part_iters[-1] != k:
        partitions.append(part)
        part_iters.append(k)
    arr = {key: np.array(val) for key, val in series.items()}
    return RunResult(
        scenario=scenario,
        converged=converged,
        stalled=stalled,
        iterations=k,
        positions=arr["positions"],
        headings=arr["headings"],
        targets=arr["targets"],
        centroids=arr["centroids"],
        costs=arr["costs"],
        errors=arr["errors"],
        target_errors=arr["target_errors"],
        areas=arr["areas"],
        masses=arr["masses"],
        pair_gaps=arr["gaps"],
        clearances=arr["clear"],
        clipped=arr["clipped"],
        substituted=arr["subst"],
        partitions=tuple(partitions),
        partition_iterations=tuple(part_iters),
        seconds=time.perf_counter() - t0,
        engine=eng,
        coverage_costs=arr["coverage"],
        localization_errors=arr["loc_errors"],
    )


def _record(series, state, targets, part, terr, subst, clipped, team: Robots, env) -> None:
    series["positions"].append(state.positions.copy())
    series["headings"].append(state.headings.copy())
    series["targets"].append(targets)
    series["centroids"].append(part.centroids)
    series["costs"].append(part.cost)
    series["errors"].append(part.position_errors)
    series["target_errors"].append(terr)
    series["areas"].append(part.areas)
    series["masses"].append(part.masses)
    series["gaps"].append(min_pair_gap(state.positions, team.radii))
    series["clear"].append(float(clearances(state.positions, team.radii, env).min()))
    series["clipped"].append(clipped)
    series["subst"].append(subst)


def _advance(scenario: Scenario, state: MotionState, targets, part, robots: Robots):
    """One control step for every robot, each clipped to its cell and safe set."""
    ctrl = scenario.controller
    steps, vel, headings = desired_steps(ctrl, state, targets)
    ranges = part.ranges
    new_p = state.positions.copy()
    new_v = vel.copy()
    clipped = 0
    radii = scenario.cells.safety_radii(robots)
    hold = _outside_cells(scenario, state.positions, part, radii)
    for i in range(robots.n):
        rng = np.inf if ranges is None else float(ranges[i])
        if hold[i]:
            steps[i] = 0.0
            new_v[i] = 0.0
        step, cut = safe_step(
            state.positions[i], steps[i], float(radii[i]), scenario.environment,
            part.polygons[i], rng, margin=wall_margin(scenario),
        )
        new_p[i] = state.positions[i] + step
        if cut:
            clipped += 1
            # Brake: the velocity is what the shortened step achieved.
            new_v[i] = step / ctrl.dt
    return MotionState(new_p, new_v, headings), clipped


def _outside_cells(scenario: Scenario, positions, part, radii) -> np.ndarray:
    """Robust cells only: robots whose estimate is outside their own cell or safe set.

    Such a robot holds still (docs/method.md, "Localisation error and robust
    cells"): a step from outside the cell would not keep the buffer.
    """
    n = len(positions)
    if scenario.cells.kind != "robust":
        return np.zeros(n, dtype=bool)
    env = scenario.environment
    out = clearances(positions, radii, env) < wall_margin(scenario)
    for i in range(n):
        out[i] |= not inside_convex(positions[i], part.polygons[i])
    return out


def inside_convex(p, vertices, tol: float = 1e-12) -> bool:
    """Whether ``p`` lies in the convex CCW polygon ``vertices`` (``False`` if empty).

    Examples
    --------
    >>> square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    >>> inside_convex([0.5, 0.5], square), inside_convex([1.5, 0.5], square)
    (True, False)
    """
    v = np.asarray(vertices, float).reshape(-1, 2)
    if len(v) < 3:
        return False
    d = np.roll(v, -1, axis=0) - v
    w = np.asarray(p, float)[None, :] - v
    return bool((d[:, 0] * w[:, 1] - d[:, 1] * w[:, 0] >= -tol).all())
