"""Honest outcomes of ``buvc ros``: never "converged" with the run's own gap below zero,
and no NaN in the outcome line whatever the series holds."""

from __future__ import annotations

import math

from hypothesis import given
from hypothesis import strategies as st

from buvc.core.stop_rule import StopState
from buvc.ros2.outcome import honest_stop, outcome_line

REASONS = [
    "converged",
    "stalled",
    "iteration limit",
    "max-time",
    "interrupted",
    "intrusion",
    "contact",
]


@given(gaps=st.lists(st.floats(allow_nan=True, allow_infinity=True, width=32), max_size=20))
def test_never_converged_with_a_negative_gap(gaps):
    stop, contact = honest_stop(StopState(converged=True, done=True), gaps)
    finite = [g for g in gaps if math.isfinite(g)]
    assert contact == (bool(finite) and min(finite) < 0)
    assert stop.converged == (not contact) and stop.done


@given(
    reason=st.sampled_from(REASONS),
    errors=st.lists(st.floats(allow_nan=True, allow_infinity=False, width=32), max_size=10),
)
def test_no_nan_in_an_outcome_line(reason, errors):
    line = outcome_line(reason, errors, 0.01, detail="x")
    assert "nan" not in line.lower() and "\n" not in line
    assert line.startswith(
        "converged:"
        if reason == "converged"
        else ("stalled" if reason == "stalled" else "not converged")
    )
