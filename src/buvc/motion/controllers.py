"""Controllers: from a target per robot to the step each robot wants to take.

Every controller returns a desired step, the velocity that goes with it and
new headings; :mod:`buvc.sim` then clips the step to the robot's cell and safe
set (see :mod:`buvc.motion.safe`).

* ``lloyd`` jumps toward the target (step capped at ``max_speed * dt``);
* ``single_integrator``: ``p' = -k (p - c)``;
* ``double_integrator``: the paper's Eq. 13, ``u = -K_p (p - c) - K_d p'``;
* ``unicycle``: differential drive turning toward the target at most
  ``max_turn_rate`` and driving at most ``max_speed`` (TurtleBot3 Burger:
  0.22 m/s, 2.84 rad/s), slowing down as the heading error grows.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from buvc.config.scenario import ControllerSettings

__all__ = ["MotionState", "desired_steps"]


@dataclass(frozen=True, eq=False)
class MotionState:
    """Positions ``(n, 2)``, velocities ``(n, 2)`` and headings ``(n,)`` of the team."""

    positions: np.ndarray
    velocities: np.ndarray
    headings: np.ndarray

    @classmethod
    def at_rest(cls, positions: np.ndarray, headings: np.ndarray | None = None) -> MotionState:
        p = np.array(positions, float)
        h = np.zeros(len(p)) if headings is None else np.array(headings, float)
        return cls(p, np.zeros_like(p), h)


def _cap(v: np.ndarray, limit: float | None) -> np.ndarray:
    """Scale rows of ``v`` down to at most ``limit`` in length."""
    if limit is None or not np.isfinite(limit):
        return v
    norm = np.hypot(v[:, 0], v[:, 1])
    scale = np.where(norm > limit, limit / np.where(norm > 0, norm, 1.0), 1.0)
    return v * scale[:, None]


def desired_steps(
    settings: ControllerSettings, state: MotionState, targets: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(steps, velocities, headings)`` each robot would take this ``dt``.

    Examples
    --------
    >>> s = MotionState.at_rest([[0.0, 0.0]])
    >>> steps, _, _ = desired_steps(ControllerSettings(type="lloyd"), s, np.array([[0.03, 0.04]]))
    >>> steps.tolist()
    [[0.03, 0.04]]
    """
    dt = settings.dt
    p, v, th = state.positions, state.velocities, state.headings
    err = p - targets
    kind = settings.type
    if kind == "lloyd":
        step = _cap(-err, settings.max_speed * dt)
        return step, step / dt, th
    if kind == "single_integrator":
        vel = _cap(-settings.k * err, settings.max_speed)
        return vel * dt, vel, th
    if kind == "double_integrator":
        u = _cap(-settings.kp * err - settings.kd * v, settings.max_accel)
        vel = _cap(v + u * dt, settings.max_speed)
        return vel * dt, vel, th
    if kind == "unicycle":
        return _unicycle(settings, p, th, targets)
    raise ValueError(f"unknown controller type {kind!r}")


def _unicycle(
    settings: ControllerSettings, p: np.ndarray, th: np.ndarray, targets: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    dt = settings.dt
    d = targets - p
    dist = np.hypot(d[:, 0], d[:, 1])
    want = np.arctan2(d[:, 1], d[:, 0])
    alpha = np.angle(np.exp(1j * (want - th)))
    # Turn as far toward the target as the rate limit allows in one step.
    turn = np.clip(alpha, -settings.max_turn_rate * dt, settings.max_turn_rate * dt)
    turn = np.where(dist > 0, turn, 0.0)
    new_th = th + turn
    speed = np.minimum(settings.k * dist, settings.max_speed)
    speed *= np.maximum(np.cos(alpha - turn), 0.0)
    # Never drive past the target's projection on the heading.
    speed = np.minimum(speed, np.maximum(dist * np.cos(alpha - turn), 0.0) / dt)
    mid = th + turn / 2
    step = (speed * dt)[:, None] * np.column_stack([np.cos(mid), np.sin(mid)])
    vel = speed[:, None] * np.column_stack([np.cos(new_th), np.sin(new_th)])
    return step, vel, np.angle(np.exp(1j * new_th))
