"""How a ``buvc ros`` run ended, honestly: never "converged" while the run's own
``min_pair_gap`` says two robots touched, and no NaN in the line that says why.

>>> from buvc.core.stop_rule import StopState
>>> stop, contact = honest_stop(StopState(converged=True, done=True), [0.3, -0.01, 0.2])
>>> stop.converged, contact
(False, True)
>>> outcome_line("converged", [0.02, 0.004], 0.01)
'converged: mean distance to target 0.004 < tolerance 0.01 for 3 iterations'
>>> outcome_line("max-time", [0.5, float("nan")], 0.01, detail="--max-time 60 s")
'not converged: stopped at --max-time 60 s; the mean distance to target is none (lowest 0.5)'
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence

import numpy as np

from buvc.core.stop_rule import STABLE_ITERATIONS, STALL_ITERATIONS, StopState


def honest_stop(stop: StopState, pair_gaps: Sequence[float]) -> tuple[StopState, bool]:
    """``stop`` not converged if any recorded pair gap is below zero; and whether one was."""
    gaps = np.asarray(pair_gaps, dtype=float)
    gaps = gaps[np.isfinite(gaps)]
    contact = bool(gaps.size and gaps.min() < 0)
    if contact and stop.converged:
        stop = dataclasses.replace(stop, converged=False)
    return stop, contact


def _num(x: float) -> str:
    return f"{x:.3g}" if math.isfinite(x) else "none"


def outcome_line(
    reason: str,
    errors: Sequence[float],
    tolerance: float,
    what: str = "mean distance to target",
    detail: str = "",
) -> str:
    """One line: why the run ended (``reason``, the bridge's), with the stop rule's
    series ``errors`` (its last value and lowest) against ``tolerance``; ``detail``
    says more (the limit, the intrusion, the gap)."""
    err = np.asarray(errors, dtype=float)
    finite = err[np.isfinite(err)]
    last = _num(float(err[-1])) if err.size else "none"
    if reason == "converged":
        return (
            f"converged: {what} {last} < tolerance {tolerance:g} for {STABLE_ITERATIONS} iterations"
        )
    where = f"the {what} is {last} (lowest {_num(float(finite.min())) if finite.size else 'none'})"
    why = {
        "stalled": f"stalled: no robot moved for {STALL_ITERATIONS} iterations",
        "iteration limit": f"not converged: stopped at its limit {detail}",
        "max-time": f"not converged: stopped at {detail}",
        "interrupted": "not converged: interrupted (Ctrl-C or SIGTERM)",
        "intrusion": f"not converged: ended on an intrusion ({detail})",
        "contact": f"not converged: contact ({detail})",
    }.get(reason, f"not converged: {reason}")
    return f"{why}; {where}"


__all__ = ["honest_stop", "outcome_line"]
