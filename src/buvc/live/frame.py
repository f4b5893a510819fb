"""One iteration as the live view draws it: a frozen :class:`Frame`, and its adapters.

Every driver (``buvc run``'s :func:`buvc.sim.run`, ``buvc swarm``'s world, ``buvc ros``'s
bridge) records each iteration with :meth:`buvc.core.iteration.Recorder.record`, so
:func:`frame_of` builds the frame from the recorder and the iteration's partition: a
driver wires the live view in with one call per iteration,
``view.observe(recorder, partition)`` (:meth:`buvc.live.server.LiveView.observe`).
:func:`frame_of_env` does the same for a learning environment's state.

Examples
--------
>>> import numpy as np, buvc
>>> from buvc.core import iteration as core
>>> sc = buvc.load("paper-2", ["grid.resolution=0.05"])
>>> eng = buvc.make_engine(sc)
>>> part = eng.partition(sc.robots, sc.cells)
>>> rec = core.Recorder(sc, eng)
>>> _ = rec.record(sc.robots, np.zeros(9), part.centroids, part, 0)
>>> f = frame_of(rec, part)
>>> f.iteration, f.positions.shape, len(f.cells), sorted(f.metrics)[:3]
(0, (9, 2), 9, ['clipped', 'cost', 'coverage_cost'])
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

METRICS = (
    "cost",
    "coverage_cost",
    "mean_position_error",
    "min_pair_gap",
    "min_obstacle_clearance",
    "clipped",
)
"""The metrics a frame carries: the fields of ``buvc_msgs/msg/Metrics`` (so one Plot
panel path, e.g. ``/buvc/metrics.cost``, reads the live view and a ``--record`` file)."""


@dataclass(frozen=True, eq=False)
class Frame:
    """What the live view shows of one iteration (robot columns in team order).

    Attributes
    ----------
    iteration, time
        ``k`` and the run's time of it (s: simulated ``k dt``, or wall time on robots).
    positions, headings
        ``(n, 2)`` true positions (``NaN``: robot absent) and ``(n,)`` headings.
    radii, rings
        ``(n,)`` body radii and uncertainty-ring radii (``r (1 + lambda)``).
    cells
        Per robot its convex cell (CCW ``(k, 2)`` vertices), or ``None``.
    targets
        ``(n, 2)`` the targets pursued.
    ranges
        ``(n,)`` cell ranges about the positions the cells were made at (``inf``: none).
    metrics
        :data:`METRICS` by name (``NaN`` where unknown).
    """

    iteration: int
    time: float
    positions: np.ndarray
    headings: np.ndarray
    radii: np.ndarray
    rings: np.ndarray
    cells: Sequence[np.ndarray | None]
    targets: np.ndarray
    ranges: np.ndarray | None = None
    metrics: Mapping[str, float] = field(default_factory=dict)

    @property
    def present(self) -> np.ndarray:
        """Indices of the robots present in this frame."""
        return np.flatnonzero(~np.isnan(self.positions[:, 0]))


def ring_radii(radii, uncertainties, size: float) -> np.ndarray:
    """The drawn uncertainty ring: ``r (1 + lambda)``, or ``0.05 lambda size`` for point
    robots (as the figures draw it, :func:`buvc.viz.style.uncertainty_radius`).

    Examples
    --------
    >>> ring_radii([0.2, 0.0], [0.5, 1.0], 5.0).tolist()
    [0.30000000000000004, 0.25]
    """
    r = np.asarray(radii, float)
    lam = np.asarray(uncertainties, float)
    return np.where(r > 0, r * (1.0 + lam), 0.05 * lam * size)


def _last(rows: Mapping[str, list], key: str) -> float:
    values = rows.get(key)
    if not values:
        return math.nan
    v = float(values[-1])
    return v if math.isfinite(v) else math.nan


def frame_of(recorder, partition=None, time: float | None = None) -> Frame:
    """The frame of the iteration ``recorder`` recorded last, with its ``partition``.

    ``time`` defaults to ``k dt`` (the scenario's controller step). Works for a masked
    recorder (``buvc swarm``'s world): the partition's rows are the robots present.
    ``partition=None``: the one the recorder kept for this iteration, if any (it keeps
    every one for teams up to 64 robots), else no cells.
    """
    sc = recorder.scenario
    rows = recorder.rows
    k = recorder.iterations
    if partition is None and recorder.partition_iterations[-1:] == [k]:
        partition = recorder.partitions[-1]
    team = sc.robots
    n = recorder.n
    positions = np.asarray(rows["positions"][-1], float).reshape(n, 2)
    live = np.flatnonzero(recorder.alive[-1]) if recorder.masked else np.arange(n)
    cells: list[np.ndarray | None] = [None] * n
    ranges = np.full(n, np.inf)
    for row, col in enumerate(live if partition is not None else ()):
        if row < len(partition.polygons):
            cells[int(col)] = np.asarray(partition.polygons[row], float)
        if partition.ranges is not None and row < len(partition.ranges):
            ranges[int(col)] = float(partition.ranges[row])
    costs = rows["costs"][-1]
    errors = np.asarray(rows["errors"][-1], float)
    metrics = {
        "cost": float(costs),
        "coverage_cost": _last(rows, "coverage_costs"),
        "mean_position_error": float(np.nanmean(errors)) if errors.size else math.nan,
        "min_pair_gap": _last(rows, "pair_gaps"),
        "min_obstacle_clearance": _last(rows, "clearances"),
        "clipped": float(rows["clipped"][-1]),
    }
    radii = np.resize(np.asarray(team.radii, float), n)
    lam = np.resize(np.asarray(team.uncertainties, float), n)
    return Frame(
        iteration=k,
        time=float(k * sc.controller.dt if time is None else time),
        positions=positions,
        headings=np.asarray(rows["headings"][-1], float).reshape(n),
        radii=radii,
        rings=ring_radii(radii, lam, sc.environment.size),
        cells=tuple(cells),
        targets=np.asarray(rows["targets"][-1], float).reshape(n, 2),
        ranges=ranges,
        metrics=metrics,
    )


def frame_of_env(model, state) -> Frame:
    """The frame of a learning environment's state (:mod:`buvc.envs.core`).

    Examples
    --------
    >>> import buvc
    >>> from buvc.envs.core import Model, reset_state
    >>> m = Model.of(buvc.load("paper-2", ["grid.resolution=0.05"]))
    >>> frame_of_env(m, reset_state(m, np.random.default_rng(0))).metrics["clipped"]
    0.0
    """
    from buvc.core.metrics import clearances, min_pair_gap

    sc = model.scenario
    team = sc.robots
    part = state.partition
    p = state.positions
    return Frame(
        iteration=int(state.iteration),
        time=float(state.iteration * sc.controller.dt),
        positions=p.copy(),
        headings=np.asarray(state.headings, float).copy(),
        radii=np.asarray(team.radii, float),
        rings=ring_radii(team.radii, team.uncertainties, sc.environment.size),
        cells=tuple(np.asarray(c, float) for c in part.polygons),
        targets=state.targets.copy(),
        ranges=None if part.ranges is None else np.asarray(part.ranges, float),
        metrics={
            "cost": float(part.cost),
            "coverage_cost": math.nan,
            "mean_position_error": float(part.position_errors.mean()),
            "min_pair_gap": float(min_pair_gap(p, team.radii)),
            "min_obstacle_clearance": float(clearances(p, team.radii, sc.environment).min()),
            "clipped": float(state.clipped.sum()),
        },
    )
