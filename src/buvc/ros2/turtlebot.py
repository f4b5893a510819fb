"""A simulated TurtleBot3 Burger that behaves as the real one: ``cmd_vel`` in, ``odom`` out.

Modelled on the real sources (ROBOTIS-GIT/turtlebot3, ROBOTIS-GIT/OpenCR,
ros-navigation/navigation2), read for this module:

- **The last command is kept** (``turtlebot3_node/src/turtlebot3.cpp``). The node's
  ``cmd_vel`` callback writes each command to the OpenCR board, and its heartbeat timer
  writes a counter every 100 ms whatever ``cmd_vel`` does. The firmware
  (``libraries/turtlebot3_ros2/src/turtlebot3/turtlebot3.cpp``) zeroes its goal
  velocity only when that heartbeat stops for ``HEARTBEAT_TIMEOUT_MS`` (500 ms): the node
  died, not the commands. So a robot whose commands stop drives on at its last command.
  The old simulated robot's 0.5 s brake is ``brake_after`` (off by default).
- **Commands are truncated**: the node sends ``static_cast<int32_t>(v * 100)`` (and the
  same for the turn rate) to the board, which multiplies by 0.01 and ``constrain``\\ s to
  its own limits, ``wheel_radius·2π·rpm/60`` = 0.2108 m/s for the Burger (0.033 m, 61
  rpm) and that over ``turning_radius`` (0.080 m) = 2.635 rad/s
  (:func:`firmware_goal`). Whole cm/s and 0.01 rad/s, toward zero: 0.219 m/s drives at
  0.21. The conversion saturates as the Raspberry Pi's (ARM) does: NaN gives 0, ±inf
  and huge values the limit.
- **Odometry drifts** (:class:`Drift`): each robot has a seeded constant scale error
  (its wheels' true radius against the nominal one) and a seeded constant heading-rate
  error while moving (the IMU's yaw, which ``turtlebot3_node``'s odometry uses, drifts),
  plus per-step wheel slip. ``odom`` integrates the nominal wheel motion.
- **AMCL by nav2's rule** (``nav2_amcl/src/amcl_node.cpp``, :class:`AmclRule`): at each
  laser scan (5 Hz, the LDS's rate) the filter updates only if the odometry moved more
  than ``update_min_d`` = 0.25 m along x or along y of the odom frame, or turned more
  than ``update_min_a`` = 0.2 rad, since the last update (``shouldUpdateFilter``); the
  first scan after the initial pose initialises it. With ``resample_interval`` 1 every
  update resamples and publishes ``amcl_pose``; nothing else does. A standing robot
  publishes once. The published pose is the true pose plus a seeded Gaussian error, with
  that error's covariance.

- **Accelerations** are bounded by 2.5 m/s² and 3.2 rad/s², the limits ROBOTIS's nav2
  parameters give the Burger (``turtlebot3_navigation2/param/humble/burger.yaml``): the
  Dynamixels themselves run without a profile (``profile_acceleration: 0.0``).

Not modelled: the motors' own dynamics, the laser and its scan matching (AMCL's error is
drawn, not computed), the battery.

:func:`serve` runs one over DDS on the topics, types and QoS of a real one
(:mod:`buvc.ros2.topics`): ``/<ns>/odom`` at 30 Hz in frame ``odom`` (its origin the
power-up pose), ``/<ns>/cmd_vel`` read as ``Twist`` or ``TwistStamped``. It also keeps
its true map-frame trajectory, which tests use to judge safety by the robot's real pose.

>>> bot = Burger.at((0.0, 0.0, 0.0), seed=1)
>>> for _ in range(100):
...     bot = bot.step(0.05, 1.0, 0.0, commanded=True)   # asks for 1 m/s: the board's max
>>> round(bot.v, 4), 0.9 < bot.true[0] < 1.2, round(bot.odom[0], 3)
(0.2108, True, 1.05)
>>> for _ in range(100):
...     bot = bot.step(0.05)   # no more commands: it keeps going
>>> round(bot.v, 4), round(bot.odom[0], 3)
(0.2108, 2.104)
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
#: The OpenCR firmware's limits for the Burger: wheel radius 0.033 m, 61 rpm, turning
#: radius 0.080 m (``turtlebot3_ros2/src/turtlebot3/turtlebot3.cpp``, ``begin``).
FIRMWARE_MAX_SPEED = 0.033 * 2 * math.pi * 61 / 60
FIRMWARE_MAX_TURN_RATE = FIRMWARE_MAX_SPEED / 0.080
#: Acceleration limits of the model (m/s², rad/s²): ``acc_lim_x`` / ``decel_lim_x`` and
#: ``acc_lim_theta`` of ROBOTIS's nav2 parameters for the Burger
#: (``turtlebot3_navigation2/param/humble/burger.yaml``); the motors run without a
#: profile (``profile_acceleration: 0.0`` in ``turtlebot3_node/param/burger.yaml``).
MAX_ACCEL = 2.5
MAX_ANGULAR_ACCEL = 3.2
#: ``odom`` publication rate of the model (Hz) and its step.
ODOM_RATE = 30.0
#: The laser's scan rate (LDS-01, 5 Hz): when AMCL looks at the odometry.
SCAN_RATE = 5.0
#: nav2 AMCL's defaults: filter update after this much motion (m) or turn (rad).
UPDATE_MIN_D = 0.25
UPDATE_MIN_A = 0.2
#: The old simulated robot's brake (s), now ``--brake-after``.
COMMAND_TIMEOUT = 0.5
_INT32 = (-(2**31), 2**31 - 1)


def clip_command(v: float, w: float) -> tuple[float, float]:
    """``(v, w)`` within the Burger's limits (non-finite values become 0).

    >>> clip_command(1.0, -9.0)
    (0.22, -2.84)
    """
    v = float(v) if math.isfinite(v) else 0.0
    w = float(w) if math.isfinite(w) else 0.0
    return (min(max(v, -MAX_SPEED), MAX_SPEED), min(max(w, -MAX_TURN_RATE), MAX_TURN_RATE))


def _int32(x: float) -> int:
    """``static_cast<int32_t>(x)`` as ARM's ``fcvtzs`` does it: toward zero, saturating,
    NaN to 0 (C++ leaves those cases undefined; the Raspberry Pi's core defines them)."""
    if math.isnan(x):
        return 0
    if math.isinf(x):
        return _INT32[0] if x < 0 else _INT32[1]
    return min(max(int(x), _INT32[0]), _INT32[1])


def firmware_goal(v: float, w: float) -> tuple[float, float]:
    """The goal velocity the OpenCR board drives at for a ``cmd_vel`` of ``(v, w)``.

    ``turtlebot3_node`` sends ``int32(v * 100)``; the board takes ``* 0.01`` and
    constrains to its limits (:data:`FIRMWARE_MAX_SPEED`, :data:`FIRMWARE_MAX_TURN_RATE`).

    >>> firmware_goal(0.219, -0.019)
    (0.21, -0.01)
    >>> firmware_goal(0.22, 2.84) == (FIRMWARE_MAX_SPEED, FIRMWARE_MAX_TURN_RATE)
    True
    >>> firmware_goal(float("nan"), float("-inf")) == (0.0, -FIRMWARE_MAX_TURN_RATE)
    True
    """
    lin = _int32(v * 100) * 0.01
    ang = _int32(w * 100) * 0.01
    return (
        min(max(lin, -FIRMWARE_MAX_SPEED), FIRMWARE_MAX_SPEED),
        min(max(ang, -FIRMWARE_MAX_TURN_RATE), FIRMWARE_MAX_TURN_RATE),
    )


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
class Drift:
    """How one robot's true motion differs from its nominal wheel motion (``odom``).

    Attributes
    ----------
    slip
        Standard deviation of the per-step relative wheel slip (speed and turn).
    scale
        Constant relative error of the distance driven (true = nominal × (1 + scale)).
    heading_rate
        Constant turn-rate error while moving (rad/s): the IMU yaw's drift.
    """

    slip: float = 0.0
    scale: float = 0.0
    heading_rate: float = 0.0

    @classmethod
    def seeded(
        cls, seed: int | None, slip: float = 0.02, scale: float = 0.01, heading: float = 0.0005
    ) -> Drift:
        """A robot's errors: ``scale`` and ``heading_rate`` drawn once from normals of
        standard deviations ``scale`` and ``heading`` (clipped to 2σ), seeded by ``seed``.

        >>> d = Drift.seeded(3)
        >>> abs(d.scale) <= 0.02 and abs(d.heading_rate) <= 0.001, d == Drift.seeded(3)
        (True, True)
        """
        e = np.clip(np.random.default_rng(None if seed is None else seed + 7).normal(size=2), -2, 2)
        return cls(float(slip), float(scale * e[0]), float(heading * e[1]))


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
    goal
        The board's goal velocity (:func:`firmware_goal` of the last command), and
        ``idle`` the time since that command came (s).
    drift
        How the true motion differs from the odometry's.
    brake_after
        Brake to a stop after this long without a command (s); ``None``: never (the real
        robot).
    """

    true: tuple[float, float, float]
    odom: tuple[float, float, float] = (0.0, 0.0, 0.0)
    v: float = 0.0
    w: float = 0.0
    goal: tuple[float, float] = (0.0, 0.0)
    idle: float = math.inf
    drift: Drift = Drift()
    brake_after: float | None = None
    rng: np.random.Generator = field(default_factory=np.random.default_rng, compare=False)

    @classmethod
    def at(
        cls,
        pose: tuple[float, float, float],
        seed: int | None = 0,
        drift: Drift | None = None,
        brake_after: float | None = None,
    ) -> Burger:
        """A robot at rest at map pose ``pose``, its odometry at the origin
        (``drift``: :meth:`Drift.seeded` of ``seed`` if not given)."""
        x, y, heading = (float(p) for p in pose)
        return cls(
            (x, y, heading),
            drift=Drift.seeded(seed) if drift is None else drift,
            brake_after=brake_after,
            rng=np.random.default_rng(seed),
        )

    def step(
        self, dt: float, v_cmd: float = 0.0, w_cmd: float = 0.0, *, commanded: bool = False
    ) -> Burger:
        """The state ``dt`` seconds later; ``commanded``: ``(v_cmd, w_cmd)`` just arrived."""
        goal, idle = (
            (firmware_goal(v_cmd, w_cmd), 0.0) if commanded else (self.goal, self.idle + dt)
        )
        if self.brake_after is not None and idle > self.brake_after:
            target = (0.0, 0.0)
        else:
            target = goal
        v = _toward(self.v, target[0], MAX_ACCEL * dt)
        w = _toward(self.w, target[1], MAX_ANGULAR_ACCEL * dt)
        moving = abs(v) > 1e-9 or abs(w) > 1e-9
        d = self.drift
        e = self.rng.normal(0.0, d.slip, 2).tolist() if moving and d.slip > 0 else [0.0, 0.0]
        speed = v * (1 + e[0]) * (1 + d.scale)
        turn = w * (1 + e[1]) + (d.heading_rate if moving else 0.0)
        true = unicycle_arc(self.true, speed, turn, dt)
        odom = unicycle_arc(self.odom, v, w, dt)
        return replace(self, true=true, odom=odom, v=v, w=w, goal=goal, idle=idle)


@dataclass(frozen=True)
class AmclRule:
    """When nav2's AMCL publishes ``amcl_pose``: its filter updates (``amcl_node.cpp``).

    ``reference`` is the odometry pose of the last filter update (``pf_odom_pose_``),
    ``None`` before the first scan. :meth:`scan` is one laser scan.

    >>> rule = AmclRule()
    >>> rule, first = rule.scan((0.0, 0.0, 0.0))
    >>> rule, standing = rule.scan((0.0, 0.0, 0.0))
    >>> rule, short = rule.scan((0.2, 0.2, 0.1))     # 0.28 m, but 0.2 on each axis
    >>> rule, far = rule.scan((0.26, 0.0, 0.0))
    >>> first, standing, short, far, rule.reference
    (True, False, False, True, (0.26, 0.0, 0.0))
    """

    reference: tuple[float, float, float] | None = None
    update_min_d: float = UPDATE_MIN_D
    update_min_a: float = UPDATE_MIN_A

    def scan(self, odom: tuple[float, float, float]) -> tuple[AmclRule, bool]:
        """The rule after a scan taken at odometry pose ``odom``, and whether AMCL
        publishes (the first scan, or one after enough motion)."""
        ref = self.reference
        if ref is not None:
            moved = (
                abs(odom[0] - ref[0]) > self.update_min_d
                or abs(odom[1] - ref[1]) > self.update_min_d
                or abs(wrap(odom[2] - ref[2])) > self.update_min_a
            )
            if not moved:
                return self, False
        return replace(self, reference=tuple(float(c) for c in odom)), True  # type: ignore[arg-type]


def amcl_sample(
    true: tuple[float, float, float],
    rng: np.random.Generator,
    sigma: float = 0.02,
    sigma_yaw: float = 0.02,
) -> tuple[tuple[float, float, float], list[float]]:
    """A simulated AMCL pose of a robot at ``true``: Gaussian errors of standard
    deviations ``sigma`` (m, per axis) and ``sigma_yaw`` (rad), and their 6×6 covariance.

    >>> pose, cov = amcl_sample((1.0, 2.0, 0.0), np.random.default_rng(0), 0.0, 0.0)
    >>> pose, cov[0], cov[35]
    ((1.0, 2.0, 0.0), 0.0, 0.0)
    """
    from . import msgs

    e = rng.normal(0.0, 1.0, 3) * (sigma, sigma, sigma_yaw)
    pose = (true[0] + float(e[0]), true[1] + float(e[1]), wrap(true[2] + float(e[2])))
    return pose, msgs.covariance(sigma**2, sigma**2, sigma_yaw**2)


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
    drift: Drift | None = None,
    brake_after: float | None = None,
    distro: str = "jazzy",
    amcl: bool = False,
    amcl_sigma: float = 0.02,
    amcl_sigma_yaw: float = 0.02,
    amcl_rate: float | None = None,
    max_time: float | None = None,
    truth: Path | None = None,
    should_stop: Callable[[], bool] = lambda: False,
) -> dict:
    """Run one simulated TurtleBot3 over DDS until ``max_time`` or ``should_stop()``.

    ``drift`` defaults to :meth:`Drift.seeded` of ``seed``; ``brake_after`` as for
    :class:`Burger`. With ``amcl`` it publishes ``amcl_pose`` by nav2's rule
    (:class:`AmclRule`, checked at :data:`SCAN_RATE`), or at ``amcl_rate`` Hz whatever
    the motion if given (the old simulated AMCL), with errors of standard deviations
    ``amcl_sigma`` (m, per axis) and ``amcl_sigma_yaw`` (rad) and their covariance.

    Returns a summary: the true trajectory ``[[t, x, y, heading], ...]`` (every step of
    ``1 / ODOM_RATE`` s; ``t`` wall-clock seconds since the epoch, so that trajectories of
    several processes line up), the commands received, the last one and the board's goal
    for it, the AMCL poses published; also written as JSON to ``truth`` if given. With
    ``secure`` (a keystore) it joins with DDS Security as ``enclave``.
    """
    from . import msgs
    from .node import RosNode
    from .topics import AMCL_POSE, CMD_VEL, CMD_VEL_STAMPED, ODOM

    bot = Burger.at(pose, seed=seed, drift=drift, brake_after=brake_after)
    noise = np.random.default_rng(None if seed is None else seed + 10**6)
    rule = AmclRule()
    trajectory: list[list[float]] = []
    commands = published = 0
    last = (0.0, 0.0)
    dt = 1.0 / ODOM_RATE
    every = max(1, round(ODOM_RATE / (amcl_rate if amcl_rate else SCAN_RATE)))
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
            bot = bot.step(dt, *last, commanded=True) if cmds else bot.step(dt)
            stamp = time.time()
            trajectory.append([stamp, *bot.true])
            odom_out.write(
                msgs.odometry(
                    stamp, *bot.odom, bot.v, bot.w, pose_cov=msgs.covariance(1e-4, 1e-4, 1e-3)
                )
            )
            if amcl_out is not None and k % every == 0:
                publish = True
                if not amcl_rate:
                    rule, publish = rule.scan(bot.odom)
                if publish:
                    est, cov = amcl_sample(bot.true, noise, amcl_sigma, amcl_sigma_yaw)
                    amcl_out.write(msgs.pose_with_covariance_stamped(stamp, *est, cov))
                    published += 1
            k += 1
            time.sleep(max(0.0, t0 + k * dt - time.monotonic()))
    summary = {
        "namespace": namespace,
        "start": list(pose),
        "commands": commands,
        "last_command": list(last),
        "goal": list(bot.goal),
        "drift": {
            "slip": bot.drift.slip,
            "scale": bot.drift.scale,
            "heading_rate": bot.drift.heading_rate,
        },
        "amcl_published": published,
        "trajectory": trajectory,
    }
    if truth is not None:
        tmp = truth.with_suffix(truth.suffix + f".{os.getpid()}.tmp")
        tmp.write_text(json.dumps(summary), encoding="utf-8")
        tmp.replace(truth)
    return summary
