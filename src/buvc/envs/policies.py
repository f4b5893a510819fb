"""Hand-written policies over the environments' observations: baselines and checks.

:func:`centroid_policy` steers each robot toward its cell's centroid with the
scenario's own controller law written as a velocity (the action), from the robot's
observation alone. Through the environment's safe step it makes the run of
``buvc run`` (the same trajectory, up to the observations' ``float32`` rounding):
the proof that the environment is the same system (tests/test_envs.py).

Examples
--------
>>> import numpy as np, buvc
>>> from buvc.envs.core import Model, reset_state
>>> from buvc.envs.observe import observations
>>> m = Model.of(buvc.load("paper-2", ["grid.resolution=0.05"]))
>>> act = centroid_policy(m)(observations(m, reset_state(m, np.random.default_rng(0))))
>>> act.shape, bool(np.hypot(*act.T).max() <= 1 + 1e-9)
((9, 2), True)
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from buvc.envs.core import Model


def _cap(v: np.ndarray, limit: float | None) -> np.ndarray:
    if limit is None or not np.isfinite(limit):
        return v
    norm = np.hypot(v[:, 0], v[:, 1])
    return v * np.where(norm > limit, limit / np.where(norm > 0, norm, 1.0), 1.0)[:, None]


def centroid_policy(model: Model) -> Callable[[np.ndarray], np.ndarray]:
    """``obs (n, D) -> actions (n, 2)``: the scenario's controller toward the centroid.

    ``double_integrator``: ``u = -K_p (p - c) - K_d v`` (capped at ``max_accel``), the
    velocity ``v + u dt``; ``single_integrator`` and ``unicycle``: ``-k (p - c)``;
    ``lloyd``: ``(c - p) / dt``; each capped at ``max_speed`` and divided by it.
    """
    ctrl = model.scenario.controller
    speed, dt = float(ctrl.max_speed), float(ctrl.dt)

    def act(obs: np.ndarray) -> np.ndarray:
        obs = np.asarray(obs, float)
        v = obs[:, 2:4] * speed
        to_c = obs[:, 4:6]  # c - p
        if ctrl.type == "double_integrator":
            u = _cap(ctrl.kp * to_c - ctrl.kd * v, ctrl.max_accel)
            vel = v + u * dt
        elif ctrl.type == "lloyd":
            vel = to_c / dt
        else:
            vel = ctrl.k * to_c
        return _cap(vel, speed) / speed

    return act


def random_policy(n: int, seed: int = 0) -> Callable[[np.ndarray], np.ndarray]:
    """``obs -> actions``: independent uniform actions in ``[-1, 1]^2`` (seeded)."""
    rng = np.random.default_rng(seed)

    def act(obs: np.ndarray) -> np.ndarray:
        return rng.uniform(-1.0, 1.0, (n, 2))

    return act
