"""The learning environments' system: the team, one safe step per action, the stop rule.

Both environments (:mod:`buvc.envs.parallel`, :mod:`buvc.envs.gym`) are thin faces of
the functions here. A :class:`Model` is what does not change during an episode (the
scenario, its engine, radii, the observation settings); an :class:`EnvState` is one
moment of it (frozen: every step makes a new one). :func:`reset_state` is iteration 0
of ``buvc run``; :func:`step_state` is one iteration of its loop with the controller
replaced by the policy's desired velocities:

1. each robot's action ``a_i`` in ``[-1, 1]^2`` (longer than 1: scaled to length 1)
   is the velocity ``a_i * max_speed``, so the step it wants is ``a_i * max_speed * dt``;
2. robots whose estimate lies outside their own cell hold still (``robust`` cells,
   :func:`buvc.core.iteration.outside_own_cells`), and every step is shortened by
   :func:`buvc.core.iteration.safe_steps` to the robot's convex cell, its cell range
   and the eroded free space, exactly as :func:`buvc.core.iteration.advance` does in
   ``buvc run``: no action can make two robots, or a robot and a wall, touch;
3. the true robot makes the displacement it planned on its estimate, the
   localisation error moves on (:mod:`buvc.world.localization`), and the cells are
   partitioned again at the new estimates (grid engine), with the targets
   (:func:`buvc.core.iteration.choose_targets`) and the stop rule
   (:func:`buvc.core.iteration.update_stop`) of ``buvc run``.

Examples
--------
>>> import numpy as np, buvc
>>> model = Model.of(buvc.load("paper-2", ["grid.resolution=0.05"]))
>>> state = reset_state(model, np.random.default_rng(0))
>>> state.iteration, state.positions.shape
(0, (9, 2))
>>> from buvc.core.metrics import min_pair_gap
>>> for _ in range(20):   # everybody pushes to the upper right: the safe step clips
...     state = step_state(model, state, np.ones((9, 2)))
>>> gap = min_pair_gap(state.positions, model.scenario.robots.radii)
>>> state.iteration, bool(state.clipped.any()), gap >= 0
(20, True, True)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from buvc.config.scenario import Scenario
from buvc.core import iteration as core
from buvc.core.stop_rule import Sample, StopState, update_stop
from buvc.engines.partition import Partition
from buvc.engines.protocol import Engine, make_engine
from buvc.world import localization
from buvc.world.localization import LocalizationState
from buvc.world.robots import Robots

REWARDS = ("cost", "coverage", "own", "negative_cost")
"""The reward options (docs/learning.md): the team's fall of the cells' cost (default),
of the whole-space coverage cost, each robot's fall of its own cell's cost, or minus
the cost."""

START_TRIES = 10_000  # random starts: candidate points drawn before giving up


@dataclass(frozen=True, eq=False)
class Model:
    """What stays the same for a whole episode.

    Attributes
    ----------
    scenario
        The experiment; its controller's ``dt`` and ``max_speed`` scale the actions.
    engine
        The grid engine of its world (built once).
    radii
        ``(n,)`` the radii steps keep from walls (:meth:`CellSettings.safety_radii`).
    neighbors
        ``K``: how many nearest neighbours an observation lists.
    reward
        One of :data:`REWARDS`.
    start
        ``"scenario"`` (the scenario's positions) or ``"random"`` (a fresh, valid
        placement each reset, drawn from the environment's seeded generator).
    """

    scenario: Scenario
    engine: Engine
    radii: np.ndarray
    neighbors: int = 6
    reward: str = "cost"
    start: str = "scenario"

    @classmethod
    def of(
        cls, scenario: Scenario, neighbors: int = 6, reward: str = "cost", start: str = "scenario"
    ) -> Model:
        """The model of ``scenario`` (builds its grid engine)."""
        if reward not in REWARDS:
            raise ValueError(f"reward must be one of {', '.join(REWARDS)}, not {reward!r}")
        if start not in ("scenario", "random"):
            raise ValueError(f"start must be 'scenario' or 'random', not {start!r}")
        if int(neighbors) < 0:
            raise ValueError(f"neighbors must be >= 0, not {neighbors}")
        radii = scenario.cells.safety_radii(scenario.robots)
        return cls(scenario, make_engine(scenario, "grid"), radii, int(neighbors), reward, start)

    @property
    def n(self) -> int:
        return self.scenario.robots.n


@dataclass(frozen=True, eq=False)
class EnvState:
    """One iteration of an episode.

    Attributes
    ----------
    iteration
        ``k`` (0 after reset).
    positions, errors
        ``(n, 2)`` true positions and localisation errors (estimate = true + error).
    velocities, headings
        ``(n, 2)``, ``(n,)`` of the last step.
    partition
        The cells at the estimates (grid engine).
    targets
        ``(n, 2)``: the centroids, or the obstacle strategy's substitutes.
    clipped
        ``(n,)``: whether the safe step shortened each robot's step into this state.
    stop
        The stop rule after this iteration.
    previous
        The estimates of the previous iteration (the ``paper`` strategy's directions).
    fix, noise
        The localisation state and its generator (the generator is advanced in place:
        it is the episode's one stream of draws, as in ``buvc run``).
    """

    iteration: int
    positions: np.ndarray
    errors: np.ndarray
    velocities: np.ndarray
    headings: np.ndarray
    partition: Partition
    targets: np.ndarray
    clipped: np.ndarray
    stop: StopState
    previous: np.ndarray
    fix: LocalizationState
    noise: np.random.Generator

    @property
    def estimates(self) -> np.ndarray:
        """Where each robot believes it is."""
        return self.positions + self.errors

    @property
    def terminated(self) -> bool:
        """The stop rule ended the episode (converged, or stalled: nobody moved)."""
        return bool(self.stop.converged or self.stop.stalled)

    @property
    def truncated(self) -> bool:
        """The episode reached ``stop.max_iterations`` without the stop rule ending it."""
        return bool(self.stop.done and not self.terminated)


def random_start(scenario: Scenario, rng: np.random.Generator) -> np.ndarray:
    """A placement of the team in the free space, no two discs closer than 1e-3 of the
    region, every disc that far from walls (rejection sampling).

    Examples
    --------
    >>> import buvc
    >>> sc = buvc.load("paper-6", ["grid.resolution=0.05"])
    >>> p = random_start(sc, np.random.default_rng(1))
    >>> from buvc.core.metrics import min_pair_gap, clearances
    >>> bool(min_pair_gap(p, sc.robots.radii) > 0), bool(clearances(
    ...     p, sc.robots.radii, sc.environment).min() > 0)
    (True, True)
    """
    env = scenario.environment
    xmin, ymin, xmax, ymax = env.bounds
    radii = scenario.cells.safety_radii(scenario.robots)
    gap = core.wall_margin(scenario)
    out = np.zeros((len(radii), 2))
    for i, r in enumerate(radii):
        for _ in range(START_TRIES):
            p = rng.uniform([xmin, ymin], [xmax, ymax])
            if env.clearance(p[None])[0] < r + gap:
                continue
            if i and (np.hypot(*(out[:i] - p).T) - radii[:i] - r < gap).any():
                continue
            out[i] = p
            break
        else:
            raise ValueError(f"no room found for robot {i} of {scenario.name}")
    return out


def _sample(model: Model, positions, partition, targets, before) -> Sample:
    terr = np.hypot(*(positions - targets).T)
    moved = np.inf if before is None else float(np.hypot(*(positions - before).T).max())
    return Sample(0, partition.cost, partition.position_errors, terr, moved)


def _observe_cells(model: Model, estimates: np.ndarray, previous: np.ndarray):
    team = model.scenario.robots.with_positions(estimates)
    part = model.engine.partition(team, model.scenario.cells)
    targets, _ = core.choose_targets(model.scenario, part, estimates, previous)
    return part, targets


def reset_state(
    model: Model,
    rng: np.random.Generator,
    noise_seed: int | None = None,
    noise: np.random.Generator | None = None,
) -> EnvState:
    """Iteration 0: the start positions, the first localisation errors, the first cells.

    ``rng`` draws random starts; the localisation noise comes from ``noise`` if given,
    else from :func:`buvc.world.localization.generator` with ``noise_seed`` (default:
    the scenario's seed), so seed ``s`` draws the same errors as ``buvc run --seed s``.
    """
    sc = model.scenario
    team = sc.robots
    if model.start == "random":
        positions = random_start(sc, rng)
    else:
        positions = np.array(team.positions, float)
    loc = sc.localization
    if noise is None:
        noise = localization.generator(loc, sc.seed if noise_seed is None else noise_seed)
    fix = localization.start(loc, team.uncertainties, noise)
    est = positions + fix.errors
    part, targets = _observe_cells(model, est, est)
    sample = _sample(model, positions, part, targets, None)
    stop = update_stop(StopState(), sc.stop, sample)
    n = len(positions)
    return EnvState(
        0,
        positions,
        fix.errors,
        np.zeros((n, 2)),
        np.array(team.start_headings(), float),
        part,
        targets,
        np.zeros(n, dtype=bool),
        stop,
        est,
        fix,
        noise,
    )


def desired_steps(model: Model, actions) -> np.ndarray:
    """``(n, 2)`` steps the actions ask for: ``a * max_speed * dt``, ``|a|`` scaled down
    to 1 (the direction kept).

    Examples
    --------
    >>> import buvc
    >>> m = Model.of(buvc.load("paper-2", ["grid.resolution=0.05"]))
    >>> desired_steps(m, np.tile([[3.0, 4.0]], (9, 1)))[0].tolist()   # dt 0.25, speed 1
    [0.15, 0.2]
    """
    a = np.array(actions, float).reshape(model.n, 2)
    bad = ~np.isfinite(a)
    if bad.any():  # NaN: stand still; an infinite component: full speed that way
        a[bad] = np.where(np.isnan(a[bad]), 0.0, np.sign(a[bad]))
    big = np.abs(a).max(axis=1, keepdims=True)
    a = np.where(big > 1.0, a / np.where(big > 1.0, big, 1.0), a)  # no overflow below
    norm = np.hypot(a[:, 0], a[:, 1])
    a = a / np.maximum(norm, 1.0)[:, None]
    ctrl = model.scenario.controller
    return a * (ctrl.max_speed * ctrl.dt)


def step_state(model: Model, state: EnvState, actions) -> EnvState:
    """The next iteration after every robot's action went through the safe step."""
    sc = model.scenario
    dt = sc.controller.dt
    est = state.estimates
    part = state.partition
    steps = desired_steps(model, actions)
    hold = core.outside_own_cells(sc, est, part, model.radii)
    steps[hold] = 0.0
    allowed, cut = core.safe_steps(
        sc.environment,
        est,
        steps,
        model.radii,
        core.wall_margin(sc),
        part.polygons,
        part.ranges,
        part.positions,
    )
    positions = state.positions + allowed  # the true robot makes the planned displacement
    moving = np.hypot(allowed[:, 0], allowed[:, 1]) > 0
    headings = np.where(moving, np.arctan2(allowed[:, 1], allowed[:, 0]), state.headings)
    fix = localization.advance(sc.localization, sc.robots.uncertainties, state.fix, state.noise)
    new_est = positions + fix.errors
    new_part, targets = _observe_cells(model, new_est, est)
    sample = _sample(model, positions, new_part, targets, state.positions)
    sample = Sample(
        state.iteration + 1, sample.cost, sample.errors, sample.target_errors, sample.moved
    )
    stop = update_stop(state.stop, sc.stop, sample)
    return EnvState(
        state.iteration + 1,
        positions,
        fix.errors,
        allowed / dt,
        headings,
        new_part,
        targets,
        cut,
        stop,
        est,
        fix,
        state.noise,
    )


def rewards(model: Model, before: EnvState, after: EnvState) -> np.ndarray:
    """``(n,)`` each robot's reward for the step ``before -> after`` (option ``reward``).

    ``cost``: the fall of the cells' cost ``F`` (``buvc run``'s ``cost``), the same for
    every robot; ``coverage``: the fall of the whole-space coverage cost (it cannot fall
    by covering less; costs one more integral a step); ``own``: each robot's fall of its
    own cell's cost ``f_i``; ``negative_cost``: ``-F`` after the step, shared.
    """
    n = model.n
    if model.reward == "cost":
        return np.full(n, before.partition.cost - after.partition.cost)
    if model.reward == "own":
        return np.asarray(before.partition.costs - after.partition.costs, float)
    if model.reward == "negative_cost":
        return np.full(n, -after.partition.cost)
    return np.full(n, coverage(model, before) - coverage(model, after))


def coverage(model: Model, state: EnvState) -> float:
    """The whole-space coverage cost at the true positions (as ``buvc run`` records it)."""
    from buvc.core.metrics import coverage_cost

    team = model.scenario.robots.with_positions(state.positions)
    return coverage_cost(model.engine, team, model.scenario.cells, None)


def team(model: Model, state: EnvState) -> Robots:
    """The team at its true positions."""
    return model.scenario.robots.with_positions(state.positions)
