"""``buvc agent --ros NS``: one robot's decentralised agent on its own ROS 2 topics.

The agent of :mod:`buvc.runtime.agent` (:func:`~buvc.runtime.agent.agent_step`: its own
cell from the neighbours it hears, the core's target and safe step) with the robot's
own pose and velocity topics instead of a world process:

- its pose from ``/<ns>/odom`` (placed at the scenario start) or, with ``--pose amcl``,
  ``/<ns>/amcl_pose`` composed with the odometry since, read as by ``buvc ros``
  (:mod:`~buvc.ros2.pose_input`);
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
from ..comms.transport import poll_sourced
from ..runtime.agent import AgentSettings, AgentState, agent_step
from ..runtime.validate import Limits, Rejections, StateGate, admit_state, check_state
from .bridge import BridgeSettings
from .commands import READER_TIMEOUT, CommandLink
from .discovery import Intrusion
from .frames import wrap
from .node import RosNode
from .pose_input import (
    PoseTrack,
    bound_writers,
    config_of,
    estimate,
    odom_path,
    take_amcl,
    take_odom,
    writer_of,
)
from .shaping import Actuator, clip, dead_band
from .topics import AMCL_POSE, ODOM

#: The most a neighbour may grow its announced radius by (its pose-error bound, m).
MAX_GROWTH = 0.5


def command_of(
    velocity, target, position, heading: float, dt: float, limits: Actuator
) -> tuple[float, float]:
    """``(v, w)`` for an agent's :class:`~buvc.comms.messages.Command`.

    The agent sends only the step's velocity; with the unicycle controller that step
    runs along the mean of the old and new headings, so the turn is twice the angle
    from the heading to the step. A zero step (turning toward the target first, or
    held for safety) turns in place toward the target, which moves no part of a disc.

    >>> waffle = Actuator(0.26, 1.82)  # a Waffle's limits
    >>> command_of((0.1, 0.0), (1.0, 0.0), (0.0, 0.0), 0.0, 0.1, waffle)
    (0.1, 0.0)
    >>> command_of((0.0, 0.0), (0.0, 1.0), (0.0, 0.0), 0.0, 0.1, waffle)  # turn in place
    (0.0, 1.82)
    """
    vx, vy = float(velocity[0]), float(velocity[1])
    speed = math.hypot(vx, vy)
    if speed > 1e-9:
        turn = 2.0 * wrap(math.atan2(vy, vx) - heading)
        return clip(speed * max(math.cos(turn / 2), 0.0), turn / dt, limits)
    d = (float(target[0]) - position[0], float(target[1]) - position[1])
    if math.hypot(*d) < 1e-9:
        return (0.0, 0.0)
    return clip(0.0, wrap(math.atan2(d[1], d[0]) - heading) / dt, limits)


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
    odom_in = node.reader(ODOM, namespace)
    amcl_in = node.reader(AMCL_POSE, namespace) if settings.pose == "amcl" else None
    pose_cfg = config_of(settings, start, lam, scenario.controller.max_speed)
    track = PoseTrack()
    rejected_poses: dict[str, int] = {}
    state = AgentState.initial(scenario, robot_id)
    period = 1.0 / settings.rate
    # listen 1 s before moving, so the neighbours are known first
    agent = AgentSettings(
        max_speed=scenario.controller.max_speed, listen_steps=math.ceil(1.0 / period)
    )
    est, steps = None, 0
    heard: set[int] = set()
    t0 = time.monotonic()
    dt = period

    # A neighbour's pose error lets its reported position jump by up to MAX_GROWTH.
    limits = Limits.from_scenario(scenario, jump=MAX_GROWTH)
    rejections = Rejections()
    gate = StateGate()  # one writer per robot, serial numbers, physics

    def accept(msg: RobotState, source: str | None, wall: float) -> bool:
        """The world's validation of a neighbour's state (the message itself is used as
        sent): its radius may be its own grown by its pose-error bound (at most
        ``MAX_GROWTH``), its λ any in [0, 1] (AMCL's, from the covariance)."""
        checked = msg
        if 0 <= msg.id < len(limits.radii):
            nominal = limits.radii[msg.id]
            if nominal <= msg.radius <= nominal + MAX_GROWTH:
                checked = replace(msg, radius=nominal, uncertainty=limits.uncertainties[msg.id])
        nonlocal gate
        why = check_state(checked, limits, wall)
        if why is None:
            why, gate = admit_state(gate, msg, source, limits, wall, own=robot_id)
        rejections.add(why)
        return why is None

    act = Actuator.of(scenario, settings.quantum)
    band = dead_band(act, settings.latency)
    link = CommandLink(node, (namespace,), act, settings.stamped, watchdog=settings.watchdog)
    if settings.watchdog:  # to the robot's watchdog; refuse to start without one
        link.find(should_stop)
    intrusion: Intrusion | None = None
    first_odom: float | None = None

    def send(v: float, w: float) -> None:
        link.send(0, v, w)

    try:
        while not should_stop():
            now = time.monotonic()
            if settings.max_time is not None and now - t0 >= settings.max_time:
                break
            for sub, take in ((amcl_in, take_amcl), (odom_in, take_odom)):
                for sample in sub.take() if sub is not None else []:
                    track, why = take(track, pose_cfg, sample, writer_of(sample), now)
                    if why is not None:
                        rejected_poses[why] = rejected_poses.get(why, 0) + 1
            # cmd_vel's type from discovery; no reader soon after the odometry: exit 2
            first_odom = track.received if first_odom is None else first_odom
            if not link.poll_types() and first_odom is not None:
                if now - first_odom > READER_TIMEOUT:
                    raise link.no_reader(READER_TIMEOUT)
            intrusion = link.intrusion(bound_writers((namespace,), (track,)))
            if intrusion is not None:
                break  # every exit path sends zero (below)
            est = estimate(track, pose_cfg)
            neighbours = [
                m
                for m, src in poll_sourced(transport)
                if isinstance(m, RobotState) and accept(m, src, time.time())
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
                    state, pose, neighbours, wall, plan, engine, agent, gate.doubtful
                )
                transport.publish(mine)
                v, w = command_of(
                    command.velocity, command.target, (est.x, est.y), est.heading, dt, act
                )
                far = math.dist(command.target, (est.x, est.y))
                if far <= band:
                    v, w = 0.0, 0.0  # arrived: at rest within the dead band
                elif 0.0 < v < act.speed_quantum:
                    # one quantum at least (docs/robots.md): 1 mm in a 0.1 s period,
                    # within the 0.01 m least growth of the radius announced
                    v = act.speed_quantum * (1 + 1e-6)
                send(v, w)
                steps += 1
            tick = now + period
            transport.wait(max(0.0, tick - time.monotonic()))
            time.sleep(max(0.0, tick - time.monotonic()))
            dt = max(period, time.monotonic() - now)
    finally:
        link.stop_all(1.0)
    return {
        "id": robot_id,
        "namespace": namespace,
        "steps": steps,
        "poses_received": odom_in.received + (amcl_in.received if amcl_in else 0),
        "cmd_vel_readers": link.summary()[namespace]["matched_readers"],
        "cmd_vel_type": link.types[0],
        "intrusion": None if intrusion is None else intrusion.line(),
        "rejected_poses": sum(rejected_poses.values()),
        "rejected_pose_reasons": rejected_poses,
        "rejected_states": rejections.as_dict(),
        "neighbours_heard": sorted(heard),
        "last_command": list(link.last[0]),
        "position": None if est is None else [est.x, est.y],
        "seconds": round(time.monotonic() - t0, 3),
        "area": state.area,
        "known": list(state.known),
        "driven": round(odom_path(track), 3),
        "lambda": lam,
        "error_bound": None if est is None else round(float(est.error), 4),
    }


__all__ = ["command_of", "serve_robot"]
