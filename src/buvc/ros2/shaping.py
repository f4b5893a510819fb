"""What a robot can be told: its limits (from the scenario) and the commands it realises.

A real TurtleBot3 does not drive the ``cmd_vel`` it gets: ``turtlebot3_node`` sends the
board ``int32(v * 100)`` and ``int32(w * 100)``, whole cm/s and 0.01 rad/s, toward zero
(:func:`realised`). A controller whose speed falls with the distance to its target
(``k * d``) is then told 0 below 1 cm at ``k = 1``, and a 1 mm tolerance is never met.
``buvc ros`` and ``buvc agent --ros`` therefore shape their commands (docs/robots.md,
"Truncated commands and the stop rule"):

- a robot within the *dead band* of its target (``speed_quantum * latency``: the ground
  the smallest realisable speed covers while one command lasts, 5 mm for 1 cm/s and
  0.5 s) is sent zero: it has arrived, and is not made to hunt around the target;
- a robot farther away whose step asks for less than one quantum gets one quantum
  (:func:`round_up_steps`), before the horizon and actuator checks, which may shorten
  it again (to zero: never a speed that was not checked);
- what is sent is a value the robot truncates to exactly the speed planned
  (:func:`to_send`), so the terminal knows what the robot does;
- the stop rule's tolerance is at least twice the dead band (:func:`stop_tolerance`):
  robots that rest within it have a mean error below it.

>>> act = Actuator(0.22, 2.84)
>>> realised(0.0799, -0.0199, act)
(0.07, -0.01)
>>> v, w = to_send(0.07, -0.01, act)
>>> int(v * 100), int(w * 100)
(7, -1)
>>> dead_band(act, 0.5), stop_tolerance(0.001, act, 0.5)
(0.005, 0.01)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from .frames import wrap

#: turtlebot3_node's resolution of speed (m/s) and turn rate (rad/s): int32(x * 100).
TURTLEBOT3_QUANTUM = 0.01


@dataclass(frozen=True)
class Actuator:
    """A robot's limits (m/s, rad/s) and the resolution of the commands it realises
    (0: none)."""

    max_speed: float
    max_turn_rate: float
    speed_quantum: float = TURTLEBOT3_QUANTUM
    turn_quantum: float = TURTLEBOT3_QUANTUM

    @classmethod
    def of(cls, scenario, speed_quantum: float = TURTLEBOT3_QUANTUM, turn_quantum=None):
        """The scenario's ``controller.max_speed`` / ``max_turn_rate`` with a resolution."""
        c = scenario.controller
        q_w = speed_quantum if turn_quantum is None else turn_quantum
        return cls(float(c.max_speed), float(c.max_turn_rate), float(speed_quantum), float(q_w))


def clip(v: float, w: float, act: Actuator) -> tuple[float, float]:
    """``(v, w)`` within the robot's limits (non-finite values become 0).

    >>> clip(1.0, -9.0, Actuator(0.26, 1.82))
    (0.26, -1.82)
    """
    v = float(v) if math.isfinite(v) else 0.0
    w = float(w) if math.isfinite(w) else 0.0
    return (
        min(max(v, -act.max_speed), act.max_speed),
        min(max(w, -act.max_turn_rate), act.max_turn_rate),
    )


def _toward_zero(x: float, q: float) -> float:
    if q <= 0:
        return x
    # a whole number of quanta, toward zero; 1e-9 absorbs float error (0.07 / 0.01)
    return math.copysign(math.floor(abs(x) / q + 1e-9) * q, x) + 0.0


def realised(v: float, w: float, act: Actuator) -> tuple[float, float]:
    """What the robot drives when told ``(v, w)``: clipped, then truncated to its
    resolution toward zero (``turtlebot3_node``: ``int32(v * 100)``)."""
    v, w = clip(v, w, act)
    return (
        round(_toward_zero(v, act.speed_quantum), 9),
        round(_toward_zero(w, act.turn_quantum), 9),
    )


