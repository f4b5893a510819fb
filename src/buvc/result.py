"""The result of a coverage run: every series the paper plots, and its summary."""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .partition import Partition
from .scenario import Scenario


@dataclass(frozen=True, eq=False)
class RunResult:
    """A whole coverage run, iteration 0 (the start) to ``iterations``.

    Series have one row per recorded iteration (``iterations + 1`` rows).

    Attributes
    ----------
    positions
        ``(K, n, 2)`` trajectories.
    costs
        ``(K,)`` the coverage cost F of each iteration's partition.
    errors
        ``(K, n)`` position errors ``|p_i - c_i|`` to the cells' centroids.
    target_errors
        ``(K, n)`` distance to the target actually pursued (the centroid, or
        its substitute when the centroid is out of safe straight reach).
    areas, masses
        ``(K, n)`` per-cell area and mass.
    pair_gaps, clearances
        ``(K,)`` smallest ``|p_i - p_j| - r_i - r_j``, and smallest distance
        from a robot to an obstacle or the edge minus its radius.
    clipped
        ``(K,)`` how many robots had their step shortened for safety.
    substituted
        ``(K, n)`` whether the robot pursued a substitute target.
    coverage_costs
        ``(K,)`` the team's cost over the whole free space (nearest robot,
        capped at the cell range): see :func:`buvc.metrics.coverage_cost`.
    targets, centroids
        ``(K, n, 2)``.
    """

    scenario: Scenario
    converged: bool
    stalled: bool
    iterations: int
    positions: np.ndarray
    headings: np.ndarray
    targets: np.ndarray
    centroids: np.ndarray
    costs: np.ndarray
    errors: np.ndarray
    target_errors: np.ndarray
    areas: np.ndarray
    masses: np.ndarray
    pair_gaps: np.ndarray
    clearances: np.ndarray
    clipped: np.ndarray
    substituted: np.ndarray
    partitions: tuple[Partition, ...]
    partition_iterations: tuple[int, ...]
    seconds: float
    engine: object = None
    coverage_costs: np.ndarray | None = None

    @property
    def mean_errors(self) -> np.ndarray:
        """``(K,)`` mean position error per iteration."""
        return self.errors.mean(axis=1)

    @property
    def final_positions(self) -> np.ndarray:
        return self.positions[-1]

    @property
    def final_partition(self) -> Partition:
        return self.partitions[-1]

    def summary(self) -> dict:
        """The JSON summary of ``buvc run --json`` (docs/scenarios.md)."""
        return {
            "scenario": self.scenario.name,
            "converged": bool(self.converged),
            "iterations": int(self.iterations),
            "cost": float(self.costs[-1]),
            "mean_position_error": float(self.mean_errors[-1]),
            "min_pair_gap": _finite(self.pair_gaps.min()),
            "min_obstacle_clearance": _finite(self.clearances.min()),
            "final_positions": self.positions[-1].tolist(),
            "areas": self.areas[-1].tolist(),
            "stalled": bool(self.stalled),
            "clipped_steps": int(self.clipped.sum()),
            "controller": self.scenario.controller.type,
            "obstacle_strategy": self.scenario.obstacle_strategy,
            "cell_kind": self.scenario.cells.kind,
            "seconds": round(self.seconds, 3),
            **({} if self.coverage_costs is None else
               {"coverage_cost": float(self.coverage_costs[-1])}),
        }

    def metrics(self) -> dict:
        """Every series and the trajectories (``metrics.json``)."""
        return {
            "summary": self.summary(),
            "radii": self.scenario.robots.radii.tolist(),
            "uncertainties": self.scenario.robots.uncertainties.tolist(),
            "series": {
                "cost": self.costs.tolist(),
                "mean_position_error": self.mean_errors.tolist(),
                "position_error": self.errors.tolist(),
                "target_error": self.target_errors.tolist(),
                "area": self.areas.tolist(),
                "mass": self.masses.tolist(),
                "min_pair_gap": [_finite(g) for g in self.pair_gaps],
                "min_obstacle_clearance": [_finite(c) for c in self.clearances],
                "clipped": self.clipped.tolist(),
                "substituted": self.substituted.astype(int).tolist(),
                **({} if self.coverage_costs is None else
                   {"coverage_cost": self.coverage_costs.tolist()}),
            },
            "trajectories": self.positions.tolist(),
            "headings": self.headings.tolist(),
            "targets": self.targets.tolist(),
        }

    def save(self, out: str | Path) -> Path:
        """Write ``metrics.json`` and ``summary.md`` into folder ``out``, each atomically."""
        from .outputs import write_text

        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        write_text(out / "metrics.json", json.dumps(self.metrics()))
        write_text(out / "summary.md", summary_markdown(self))
        return out

    def plot(self, path: str | Path | None = None, **kwargs):
        """The paper-style figure (panels a-h); needs matplotlib (``buvc[plot]``)."""
        from .viz import plot_run

        return plot_run(self, path, **kwargs)

    def animate(self, path: str | Path, **kwargs):
        """An animation of the run (GIF, or MP4 where ffmpeg is available)."""
        from .viz import animate_run

        return animate_run(self, path, **kwargs)


