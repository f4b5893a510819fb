"""The stop rule of a coverage run: one frozen :class:`StopState` and one update.

After every recorded iteration a driver hands :func:`update_stop` a :class:`Sample`
(the cost and the robots' errors). The run has *converged* when the rule's
predicate held for :data:`STABLE_ITERATIONS` iterations in a row; it *stalls* when
no robot moved for :data:`STALL_ITERATIONS` iterations; it ends at
``stop.max_iterations`` otherwise. Two predicates (docs/method.md, "Stop rule"):

- ``"target"`` (default): the mean distance to the pursued targets is below
  ``stop.tolerance`` and the cost has stopped falling;
- ``"paper"``: Algorithm 1's loop test, every robot's distance to its true
  centroid below tolerance and the cost no longer falling.

Examples
--------
>>> import numpy as np
>>> from buvc.config.scenario import StopSettings
>>> s = StopState()
>>> for k in range(3):
...     s = update_stop(s, StopSettings(), Sample(k, 1.0, np.zeros(2), np.zeros(2), 0.1))
>>> s.converged, s.stable
(True, 3)
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from buvc.config.scenario import StopSettings

__all__ = [
    "CONVERGENCE",
    "COST_SETTLED",
    "Rule",
    "STABLE_ITERATIONS",
    "STALL_ITERATIONS",
    "STILL",
    "Sample",
    "StopState",
    "update_stop",
]

STABLE_ITERATIONS = 3  # the error must stay below tolerance this long
COST_SETTLED = 1e-3  # a relative fall of the cost per iteration still counts as falling
STALL_ITERATIONS = 25  # no robot moving for this long ends a run
STILL = 1e-9  # a robot that moved less than this did not move


@dataclass(frozen=True, eq=False)
class Sample:
    """What the stop rule reads from one recorded iteration.

    Attributes
    ----------
    iteration
        Index of the recorded row (0: the start).
    cost
        The coverage cost F summed over the cells.
    errors, target_errors
        ``(m,)`` distances of the robots present to their cells' centroids and to the
        targets they pursue.
    moved
        Largest displacement of a robot present in this and the previous row
        (``inf`` at the first row).
    """

    iteration: int
    cost: float
    errors: np.ndarray
    target_errors: np.ndarray
    moved: float = np.inf


@dataclass(frozen=True)
class StopState:
    """The stop rule between iterations.

    ``stable`` counts the consecutive iterations judged low by the rule's predicate,
    ``still`` those in which no robot moved; ``cost`` is the previous iteration's.
    """

    stable: int = 0
    still: int = 0
    cost: float | None = None
    converged: bool = False
    stalled: bool = False
    done: bool = False


def _target_rule(settings: StopSettings, state: StopState, sample: Sample) -> bool:
    """The mean distance to the pursued targets is below tolerance and the cost has
    stopped falling (a fall of at most ``COST_SETTLED`` of it)."""
    settled = state.cost is None or state.cost - sample.cost <= COST_SETTLED * abs(sample.cost)
    return bool(sample.target_errors.mean() < settings.tolerance and settled)


def _paper_rule(settings: StopSettings, state: StopState, sample: Sample) -> bool:
    """Algorithm 1's loop test: every robot's distance to its true centroid is below
    tolerance (and, its ``min F``, the cost has stopped falling)."""
    settled = state.cost is None or state.cost - sample.cost <= COST_SETTLED * abs(sample.cost)
    return bool(sample.errors.max(initial=0.0) < settings.tolerance and settled)


Rule = Callable[[StopSettings, StopState, Sample], bool]
"""A stop-rule predicate: ``(settings, state, sample) -> low this iteration``."""

#: The stop-rule predicates by the name ``StopSettings.rule`` selects (read-only).
CONVERGENCE: Mapping[str, Rule] = MappingProxyType(
    {
        "target": _target_rule,
        "paper": _paper_rule,
    }
)


def update_stop(
    state: StopState,
    settings: StopSettings,
    sample: Sample,
    hold: bool = False,
    rules: Mapping[str, Rule] = CONVERGENCE,
) -> StopState:
    """The stop rule after one recorded iteration.

    Converged: the rule's predicate held for ``STABLE_ITERATIONS`` iterations in a row
    (not declared while ``hold``, e.g. just after a robot joined or left). Stopped
    otherwise at ``settings.max_iterations``, or stalled after ``STALL_ITERATIONS``
    iterations without motion. ``rules`` maps ``settings.rule`` to its predicate (a
    variant is studied by passing ``{**CONVERGENCE, "mine": predicate}``).

    Examples
    --------
    >>> s = StopState()
    >>> for k in range(3):
    ...     s = update_stop(s, StopSettings(), Sample(k, 1.0, np.zeros(2), np.zeros(2), 0.1))
    >>> s.converged, s.done
    (True, True)
    """
    if state.done:
        return state
    still = state.still + 1 if sample.moved < STILL else 0
    rule = rules[getattr(settings, "rule", "target")]
    stable = state.stable + 1 if rule(settings, state, sample) else 0
    converged = stable >= STABLE_ITERATIONS and not hold
    stalled = not converged and still >= STALL_ITERATIONS
    done = converged or stalled or sample.iteration >= settings.max_iterations
    return StopState(stable, still, float(sample.cost), converged, stalled, done)
