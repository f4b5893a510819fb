"""The result of a coverage run: every series the paper plots, and its summary."""

from __future__ import annotations

import json
import math
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from buvc.config.scenario import Scenario
from buvc.engines.partition import Partition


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
        capped at the cell range): see :func:`buvc.core.metrics.coverage_cost`.
    localization_errors
        ``(K, n)`` distance from each robot's estimate to its true position
        (zero for exact localisation). Positions, gaps and clearances are true.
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
    localization_errors: np.ndarray | None = None

    @property
    def mean_errors(self) -> np.ndarray:
        """``(K,)`` mean position error per iteration."""
        return self.errors.mean(axis=1)

    @property
    def stop_errors(self) -> np.ndarray:
        """``(K,)`` the series the stop rule tests against ``stop.tolerance``.

        A run converges when it stays below the tolerance (while the cost has
        stopped falling) for ``buvc.core.stop_rule.STABLE_ITERATIONS`` iterations. See
        :meth:`stop_series` for its name.
        """
        return self.stop_series()[0]

    def stop_series(self) -> tuple[np.ndarray, str]:
        """The stop rule's series and its name, by ``stop.rule``.

        The default rule tests the mean distance to the pursued targets; the
        ``paper`` rule (Algorithm 1's loop test) every robot's distance to its
        centroid, so the largest of them.
        """
        if getattr(self.scenario.stop, "rule", None) == "paper":
            return self.errors.max(axis=1), "largest distance to centroid"
        return self.target_errors.mean(axis=1), "mean distance to target"

    def outcome(self) -> str:
        """One line: why the run ended; for a run cut off, how far it was and what to raise.

        Examples
        --------
        >>> import buvc
        >>> r = buvc.run(buvc.load("paper-2", ["stop.max_iterations=3", "grid.resolution=0.05"]))
        >>> r.outcome()[:58]
        'not converged: stopped at its limit stop.max_iterations = '
        """
        from buvc.core.stop_rule import STABLE_ITERATIONS, STALL_ITERATIONS

        tol = self.scenario.stop.tolerance
        err, what = self.stop_series()
        if not len(err) or not np.isfinite(err[-1]):
            return f"not converged: no robot at the last recorded step ({self.iterations} steps)"
        last = float(err[-1])
        if self.converged:
            return (
                f"converged: {what} {last:.3g} < tolerance {tol:g} "
                f"for {STABLE_ITERATIONS} iterations"
            )
        best = int(np.nanargmin(err))
        where = (
            f"the {what} is {last:.3g} ({last / tol:.3g} x the tolerance "
            f"{tol:g}; lowest {float(err[best]):.3g} at k = {best})"
        )
        if self.stalled:
            return f"stalled: no robot moved for {STALL_ITERATIONS} iterations; {where}"
        note = (
            f"not converged: stopped at its limit stop.max_iterations = "
            f"{self.scenario.stop.max_iterations}; "
            f"{where}"
        )
        if last < tol:
            note += "; the error is below tolerance but the cost is still falling"
        return note + "; raise stop.max_iterations (buvc run --max-iterations N) or stop.tolerance"

    @property
    def final_positions(self) -> np.ndarray:
        return self.positions[-1]

    @property
    def final_partition(self) -> Partition:
        return self.partitions[-1]

    def summary(self) -> dict:
        """The JSON summary of ``buvc run --json`` (docs/scenarios.md); a run with no
        recorded step (stopped at once) has ``None`` for the last step's figures."""
        steps = len(self.costs)
        return {
            "scenario": self.scenario.name,
            "converged": bool(self.converged),
            "iterations": int(self.iterations),
            "cost": float(self.costs[-1]) if steps else None,
            "mean_position_error": float(self.mean_errors[-1]) if steps else None,
            "min_pair_gap": _finite(self.pair_gaps.min()) if self.pair_gaps.size else None,
            "min_obstacle_clearance": (
                _finite(self.clearances.min()) if self.clearances.size else None
            ),
            "final_positions": self.positions[-1].tolist() if steps else [],
            "areas": self.areas[-1].tolist() if steps else [],
            "stalled": bool(self.stalled),
            "clipped_steps": int(self.clipped.sum()),
            "controller": self.scenario.controller.type,
            "obstacle_strategy": self.scenario.obstacle_strategy,
            "cell_kind": self.scenario.cells.kind,
            # Two clocks, never one name: the computer's time, and the robots'
            # time the run stands for (iterations x dt; Lloyd has no time step).
            "compute_seconds": round(self.seconds, 3),
            "simulated_seconds": (
                None
                if self.scenario.controller.type == "lloyd"
                else round(self.iterations * self.scenario.controller.dt, 3)
            ),
            "outcome": self.outcome(),
            **(
                {}
                if self.coverage_costs is None or not len(self.coverage_costs)
                else {"coverage_cost": float(self.coverage_costs[-1])}
            ),
            **self._localization_summary(),
        }

    def _localization_summary(self) -> dict:
        loc = self.scenario.localization
        if loc.model == "exact" or self.localization_errors is None:
            return {}
        e = self.localization_errors
        return {
            "localization": loc.model,
            "max_localization_error": _finite(np.nanmax(e)) if e.size else 0.0,
            "mean_localization_error": _finite(np.nanmean(e)) if e.size else 0.0,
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
                **(
                    {}
                    if self.coverage_costs is None
                    else {"coverage_cost": self.coverage_costs.tolist()}
                ),
                **(
                    {}
                    if not self._localization_summary() or self.localization_errors is None
                    else {"localization_error": self.localization_errors.tolist()}
                ),
            },
            "trajectories": self.positions.tolist(),
            "headings": self.headings.tolist(),
            "targets": self.targets.tolist(),
        }

    def save(self, out: str | Path) -> Path:
        """Write ``metrics.json`` and ``summary.md`` into folder ``out``, each atomically."""
        from buvc.outputs import write_text

        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        write_text(out / "metrics.json", json.dumps(self.metrics()))
        write_text(out / "summary.md", summary_markdown(self))
        return out

    def plot(self, path: str | Path | None = None, **kwargs):
        """The paper-style figure (panels a-h); needs matplotlib (``buvc[plot]``)."""
        from buvc.viz import plot_run

        return plot_run(self, path, **kwargs)

    def animate(self, path: str | Path, **kwargs):
        """An animation of the run (GIF, or MP4 where ffmpeg is available)."""
        from buvc.viz import animate_run

        return animate_run(self, path, **kwargs)