def to_send(v: float, w: float, act: Actuator) -> tuple[float, float]:
    """A ``(v, w)`` the robot truncates to exactly ``realised(v, w)``: each whole number
    of quanta plus a thousandth of one (``int32(0.07 * 100)`` is 7, but ``0.29 * 100``
    is 28.999…), within the limits."""
    rv, rw = realised(v, w, act)

    def nudge(x: float, q: float, limit: float) -> float:
        if q <= 0 or x == 0.0:
            return x
        return math.copysign(min(abs(x) + 1e-3 * q, limit), x)

    return (
        nudge(rv, act.speed_quantum, act.max_speed),
        nudge(rw, act.turn_quantum, act.max_turn_rate),
    )


def dead_band(act: Actuator, latency: float) -> float:
    """The distance (m) to its target within which a robot is sent zero: what the
    smallest realisable speed covers while a command lasts (0 without a resolution)."""
    return act.speed_quantum * latency


def stop_tolerance(tolerance: float, act: Actuator, latency: float) -> float:
    """The stop rule's tolerance on such robots: the scenario's, at least twice the
    dead band."""
    return max(float(tolerance), 2.0 * dead_band(act, latency))


def round_up_steps(
    steps: np.ndarray, distances: np.ndarray, act: Actuator, band: float, dt: float
) -> np.ndarray:
    """``steps`` with every step shorter than one speed quantum times ``dt`` made that
    long, for robots farther than ``band`` from their target.

    A unicycle's step runs along its mean heading (its speed is the step's length over
    ``dt``); a point-mass step is lengthened along itself (the robot turns first, then
    drives). Zero steps (held robots, robots turning in place) stay zero.

    >>> act = Actuator(0.22, 2.84)
    >>> s = round_up_steps(np.array([[0.0004, 0.0]]), np.ones(1), act, 0.005, 0.1)
    >>> bool(abs(s[0, 0] - 0.001) < 1e-8)
    True
    >>> round_up_steps(np.array([[0.0004, 0.0]]), np.full(1, 0.003), act, 0.005, 0.1)
    array([[0.0004, 0.    ]])
    """
    if act.speed_quantum <= 0:
        return steps
    length = np.hypot(steps[:, 0], steps[:, 1])
    small = (length > 1e-12) & (length < act.speed_quantum * dt) & (distances > band)
    want = act.speed_quantum * dt * (1 + 1e-6)
    scale = np.where(small, want / np.where(length > 0, length, 1.0), 1.0)
    return steps * scale[:, None]


def unicycle_command(
    step: Sequence[float],
    heading: float,
    new_heading: float,
    dt: float,
    turn_in_place: bool,
    limits: Actuator,
) -> tuple[float, float]:
    """The ``(v, w)`` that drives ``step`` in ``dt`` seconds, within the robot's ``limits``.

    With a ``unicycle`` controller (``turn_in_place=False``) the core's step already runs
    along the mean of ``heading`` and ``new_heading``: ``v`` is its length over ``dt`` and
    ``w`` the heading change over ``dt``. For point-mass controllers the robot turns
    toward the step and drives only the part of it along its heading.

    >>> waffle = Actuator(0.26, 1.82)  # a Waffle's limits
    >>> v, w = unicycle_command((0.011, 0.0), 0.0, 0.0, 0.1, False, waffle)
    >>> round(v, 6), w
    (0.11, 0.0)
    >>> unicycle_command((0.0, 0.05), 0.0, 0.0, 0.1, True, waffle)[1]  # the rate limit
    1.82
    """
    sx, sy = float(step[0]), float(step[1])
    length = math.hypot(sx, sy)
    if not turn_in_place:
        mid = heading + wrap(new_heading - heading) / 2
        v = (sx * math.cos(mid) + sy * math.sin(mid)) / dt
        return clip(max(v, 0.0), wrap(new_heading - heading) / dt, limits)
    if length < 1e-12:
        return (0.0, 0.0)
    err = wrap(math.atan2(sy, sx) - heading)
    return clip(length / dt * max(math.cos(err), 0.0), err / dt, limits)


__all__ = [
    "TURTLEBOT3_QUANTUM",
    "Actuator",
    "clip",
    "dead_band",
    "realised",
    "round_up_steps",
    "stop_tolerance",
    "to_send",
    "unicycle_command",
]
