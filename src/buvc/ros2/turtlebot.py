"""A simulated TurtleBot3 Burger: ``cmd_vel`` in, ``odom`` (and optionally ``amcl_pose``) out.

The model (:class:`Burger`, pure) is a unicycle with the Burger's limits (0.22 m/s,
2.84 rad/s) and bounded accelerations. Its wheels slip: the true motion is the wheel
motion scaled by ``1 + e`` per step, ``e`` drawn from a seeded normal, plus a small
constant turn bias, while odometry integrates the wheel motion itself, so ``odom`` drifts
from the truth as a real robot's does. A robot that hears no command for
``command_timeout`` seconds brakes to a stop.

:func:`serve` runs one over DDS on the topics, types and QoS of a real one
(:mod:`buvc.ros2.topics`): ``/<ns>/odom`` at 30 Hz in frame ``odom`` (its origin the
power-up pose), ``/<ns>/cmd_vel`` read as ``Twist`` or ``TwistStamped``. It also keeps
its true map-frame trajectory, which tests use to judge safety by the robot's real pose.

>>> import numpy as np
>>> bot = Burger.at((0.0, 0.0, 0.0), seed=1)
>>> for _ in range(100):
...     bot = bot.step(0.05, 1.0, 0.0, commanded=True)   # asks for 1 m/s: capped
>>> round(bot.v, 3), 0.9 < bot.true[0] < 1.2, round(bot.odom[0], 3)
(0.22, True, 1.081)
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .frames import wrap

#: TurtleBot3 Burger limits (turtlebot3 e-Manual): speed (m/s), turn rate (rad/s).
MAX_SPEED = 0.22
MAX_TURN_RATE = 2.84
#: Acceleration limits of the model (m/s², rad/s²).
MAX_ACCEL = 1.0
MAX_ANGULAR_ACCEL = 6.0
#: ``odom`` publication rate of ``turtlebot3_node`` (Hz) and the model's step.
ODOM_RATE = 30.0
#: A robot that hears no command for this long stops (s).
COMMAND_TIMEOUT = 0.5


def clip_command(v: float, w: float) -> tuple[float, float]:
    """``(v, w)`` within the Burger's limits (non-finite values become 0).

    >>> clip_command(1.0, -9.0)
    (0.22, -2.84)
    """
    v = float(v) if math.isfinite(v) else 0.0
    w = float(w) if math.isfinite(w) else 0.0
    return (min(max(v, -MAX_SPEED), MAX_SPEED), min(max(w, -MAX_TURN_RATE), MAX_TURN_RATE))


def _toward(value: float, goal: float, limit: float) -> float:
    return value + min(max(goal - value, -limit), limit)


def unicycle_arc(
    pose: tuple[float, float, float], v: float, w: float, dt: float
) -> tuple[float, float, float]:
    """Exact unicycle motion over ``dt`` at constant ``(v, w)``: the pose at its end.

    >>> [round(c, 6) for c in unicycle_arc((0.0, 0.0, 0.0), 0.2, 0.0, 0.5)]
    [0.1, 0.0, 0.0]
    """
    x, y, th = pose
    if abs(w) < 1e-9:
        return (x + v * dt * math.cos(th), y + v * dt * math.sin(th), th)
    th2 = th + w * dt
    return (
        x + v / w * (math.sin(th2) - math.sin(th)),
        y - v / w * (math.cos(th2) - math.cos(th)),
        wrap(th2),
    )


@dataclass(frozen=True)
class Burger:
    """The state of one simulated Burger.

    Attributes
    ----------
    true
        ``(x, y, heading)`` in the map frame (the ground truth).
    odom
        ``(x, y, heading)`` the robot's odometry reports (frame ``odom``: origin at power-up).
    v, w
        Current wheel speed (m/s) and turn rate (rad/s).
    command
        The last ``(v, w)`` asked for, and ``idle`` the time since it came (s).
    slip, bias
        Standard deviation of the per-step wheel slip, constant turn-rate bias (rad/s).
    """

    true: tuple[float, float, float]
    odom: tuple[float, float, float] = (0.0, 0.0, 0.0)
    v: float = 0.0
    w: float = 0.0
    command: tuple[float, float] = (0.0, 0.0)
    idle: float = math.inf
    slip: float = 0.02
    bias: float = 0.0005
    rng: np.random.Generator = field(default_factory=np.random.default_rng, compare=False)

    @classmethod
    def at(
        cls,
        pose: tuple[float, float, float],
        seed: int | None = 0,
        slip: float = 0.02,
        bias: float = 0.0005,
    ) -> Burger:
        """A robot at rest at map pose ``pose``, its odometry at the origin."""
        x, y, heading = (float(p) for p in pose)
        return cls((x, y, heading), slip=slip, bias=bias, rng=np.random.default_rng(seed))

    def step(
        self, dt: float, v_cmd: float = 0.0, w_cmd: float = 0.0, *, commanded: bool = False
    ) -> Burger:
        """The state ``dt`` seconds later; ``commanded``: ``(v_cmd, w_cmd)`` just arrived."""
        command, idle = (
            (clip_command(v_cmd, w_cmd), 0.0) if commanded else (self.command, self.idle + dt)
        )
        goal = command if idle <= COMMAND_TIMEOUT else (0.0, 0.0)
        v = _toward(self.v, goal[0], MAX_ACCEL * dt)
        w = _toward(self.w, goal[1], MAX_ANGULAR_ACCEL * dt)
        moving = abs(v) > 1e-9 or abs(w) > 1e-9
        e = self.rng.normal(0.0, self.slip, 2).tolist() if moving and self.slip > 0 else [0, 0]
        turn = w * (1 + e[1]) + (self.bias if moving else 0.0)
        true = unicycle_arc(self.true, v * (1 + e[0]), turn, dt)
        odom = unicycle_arc(self.odom, v, w, dt)
        return replace(self, true=true, odom=odom, v=v, w=w, command=command, idle=idle)


def serve(
    namespace: str,
    pose: tuple[float, float, float],
    *,
    domain_id: int,
    config: str | None = "local",
    secure: str | None = None,
    enclave: str = "robot_0",
    seed: int = 0,
    stamped: bool = False,
    distro: str = "jazzy",
    amcl: bool = False,
    amcl_sigma: float = 0.02,
    max_time: float | None = None,
    truth: Path | None = None,
    should_stop: Callable[[], bool] = lambda: False,
) -> dict:
    """Run one simulated TurtleBot3 over DDS until ``max_time`` or ``should_stop()``.

    Returns a summary: the true trajectory ``[[t, x, y, heading], ...]`` (every step of
    ``1 / ODOM_RATE`` s; ``t`` wall-clock seconds since the epoch, so that trajectories of
    several processes line up), the commands received and the last one; also written as
    JSON to ``truth`` if given. With ``secure`` (a keystore) it joins with DDS Security
    as ``enclave``.
    """
    from . import msgs
    from .node import RosNode
    from .topics import AMCL_POSE, CMD_VEL, CMD_VEL_STAMPED, ODOM

    bot = Burger.at(pose, seed=seed)
    noise = np.random.default_rng(None if seed is None else seed + 10**6)
    trajectory: list[list[float]] = []
    commands = 0
    last = (0.0, 0.0)
    dt = 1.0 / ODOM_RATE
    with RosNode(
        domain_id,
        config,
        name=f"turtlebot-{namespace}",
        secure=secure,
        enclave=enclave,
        distro=distro,
        node=f"/{namespace}/turtlebot3_node",
    ) as node:
        odom_out = node.writer(ODOM, namespace)
        amcl_out = node.writer(AMCL_POSE, namespace) if amcl else None
        cmd_in = node.reader(CMD_VEL_STAMPED if stamped else CMD_VEL, namespace)
        t0 = time.monotonic()
        k = 0
        while True:
            now = time.monotonic() - t0
            if (max_time is not None and now >= max_time) or should_stop():
                break
            cmds = cmd_in.take()
            if cmds:
                commands += len(cmds)
                last = msgs.unicycle_of(cmds[-1])
            bot = bot.step(dt, *last, commanded=bool(cmds)) if cmds else bot.step(dt)
            stamp = time.time()
            trajectory.append([stamp, *bot.true])
            odom_out.write(
                msgs.odometry(
                    stamp, *bot.odom, bot.v, bot.w, pose_cov=msgs.covariance(1e-4, 1e-4, 1e-3)
                )
            )
            if amcl_out is not None and k % 6 == 0:  # 5 Hz
                x, y, th = bot.true
                e = noise.normal(0.0, amcl_sigma, 2)
                var = amcl_sigma**2
                amcl_out.write(
                    msgs.pose_with_covariance_stamped(
                        stamp, x + e[0], y + e[1], th, msgs.covariance(var, var, 4 * var)
                    )
                )
            k += 1
            time.sleep(max(0.0, t0 + k * dt - time.monotonic()))
    summary = {
        "namespace": namespace,
        "start": list(pose),
        "commands": commands,
        "last_command": list(last),
        "trajectory": trajectory,
    }
    if truth is not None:
        tmp = truth.with_suffix(truth.suffix + f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps(summary), encoding="utf-8")
        tmp.replace(truth)
    return summary