@dataclass(frozen=True, eq=False)
class SwarmResult(RunResult):
    """A :class:`~buvc.core.result.RunResult` of a distributed run.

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
    rejected
        Received messages the world dropped, by reason (``buvc.runtime.validate``).
    guarded
        Commands the world's actuator guard changed, by reason (``buvc.runtime.guard``).
    alive_at_end
        The robots in the world when the run ended (the summary's ``alive``; default:
        those of the last recorded row).
    lost
        Robots the world removed while alive (no command for its missing limit, no
        crash sent them: a paused or unreachable agent) and that did not come back.
    stopped_early
        Why the world stopped before the run's end (``"interrupted"``: SIGTERM or
        Ctrl-C; or the error), or ``None``. Then the summary's ``outcome`` says so.
    """

    alive: np.ndarray | None = None
    events: tuple[str, ...] = ()
    messages: Mapping | None = None
    partition_ids: tuple[tuple[int, ...], ...] = ()
    rejected: Mapping | None = None
    guarded: Mapping | None = None
    alive_at_end: tuple[int, ...] | None = None
    stopped_early: str | None = None
    lost: tuple[int, ...] = ()

    @property
    def team_lost(self) -> bool:
        """Whether no robot was left at the end, some of them lost (not crashed)."""
        return bool(self.lost) and not self._alive_ids()

    def _alive_ids(self) -> list[int]:
        if self.alive_at_end is not None:
            return list(self.alive_at_end)
        if self.alive is None or not len(self.alive):
            return []
        return [int(i) for i in np.flatnonzero(np.asarray(self.alive, bool)[-1])]

    def stop_series(self) -> tuple[np.ndarray, str]:
        """As :meth:`RunResult.stop_series`, over the robots present at each step (an
        absent robot is NaN; a step with none is NaN)."""
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            if getattr(self.scenario.stop, "rule", None) == "paper":
                return np.nanmax(self.errors, axis=1), "largest distance to centroid"
            return np.nanmean(self.target_errors, axis=1), "mean distance to target"

    def outcome(self) -> str:
        """:meth:`RunResult.outcome`, or that the run was cut off from outside, that the
        team was lost, that robots were lost or touched (never "converged" then)."""
        if self.team_lost:
            return (
                f"team lost: no robot left after {self.iterations} iterations; "
                f"robots {list(self.lost)} were removed with no command for the world's "
                "missing limit (their agents paused, unreachable or gone), none crashed by plan"
            )
        if not self._alive_ids() and len(self.costs):
            return f"no robot left after {self.iterations} iterations: every one crashed"
        if self.stopped_early:
            done = "it had converged" if self.converged else "not converged"
            return (
                f"stopped early ({self.stopped_early}) after {self.iterations} iterations; {done}"
            )
        note = super().outcome()
        if self.lost:
            note = f"robots {list(self.lost)} lost while alive (removed, not back); {note}"
        gap = _finite(self.pair_gaps.min()) if self.pair_gaps.size else None
        if gap is not None and gap < 0:
            note = f"robots touched (smallest gap {gap:.3g}); {note}"
        return note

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

    def alive_mask(self) -> np.ndarray:
        """``alive``, or every robot alive at every iteration when it was not recorded."""
        if self.alive is not None:
            return self.alive
        return np.ones(self.positions.shape[:2], dtype=bool)

    def summary(self) -> dict:
        """The ``buvc run --json`` keys, plus ``alive``, ``events`` and ``messages``."""
        s = super().summary()
        s["final_positions"] = self.final_positions.tolist()
        s["areas"] = np.nan_to_num(self.areas[-1], nan=0.0).tolist() if len(self.areas) else []
        s["alive"] = self._alive_ids()
        s["lost"] = list(self.lost)
        s["team_lost"] = self.team_lost
        s["events"] = list(self.events)
        s["messages"] = None if self.messages is None else dict(self.messages)
        s["rejected"] = dict(self.rejected or {})
        s["guarded"] = dict(self.guarded or {})
        s["stopped_early"] = self.stopped_early
        return s

    def metrics(self) -> dict:
        """``metrics.json`` as for ``buvc run`` (absent robots are ``null``), plus ``alive``."""
        m = super().metrics()
        m["summary"] = self.summary()
        m["alive"] = np.asarray(self.alive, bool).astype(int).tolist()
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


