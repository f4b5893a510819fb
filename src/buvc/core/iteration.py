"""The one iteration core below every driver: targets, the safe advance, the record,
the stop rule and the result.

Every driver of a coverage run -- the simulation (:func:`buvc.sim.run`), the world
process (:class:`buvc.runtime.world.World`), one robot's agent
(:func:`buvc.runtime.agent.agent_step`), a robot bridge -- repeats the same
iteration, and each part of it lives here, once:

1. partition at the positions the driver *plans* with (an engine's ``partition`` or
   ``cell``; not part of the core);
2. :func:`choose_targets`: each robot's target, its centroid or the obstacle
   strategy's substitute (:mod:`buvc.motion.strategies`);
3. :meth:`Recorder.record`: one row of every series (positions, targets, centroids,
   costs, errors, areas, masses, pair gaps, clearances, clipped steps, substitutes,
   the whole-space coverage cost, the hidden areas, and an ``alive`` mask for robots
   that are absent);
   it returns the :class:`Sample` the stop rule reads;
4. :func:`buvc.core.stop_rule.update_stop`: the stop rule, a frozen :class:`StopState`
   and one update;
5. :func:`advance`: the controller's step (:func:`buvc.motion.controllers.desired_steps`),
   shortened by :func:`safe_steps` to the robot's convex cell and its safe set, with
   braking when shortened;
6. :meth:`Recorder.result`: the :class:`~buvc.core.result.RunResult` (or
   :class:`~buvc.core.result.SwarmResult` when robots may be absent).

The core owns no positions: every function takes them explicitly. A driver whose
robots *plan* on estimated positions (:mod:`buvc.world.localization`) passes the estimates
to the engine, to :func:`choose_targets` and to :func:`advance`, so each step is made
safe against the cell and safe set the robot believes in; the true robot then makes
the same displacement (a robot cannot clip against a position it does not know).
That is why only the ``robust`` cell kind, whose buffers and walls are widened by
the error bounds, keeps the *true* discs apart (docs/method.md, "Localisation error
and robust cells"). The *true* positions go to :meth:`Recorder.record`, so every
safety metric is measured on them.
A driver without physics (a robot bridge reading odometry) calls :func:`advance`
on the measured poses and turns each robot's safe step (``new - old`` position) or
target into its own velocity command. Absent or silent robots are left out of the
arrays and marked in ``alive``; a driver that clips commands itself passes its own
``clipped`` count to :meth:`Recorder.record`.

The stop rule (:class:`StopState`, ``update_stop``, its predicates by name in
``CONVERGENCE``) is :mod:`buvc.core.stop_rule`.

Examples
--------
The whole loop of :func:`buvc.sim.run`, written with the core:

>>> import numpy as np, buvc
>>> from buvc.core import iteration as core
>>> from buvc.core.stop_rule import update_stop
>>> from buvc.motion.controllers import MotionState
>>> sc = buvc.load("paper-2", ["grid.resolution=0.05", "stop.max_iterations=4"])
>>> eng = buvc.make_engine(sc)
>>> motion = MotionState.at_rest(sc.robots.positions)
>>> rec, stop, previous, clipped = core.Recorder(sc, eng), core.StopState(), None, 0
>>> while not stop.done:
...     robots = sc.robots.with_positions(motion.positions)
...     part = eng.partition(robots, sc.cells)
...     prev = motion.positions if previous is None else previous
...     targets, _ = core.choose_targets(sc, part, motion.positions, prev)
...     stop = update_stop(stop, sc.stop, rec.record(robots, motion.headings,
...                                                       targets, part, clipped))
...     if not stop.done:
...         previous = motion.positions
...         motion, cut = core.advance(sc, motion, targets, part, robots.radii)
...         clipped = int(cut.sum())
>>> rec.keep_last()
>>> result = rec.result(stop, iterations=rec.iterations, seconds=0.0)
>>> result.iterations, result.positions.shape, bool(result.pair_gaps.min() > 0)
(4, (5, 9, 2), True)
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from buvc.cells.convex import padded
from buvc.config.scenario import Scenario
from buvc.core.metrics import clearances, coverage_cost, min_pair_gap
from buvc.core.result import RunResult, SwarmResult
from buvc.core.stop_rule import Sample, StopState
from buvc.motion.controllers import MotionState, desired_steps
from buvc.motion.safe import safe_steps as motion_safe_steps
from buvc.motion.strategies import obstacle_targets, reachable_all
from buvc.motion.virtual_centroid import hidden_area_of
from buvc.world.boundary import walls_of
from buvc.world.environment import Environment
from buvc.world.robots import Robots

KEEP_ALL_PARTITIONS = 64  # keep every iteration's cells for teams up to this size

# -- targets -------------------------------------------------------------------------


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
    scenario: Scenario,
    partition,
    positions: np.ndarray,
    previous: np.ndarray,
    rows: Sequence[int] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Each robot's target and whether it is a substitute for the centroid.

    Parameters
    ----------
    scenario
        Its robots' radii, environment and obstacle strategy are used.
    partition
        The cells at ``positions`` (``centroids``, ``polygons``, ``ranges``).
    positions, previous
        ``(n, 2)`` the positions planned with, and those of the previous iteration
        (the ``paper`` strategy's motion directions).
    rows
        Limit the work to these robots (default: all); the partition then needs
        rows only for them. A distributed agent passes ``rows=(0,)`` with its own
        one-robot cell, and itself plus its neighbours as ``positions``.
    """
    radii = scenario.cells.safety_radii(scenario.robots) + wall_margin(scenario)
    centroids = partition.centroids
    targets = centroids.copy()
    sel = np.arange(len(positions)) if rows is None else np.asarray(rows, dtype=np.int64)
    ok = reachable_all(positions[sel], centroids[sel], radii[sel], scenario.environment)
    todo = sel[~ok]
    if len(todo):
        # Only the robots whose centroid is out of straight, safe reach need a strategy.
        vertices, counts = padded(partition.polygons)
        ranges = (
            np.full(len(centroids), np.inf)
            if partition.ranges is None
            else np.asarray(partition.ranges, float)
        )
        targets[todo] = obstacle_targets(
            scenario.obstacle_strategy,
            todo,
            positions,
            previous,
            centroids,
            radii,
            scenario.environment,
            (vertices[todo], counts[todo], ranges[todo]),
            strategy_step(scenario),
        )
    substituted = np.hypot(*(targets - centroids).T) > 1e-12
    return targets, substituted


