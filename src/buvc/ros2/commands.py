"""The robots' command topics of ``buvc ros`` and ``buvc agent --ros``, and the watch on
their pose and command topics.

:class:`CommandLink` writes each robot's ``/<ns>/cmd_vel`` in the type its reader
takes, found in discovery (:func:`~buvc.ros2.discovery.command_type`) unless
``stamped`` forces it, and shaped for the robot (:mod:`~buvc.ros2.shaping`).
:meth:`CommandLink.intrusion` reports the first foreign writer on a robot's ``odom``,
``amcl_pose`` or ``cmd_vel`` (:func:`~buvc.ros2.discovery.intrusions`).
"""

from __future__ import annotations

import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from . import msgs
from .discovery import CommandTypeError, Graph, Intrusion, command_type, intrusions
from .node import Publisher, RosNode, Subscription
from .shaping import Actuator, realised, to_send
from .topics import AMCL_POSE, CMD_VEL, CMD_VEL_STAMPED, ODOM, RELAY_CMD_VEL, dds_topic
from .watchdog import wait_for_watchdogs

#: How long a robot heard on its odometry may take to show its cmd_vel reader (s).
READER_TIMEOUT = 5.0


class CommandLink:
    """Command writers to robots ``namespaces``, typed from discovery.

    Parameters
    ----------
    node
        The terminal's (or agent's) :class:`~buvc.ros2.node.RosNode`.
    namespaces
        The robots' namespaces.
    actuator
        The robots' limits and resolution.
    stamped
        ``True``/``False`` force ``TwistStamped``/``Twist``; ``None``: as discovered.
    recorder
        An open :class:`~buvc.ros2.recording.McapRecorder`, or ``None``.
    watchdog
        Command through each robot's ``buvc watchdog NS``: write its relay topic
        (:data:`~buvc.ros2.topics.RELAY_CMD_VEL`, stamped), which only we may write;
        the watchdog is then the robot's one writer of ``cmd_vel``.
    """

    def __init__(
        self,
        node: RosNode,
        namespaces: Sequence[str],
        actuator: Actuator,
        stamped: bool | None = None,
        recorder: Any = None,
        watchdog: bool = False,
    ) -> None:
        self.node = node
        self.namespaces = tuple(namespaces)
        self.actuator = actuator
        self.stamped = stamped
        self.record = recorder
        self.watchdog = watchdog
        names = (ODOM.name, AMCL_POSE.name, CMD_VEL.name, RELAY_CMD_VEL.name)
        self.graph = Graph(node.participant, [dds_topic(t, ns) for ns in namespaces for t in names])
        self.allowed = {
            **{dds_topic(t, ns): 1 for ns in namespaces for t in (ODOM.name, AMCL_POSE.name)},
            # none but ours (or, with watchdogs, the watchdog: the participant reading
            # our relay) of cmd_vel and of the relay
            **{dds_topic(CMD_VEL.name, ns): 0 for ns in namespaces},
            **{dds_topic(RELAY_CMD_VEL.name, ns): 0 for ns in namespaces},
        }
        self.writers: list[Publisher | None] = [None] * len(self.namespaces)
        self.types: list[str | None] = [None] * len(self.namespaces)
        if watchdog:
            self.writers = [node.writer(RELAY_CMD_VEL, ns) for ns in self.namespaces]
            self.types = [RELAY_CMD_VEL.typename] * len(self.namespaces)
        self.last: list[tuple[float, float]] = [(0.0, 0.0)] * len(self.namespaces)

    # -- discovery -----------------------------------------------------------------

    def poll_types(self) -> bool:
        """Open the writer of every robot whose cmd_vel reader discovery now shows;
        ``True`` once every robot has one. Never blocks.

        Raises
        ------
        CommandTypeError
            A reader of another type than Twist/TwistStamped, or than ``stamped`` forces.
        """
        self.graph.poll()
        if self.watchdog:
            return True  # the relay writers exist; their readers: find()
        for i, ns in enumerate(self.namespaces):
            if self.writers[i] is not None:
                continue
            try:
                kind = command_type(
                    self.graph.readers_of(dds_topic(CMD_VEL.name, ns)), self.graph.own
                )
            except CommandTypeError as e:
                raise CommandTypeError(
                    f"robot {ns}: /{ns}/cmd_vel is {e}; only those can be written"
                ) from None
            if kind is None:
                continue
            stamped = kind.endswith("TwistStamped")
            if self.stamped is not None and self.stamped != stamped:
                flag = "--stamped" if self.stamped else "--no-stamped"
                raise CommandTypeError(
                    f"robot {ns}: /{ns}/cmd_vel is read as {kind}, not as {flag} says: "
                    f"drop {flag} (the type is found by itself)"
                )
            self.types[i] = kind
            self.writers[i] = self.node.writer(CMD_VEL_STAMPED if stamped else CMD_VEL, ns)
        return all(w is not None for w in self.writers)

    def no_reader(self, timeout: float) -> CommandTypeError:
        """The error of the first robot without a cmd_vel reader after ``timeout`` s."""
        ns = next(n for n, w in zip(self.namespaces, self.writers, strict=True) if w is None)
        return CommandTypeError(
            f"robot {ns}: no reader on /{ns}/cmd_vel within {timeout:g} s of its "
            f"odometry (domain {self.node.domain_id}): start its turtlebot3 bringup "
            f"in namespace {ns}, or check its ROS_DOMAIN_ID and namespace"
        )

    def find(self, should_stop: Callable[[], bool], timeout: float = READER_TIMEOUT) -> None:
        """Find each robot's cmd_vel type and open its writer (:meth:`poll_types`),
        waiting up to ``timeout`` s, then up to as long for the writers to match.

        Raises
        ------
        CommandTypeError
            One line naming the robot and the fix: no reader within ``timeout`` s, a
            reader of another type, or of another type than ``stamped`` forces.
        KeyboardInterrupt
            If ``should_stop()`` while waiting.
        """
        if self.watchdog:  # each relay writer must have matched the robot's watchdog
            writers = [w for w in self.writers if w is not None]
            wait_for_watchdogs(writers, self.namespaces, should_stop=should_stop)
            return
        deadline = time.monotonic() + timeout
        while not self.poll_types():
            if should_stop():
                raise KeyboardInterrupt
            if time.monotonic() >= deadline:
                raise self.no_reader(timeout)
            time.sleep(0.05)
        endpoints: list[Publisher | Subscription] = [w for w in self.writers if w is not None]
        self.node.wait_matched(endpoints, timeout=timeout)

    def intrusion(self, bound: Mapping[str, int] | None = None) -> Intrusion | None:
        """The first foreign writer on a robot's topics, or ``None``.

        ``bound`` maps a DDS topic to the instance handle of the writer its samples are
        taken from (that one is the robot's own, whichever came first).
        """
        self.graph.poll()
        guids = {}
        for topic, handle in (bound or {}).items():
            guid = self.graph.writer_guid(topic, handle)
            if guid is not None:
                guids[topic] = guid
        trusted = {}
        if self.watchdog:  # a robot's watchdog is the participant that reads our relay
            for ns in self.namespaces:
                readers = self.graph.readers_of(dds_topic(RELAY_CMD_VEL.name, ns))
                trusted[dds_topic(CMD_VEL.name, ns)] = [r.participant for r in readers]
        found = intrusions(self.graph.writers_of(), self.allowed, self.graph.own, guids, trusted)
        return found[0] if found else None

    # -- commands ------------------------------------------------------------------

    def send(self, i: int, v: float, w: float) -> tuple[float, float]:
        """Publish ``(v, w)`` to robot ``i``: clipped to its limits and truncated to its
        resolution (:func:`~buvc.ros2.shaping.realised`), sent as it will truncate it;
        returns what it will drive."""
        v, w = realised(v, w, self.actuator)
        writer, kind = self.writers[i], self.types[i]
        if writer is None or kind is None:
            return (v, w)  # no reader found yet: nothing to write to
        sv, sw = to_send(v, w, self.actuator)
        t = time.time()
        stamped = kind.endswith("TwistStamped")
        msg = msgs.twist_stamped(t, sv, sw) if stamped else msgs.twist(sv, sw)
        writer.write(msg)
        self.last[i] = (v, w)
        if self.record is not None:
            self.record.write(f"/{self.namespaces[i]}/{writer.topic.name}", kind, msg, t)
        return (v, w)

    def stop_all(self, ack_timeout: float = 1.0) -> None:
        """Send every robot zero velocity and wait for the acknowledgements."""
        for i in range(len(self.writers)):
            try:
                self.send(i, 0.0, 0.0)
            except Exception:  # noqa: BLE001 - keep stopping the others
                pass
        for pub in self.writers:
            if pub is not None:
                pub.flush(ack_timeout)

    def summary(self) -> dict:
        """Each robot's cmd_vel type and matched readers now."""
        return {
            ns: {"type": kind, "matched_readers": 0 if w is None else w.matched()}
            for ns, kind, w in zip(self.namespaces, self.types, self.writers, strict=True)
        }


__all__ = ["READER_TIMEOUT", "CommandLink", "CommandTypeError"]