@dataclass(frozen=True, eq=False)
class SwarmResult(RunResult):
    """A :class:`~buvc.result.RunResult` of a distributed run.

    Robots are columns ``0..n-1`` (the scenario's team, then the joiners in order).

    Attributes
    ----------
    alive
        ``(K, n)`` whether each robot was in the world at each recorded step.
    events
        What happened, e.g. ``"k=30: robot 4 removed (no command for 3 steps)"``.
    messages
        Message statistics of the agents' link (in-memory runs), or ``None``.
    partition_ids
        The robot ids of each of :attr:`partitions` (their rows).
    """

    alive: np.ndarray | None = None
    events: tuple[str, ...] = ()
    messages: Mapping | None = None
    partition_ids: tuple[tuple[int, ...], ...] = ()

    @property
    def mean_errors(self) -> np.ndarray:
        """``(K,)`` mean position error of the robots present at each step."""
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            return np.nanmean(self.errors, axis=1)

    @property
    def final_positions(self) -> np.ndarray:
        """Each robot's last recorded position (where a crashed one was removed)."""
        out = np.full(self.positions.shape[1:], np.nan)
        for row in self.positions:
            ok = ~np.isnan(row[:, 0])
            out[ok] = row[ok]
        return out

    def summary(self) -> dict:
        """The ``buvc run --json`` keys, plus ``alive``, ``events`` and ``messages``."""
        s = super().summary()
        s["final_positions"] = self.final_positions.tolist()
        s["areas"] = np.nan_to_num(self.areas[-1], nan=0.0).tolist()
        s["alive"] = [int(i) for i in np.flatnonzero(self.alive[-1])]
        s["events"] = list(self.events)
        s["messages"] = None if self.messages is None else dict(self.messages)
        return s

    def metrics(self) -> dict:
        """``metrics.json`` as for ``buvc run`` (absent robots are ``null``), plus ``alive``."""
        m = super().metrics()
        m["summary"] = self.summary()
        m["alive"] = self.alive.astype(int).tolist()
        return nan_to_none(m)


def nan_to_none(x):
    if isinstance(x, float):
        return None if math.isnan(x) else x
    if isinstance(x, dict):
        return {k: nan_to_none(v) for k, v in x.items()}
    if isinstance(x, list):
        return [nan_to_none(v) for v in x]
    return x


def _finite(x) -> float | None:
    x = float(x)
    return x if np.isfinite(x) else None


def summary_markdown(result: RunResult) -> str:
    """A short human-readable report of one run."""
    s = result.summary()
    sc = result.scenario
    lines = [
        f"# {s['scenario']}",
        "",
        f"- cells: {sc.cells.kind}, communication range {sc.cells.communication_range}, "
        f"cell range {sc.cells.cell_range}, visibility {sc.cells.visibility}",
        f"- controller: {sc.controller.type}, obstacle strategy: {sc.obstacle_strategy}",
        f"- converged: {s['converged']} after {s['iterations']} iterations"
        + (" (stalled)" if s["stalled"] else ""),
        f"- final cost F: {s['cost']:.6g}",
        f"- mean position error: {s['mean_position_error']:.3g}",
        f"- smallest pair gap |p_i - p_j| - r_i - r_j: {s['min_pair_gap']}",
        f"- smallest obstacle/edge clearance: {s['min_obstacle_clearance']}",
        f"- steps shortened for safety: {s['clipped_steps']}",
        "",
        "| robot | radius | lambda | final x | final y | area |",
        "|---:|---:|---:|---:|---:|---:|",
    ]
    for i, (p, a) in enumerate(zip(s["final_positions"], s["areas"], strict=True)):
        lines.append(
            f"| {i} | {sc.robots.radii[i]:g} | {sc.robots.uncertainties[i]:g} "
            f"| {p[0]:.4f} | {p[1]:.4f} | {a:.4f} |"
        )
    return "\n".join(lines) + "\n"
