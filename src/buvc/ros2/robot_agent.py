"""``buvc agent --ros NS``: one robot's decentralised agent on its own ROS 2 topics.

The agent of :mod:`buvc.runtime.agent` (:func:`~buvc.runtime.agent.agent_step`: its own
cell from the neighbours it hears, the core's target and safe step) with the robot's
own pose and velocity topics instead of a world process:

- its pose from ``/<ns>/odom`` (placed at the scenario start) or ``/<ns>/amcl_pose``,
  read as by ``buvc ros`` (:func:`~buvc.ros2.frames.read_pose`);
- its neighbours over the project's ``state`` topic (``rt/buvc/state``, best effort),
  stamped with wall-clock time, so the robots' clocks must agree (NTP) to within a
  fraction of the neighbour timeout, and checked by the world's validation
  (:func:`buvc.runtime.validate.check_state`; a radius grown by up to ``MAX_GROWTH``
  is accepted);
- its command on ``/<ns>/cmd_vel`` (:func:`~buvc.ros2.bridge.unicycle_command`).

With DDS Security (``buvc agent --ros NS --secure KEYS``) ``node`` and ``transport`` join
as the robot's enclave ``robot_<i>`` and the states travel on the per-robot topics of
:mod:`buvc.comms.security` (``rt/buvc/robot_<i>/state``): the robot's permissions let it
publish only its own state and the ROS topics of its own namespace.

The radius it announces is its own grown by its pose-error bound (as ``buvc ros`` plans
with), so every neighbour keeps clear of where it really may be. It runs until
``max_time`` or ``should_stop()``; on the way out it sends its robot zero velocity.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import replace

from buvc.config.scenario import Scenario

from ..comms.messages import Pose, RobotState
from ..runtime.agent import AgentSettings, AgentState, agent_step
from ..runtime.validate import Limits, Rejections, check_state
from . import msgs
from .bridge import BridgeSettings
from .frames import POSE_ERROR, read_pose, wrap
from .node import RosNode
from .topics import AMCL_POSE, CMD_VEL, CMD_VEL_STAMPED, ODOM, RELAY_CMD_VEL
from .turtlebot import clip_command
from .watchdog import wait_for_watchdogs

#: The most a neighbour may grow its announced radius by (its pose-error bound, m).
MAX_GROWTH = 0.5


def command_of(
    velocity, target, position, heading: float, dt: float, max_turn_rate: float
) -> tuple[float, float]:
    """``(v, w)`` for an agent's :class:`~buvc.comms.messages.Command`.

    The agent sends only the step's velocity; with the unicycle controller that step
    runs along the mean of the old and new headings, so the turn is twice the angle
    from the heading to the step. A zero step (turning toward the target first, or
    held for safety) turns in place toward the target, which moves no part of a disc.

    >>> command_of((0.1, 0.0), (1.0, 0.0), (0.0, 0.0), 0.0, 0.1, 2.84)
    (0.1, 0.0)
    >>> command_of((0.0, 0.0), (0.0, 1.0), (0.0, 0.0), 0.0, 0.1, 2.84)  # turn in place
    (0.0, 2.84)
    """
    vx, vy = float(velocity[0]), float(velocity[1])
    speed = math.hypot(vx, vy)
    if speed > 1e-9:
        turn = 2.0 * wrap(math.atan2(vy, vx) - heading)
        return clip_command(speed * max(math.cos(turn / 2), 0.0), turn / dt)
    d = (float(target[0]) - position[0], float(target[1]) - position[1])
    if math.hypot(*d) < 1e-9:
        return (0.0, 0.0)
    rate = wrap(math.atan2(d[1], d[0]) - heading) / dt
    return clip_command(0.0, max(-max_turn_rate, min(max_turn_rate, rate)))


def serve_robot(
    scenario: Scenario,
    robot_id: int,
    namespace: str,
    node: RosNode,
    transport,
    settings: BridgeSettings,
    engine=None,
    should_stop: Callable[[], bool] = lambda: False,
    start: tuple[float, float, float] | None = None,
) -> dict:
    """Drive robot ``robot_id`` (ROS namespace ``namespace``) until stopped; a summary
    (with ``poses_received`` and ``cmd_vel_readers``, the robot's matched command
    readers at the end: 0 and 0 when nothing of the robot was heard)."""
    from buvc.engines.protocol import make_engine

    engine = make_engine(scenario, "grid") if engine is None else engine
    team = scenario.robots
    start = start or (float(team.positions[robot_id][0]), float(team.positions[robot_id][1]), 0.0)
    radius, lam = float(team.radii[robot_id]), float(team.uncertainties[robot_id])
    pose_in = node.reader(ODOM if settings.pose == "odom" else AMCL_POSE, namespace)
    cmd = CMD_VEL_STAMPED if settings.stamped else CMD_VEL
    cmd_out = node.writer(RELAY_CMD_VEL if settings.watchdog else cmd, namespace)
    if settings.watchdog:  # to the robot's watchdog; refuse to start without one
        wait_for_watchdogs([cmd_out], [namespace], should_stop=should_stop)
    state = AgentState.initial(scenario, robot_id)
    period = 1.0 / settings.rate
    # listen 1 s before moving, so the neighbours are known first
    agent = AgentSettings(
        max_speed=scenario.controller.max_speed, listen_steps=math.ceil(1.0 / period)
    )
    est, driven, rejected, steps = None, 0.0, 0, 0
    heard: set[int] = set()
    last = (0.0, 0.0)
    t0 = time.monotonic()
    dt = period

    limits = Limits.from_scenario(scenario)
    rejections = Rejections()

    def accept(msg: RobotState, wall: float) -> bool:
        """The world's validation of a neighbour's state (the message itself is used as
        sent): its radius may be its own grown by its pose-error bound (at most
        ``MAX_GROWTH``), its λ any in [0, 1] (AMCL's, from the covariance)."""
        checked = msg
        if 0 <= msg.id < len(limits.radii):
            nominal = limits.radii[msg.id]
            if nominal <= msg.radius <= nominal + MAX_GROWTH:
                checked = replace(msg, radius=nominal, uncertainty=limits.uncertainties[msg.id])
        why = check_state(checked, limits, wall)
        rejections.add(why)
        return why is None

    def send(v: float, w: float) -> None:
        nonlocal last
        v, w = clip_command(v, w)
        stamped = settings.stamped or settings.watchdog
        cmd_out.write(msgs.twist_stamped(time.time(), v, w) if stamped else msgs.twist(v, w))
        last = (v, w)

    try:
        while not should_stop():
            now = time.monotonic()
            if settings.max_time is not None and now - t0 >= settings.max_time:
                break
            for sample in pose_in.take():
                new = read_pose(sample, settings.pose, start, lam, now, settings.sigma_full)
                if new is None:
                    rejected += 1
                    continue
                if est is not None and settings.pose == "odom":
                    driven += math.hypot(new.x - est.x, new.y - est.y)
                    new = replace(new, error=POSE_ERROR + settings.odom_drift * driven)
                est = new
            neighbours = [
                m for m in transport.poll() if isinstance(m, RobotState) and accept(m, time.time())
            ]
            heard.update(m.id for m in neighbours if m.id != robot_id)
            if est is None or now - est.received > settings.pose_timeout:
                send(0.0, 0.0)  # no pose, no plan
            else:
                wall = time.time()
                pose = Pose(
                    robot_id,
                    (est.x, est.y),
                    est.heading,
                    wall,
                    steps,
                    (est.speed * math.cos(est.heading), est.speed * math.sin(est.heading)),
                )
                state = replace(state, radius=radius + est.error, uncertainty=est.uncertainty)
                plan = scenario.replace(controller=dataclasses.replace(scenario.controller, dt=dt))
                state, command, mine = agent_step(
                    state, pose, neighbours, wall, plan, engine, agent
                )
                transport.publish(mine)
                send(
                    *command_of(
                        command.velocity,
                        command.target,
                        (est.x, est.y),
                        est.heading,
                        dt,
                        scenario.controller.max_turn_rate or 2.84,
                    )
                )
                steps += 1
            tick = now + period
            transport.wait(max(0.0, tick - time.monotonic()))
            time.sleep(max(0.0, tick - time.monotonic()))
            dt = max(period, time.monotonic() - now)
    finally:
        send(0.0, 0.0)
        cmd_out.flush(1.0)
    return {
        "id": robot_id,
        "namespace": namespace,
        "steps": steps,
        "poses_received": pose_in.received,
        "cmd_vel_readers": cmd_out.matched(),
        "rejected_poses": rejected,
        "rejected_states": rejections.as_dict(),
        "neighbours_heard": sorted(heard),
        "last_command": list(last),
        "position": None if est is None else [est.x, est.y],
        "seconds": round(time.monotonic() - t0, 3),
        "area": state.area,
        "known": list(state.known),
        "driven": round(driven, 3),
        "lambda": lam,
        "error_bound": None if est is None else round(float(est.error), 4),
    }


__all__ = ["command_of", "serve_robot"]