# -- the safe advance ----------------------------------------------------------------


def safe_steps(
    env: Environment,
    positions: np.ndarray,
    steps: np.ndarray,
    radii: np.ndarray,
    margin: float,
    polygons: Sequence[np.ndarray] | None = None,
    ranges: np.ndarray | None = None,
    centres: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Each robot's ``step`` from ``positions``, shortened to stay in its cell and safe set.

    Parameters
    ----------
    env
        The free space (walls and obstacles).
    positions, steps, radii
        ``(n, 2)``, ``(n, 2)``, ``(n,)``: where each robot really is, the step it
        wants, its radius. Its disc stops ``margin`` short of any wall.
    polygons, ranges, centres
        Each robot's convex cell (CCW vertices) and cell range about ``centres``
        (default: ``positions``; a driver planning on estimated positions passes the
        cells' generators); ``None``: walls only.

    Returns
    -------
    steps, cut
        The allowed steps and whether each was shortened (all robots at once:
        :func:`buvc.motion.safe.safe_steps`).
    """
    vertices = counts = None
    if polygons is not None:
        vertices, counts = padded(polygons)
    return motion_safe_steps(
        positions, steps, radii, walls_of(env), vertices, counts, ranges, centres, margin=margin
    )


def advance(
    scenario: Scenario,
    motion: MotionState,
    targets: np.ndarray,
    partition,
    radii: np.ndarray,
    hold: np.ndarray | None = None,
) -> tuple[MotionState, np.ndarray]:
    """One control step for every robot, each clipped to its cell and safe set.

    The controller's step toward ``targets`` (:func:`~buvc.motion.controllers.desired_steps`)
    is shortened by :func:`safe_steps` to the cells of ``partition``; a shortened
    robot brakes (its velocity becomes what the shortened step achieved). Robots
    in ``hold`` (a mask, e.g. :func:`outside_own_cells`) stand still.

    Returns
    -------
    motion, cut
        The new state and whether each robot's step was shortened.
    """
    ctrl = scenario.controller
    steps, vel, headings = desired_steps(ctrl, motion, targets)
    if hold is not None:
        steps[hold] = 0.0
        vel[hold] = 0.0
    allowed, cut = safe_steps(
        scenario.environment,
        motion.positions,
        steps,
        radii,
        wall_margin(scenario),
        partition.polygons,
        partition.ranges,
        partition.positions,
    )
    new_v = vel.copy()
    new_v[cut] = allowed[cut] / ctrl.dt
    return MotionState(motion.positions + allowed, new_v, headings), cut


def outside_own_cells(
    scenario: Scenario, positions: np.ndarray, partition, radii: np.ndarray
) -> np.ndarray:
    """Robust cells only: the robots whose planned-with position lies outside their own
    convex cell or closer than ``radii`` (plus the wall margin) to a wall.

    With localisation error such a robot must hold still: a step from outside its
    cell would not keep the buffer (docs/method.md, "Localisation error and robust
    cells"). For the other kinds, nobody is held.
    """
    if scenario.cells.kind != "robust":
        return np.zeros(len(positions), dtype=bool)
    return outside_cells(scenario, positions, partition, radii)


def outside_cells(
    scenario: Scenario, positions: np.ndarray, partition, radii: np.ndarray
) -> np.ndarray:
    """The hold rule of :func:`outside_own_cells` whatever the cell kind: for planners
    whose ``radii`` already carry the position-error bounds (``buvc ros``)."""
    out = clearances(positions, radii, scenario.environment) < wall_margin(scenario)
    for i in range(len(positions)):
        out[i] |= not inside_convex(positions[i], partition.polygons[i])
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


# -- the record ----------------------------------------------------------------------

_SERIES = (
    "positions",
    "headings",
    "targets",
    "centroids",
    "costs",
    "errors",
    "target_errors",
    "areas",
    "masses",
    "pair_gaps",
    "clearances",
    "clipped",
    "substituted",
    "coverage_costs",
    "hidden_areas",
)


class Recorder:
    """The series of one run, one row per iteration (a driver's only mutable record).

    Parameters
    ----------
    scenario
        The experiment (cells settings and environment for the metrics).
    engine
        The grid engine (for the whole-space coverage cost).
    n
        Columns: robots ever in the run (default: the scenario's team).
    masked
        Rows may leave robots out (absent robots are NaN, ``alive`` records who is
        present); :meth:`result` is then a :class:`~buvc.core.result.SwarmResult`.
    """

    def __init__(
        self, scenario: Scenario, engine, n: int | None = None, masked: bool = False
    ) -> None:
        self.scenario = scenario
        self.engine = engine
        self.n = scenario.robots.n if n is None else int(n)
        self.masked = bool(masked)
        self.rows: dict[str, list] = {k: [] for k in _SERIES}
        self.alive: list[np.ndarray] = []
        self.partitions: list = []
        self.partition_iterations: list[int] = []
        self.partition_ids: list[tuple[int, ...]] = []
        self._last: tuple | None = None

    @property
    def iterations(self) -> int:
        """Index of the last recorded row (-1 before the first)."""
        return len(self.rows["costs"]) - 1

    def record(
        self,
        robots: Robots,
        headings: np.ndarray,
        targets: np.ndarray,
        partition,
        clipped: int,
        alive: np.ndarray | None = None,
        localization_errors: np.ndarray | None = None,
    ) -> Sample:
        """Append one iteration and return what the stop rule needs.

        Parameters
        ----------
        robots
            The robots present, at their *true* positions (every metric is measured
            there), in column order.
        headings, targets
            ``(m,)`` and ``(m, 2)`` of the robots present.
        partition
            Their cells this iteration (rows in the same order).
        clipped
            How many steps were shortened on the way to this iteration.
        alive
            ``(n,)`` mask of the columns present (required when ``masked``).
        localization_errors
            ``(m,)`` distance of each robot's estimate from its true position, for
            drivers that plan on estimates (recorded as ``localization_errors``).
        """
        rows = self.rows
        p = robots.positions
        if self.masked and alive is None:
            raise ValueError("a masked Recorder needs the alive mask")
        mask = np.ones(self.n, bool) if alive is None else np.asarray(alive, bool)
        live = np.flatnonzero(mask)

        def pad(values, shape=()):
            if not self.masked:
                return values
            out = np.full((self.n, *shape), np.nan)
            out[live] = values
            return out

        terr = np.hypot(*(p - targets).T)
        moved = np.inf
        if rows["positions"]:
            before = rows["positions"][-1]
            if live is not None:
                both = live[~np.isnan(before[live, 0])]
                moved = float(
                    np.hypot(*(p[np.searchsorted(live, both)] - before[both]).T).max(initial=0.0)
                )
            else:
                moved = float(np.hypot(*(p - before).T).max())
        rows["positions"].append(pad(p.copy(), (2,)))
        rows["headings"].append(pad(np.array(headings, float), ()))
        rows["targets"].append(pad(np.array(targets, float), (2,)))
        rows["centroids"].append(pad(partition.centroids, (2,)))
        rows["costs"].append(partition.cost)
        rows["coverage_costs"].append(
            coverage_cost(self.engine, robots, self.scenario.cells, partition)
        )
        rows["errors"].append(pad(partition.position_errors))
        rows["target_errors"].append(pad(terr))
        rows["areas"].append(pad(partition.areas))
        rows["masses"].append(pad(partition.masses))
        rows["pair_gaps"].append(min_pair_gap(p, robots.radii))
        rows["clearances"].append(
            float(clearances(p, robots.radii, self.scenario.environment).min())
        )
        rows["clipped"].append(int(clipped))
        subst = np.hypot(*(targets - partition.centroids).T) > 1e-12
        if self.masked:
            full = np.zeros(self.n, dtype=bool)
            full[live] = subst
            subst = full
            self.alive.append(mask.copy())
        rows["substituted"].append(subst)
        rows["hidden_areas"].append(pad(self._hidden(robots, partition)))
        if localization_errors is not None:
            rows.setdefault("localization_errors", []).append(
                pad(np.asarray(localization_errors, float))
            )
        k = self.iterations
        ids = tuple(int(i) for i in live) if self.masked else ()
        self._last = (partition, k, ids)
        if self.n <= KEEP_ALL_PARTITIONS or k == 0:
            self._keep(*self._last)
        return Sample(k, partition.cost, partition.position_errors, terr, moved)

    def _hidden(self, robots: Robots, partition) -> np.ndarray:
        """Each cell's hidden area (:func:`buvc.motion.virtual_centroid.hidden_area_of`)."""
        planned = robots.with_positions(np.asarray(partition.positions, float))
        return hidden_area_of(self.engine, planned, self.scenario.cells, partition)

    def _keep(self, partition, k: int, ids: tuple[int, ...]) -> None:
        if self.partition_iterations and self.partition_iterations[-1] == k:
            return
        self.partitions.append(partition)
        self.partition_iterations.append(k)
        self.partition_ids.append(ids)

    def keep_last(self) -> None:
        """Keep the last recorded partition (at the end of a run) if not kept yet."""
        if self._last is not None:
            self._keep(*self._last)

    def result(
        self,
        stop: StopState,
        iterations: int,
        seconds: float,
        scenario: Scenario | None = None,
        **extra,
    ) -> RunResult:
        """The run as a :class:`~buvc.core.result.RunResult` (a
        :class:`~buvc.core.result.SwarmResult` when ``masked``; ``extra`` are its further
        fields, e.g. ``events``)."""
        # A signal can land between two appends of :meth:`record`: every series (and
        # the alive mask) is cut to the iterations recorded whole.
        whole = min(len(v) for v in self.rows.values())
        if self.masked:
            whole = min(whole, len(self.alive))
        arr = {k: np.array(v[:whole]) for k, v in self.rows.items()}
        fields = dict(
            scenario=self.scenario if scenario is None else scenario,
            converged=stop.converged,
            stalled=stop.stalled,
            iterations=int(iterations),
            partitions=tuple(self.partitions),
            partition_iterations=tuple(self.partition_iterations),
            seconds=seconds,
            engine=self.engine,
            **arr,
        )
        if not self.masked:
            return RunResult(**fields, **extra)
        return SwarmResult(
            **fields,
            alive=np.array(self.alive[:whole]),
            partition_ids=tuple(self.partition_ids),
            **extra,
        )