def _show(x: float | None) -> str:
    """A metric for people: 4 significant digits, "none" for no value (no pair, no wall)."""
    return "none" if x is None else f"{x:.4g}"


def _ranges_text(sc: Scenario) -> str:
    """The communication and cell ranges that apply, and where they come from.

    >>> import buvc
    >>> _ranges_text(buvc.load("paper-6"))
    'communication range 2, cell range 0.8 (default r_c/2 - r_i)'
    >>> _ranges_text(buvc.load("paper-1"))
    'communication range unlimited, cells unlimited'
    """
    rc = sc.cells.link_ranges(sc.robots)
    if rc is None:
        comm = "communication range unlimited"
    elif np.ndim(rc) == 0:
        comm = f"communication range {float(rc):g}"
    else:
        comm = f"communication ranges {float(np.min(rc)):g}-{float(np.max(rc)):g} (per robot)"
    rho = sc.cells.ranges(sc.robots)
    if rho is None:
        return f"{comm}, cells unlimited"
    lo, hi = float(np.min(rho)), float(np.max(rho))
    value = f"{lo:g}" if lo == hi else f"{lo:g}-{hi:g}"
    how = "cells.cell_range" if sc.cells.cell_range is not None else "default r_c/2 - r_i"
    return f"{comm}, cell range {value} ({how})"


def summary_markdown(result: RunResult) -> str:
    """A short human-readable report of one run."""
    s = result.summary()
    sc = result.scenario
    lines = [
        f"# {s['scenario']}",
        "",
        f"- cells: {sc.cells.kind}, {_ranges_text(sc)}, visibility {sc.cells.visibility}",
        f"- controller: {sc.controller.type}, obstacle strategy: {sc.obstacle_strategy}",
        f"- converged: {s['converged']} after {s['iterations']} iterations",
        f"- {s['outcome']}",
        f"- final cost F: {s['cost']:.6g}",
        f"- mean position error: {s['mean_position_error']:.3g}",
        f"- smallest pair gap |p_i - p_j| - r_i - r_j: {_show(s['min_pair_gap'])}",
        f"- smallest obstacle/edge clearance: {_show(s['min_obstacle_clearance'])}",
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
