"""What DDS discovery says about the robots' topics: cmd_vel's type, and intruders.

Every participant announces its readers and writers (the builtin topics
``DCPSSubscription`` and ``DCPSPublication``: topic, type name, the endpoint's and its
participant's GUIDs). :class:`Graph` keeps them for the topics watched;
two pure functions read them:

- :func:`command_type`: the type a robot's ``cmd_vel`` is read as (``turtlebot3_node``
  on Humble reads ``geometry_msgs/msg/Twist``, on Jazzy ``TwistStamped``), so the
  terminal writes what the robot takes; no reader, or a reader of another type, is an
  error naming the robot and the fix;
- :func:`intrusions`: more writers on a robot's ``odom``, ``amcl_pose`` or ``cmd_vel``
  than the robot's own (one on ``odom`` and ``amcl_pose``, none but ours on
  ``cmd_vel``): a foreign writer, named by its participant's GUID.

On plain DDS nothing refuses such a writer: it is only detected (docs/robots.md,
"Intrusion detection"); ``--secure`` permissions refuse it.

>>> twist = Endpoint("w1", "p1", "geometry_msgs::msg::dds_::Twist_")
>>> command_type([twist], "p0")
'geometry_msgs/msg/Twist'
>>> mine = Endpoint("w0", "p0", "nav_msgs::msg::dds_::Odometry_")
>>> robot = Endpoint("w2", "p2", "nav_msgs::msg::dds_::Odometry_")
>>> intrusions({"rt/a/odom": [mine, robot]}, {"rt/a/odom": 1}, "p0")
[]
>>> spy = Endpoint("w3", "p3", "nav_msgs::msg::dds_::Odometry_")
>>> [(i.topic, i.writer.participant) for i in intrusions(
...     {"rt/a/odom": [robot, spy]}, {"rt/a/odom": 1}, "p0", {"rt/a/odom": "w2"})]
[('/a/odom', 'p3')]
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from ..errors import BuvcError

#: DDS type names (as rosidl_typesupport and rmw_cyclonedds form them) of cmd_vel's types.
DDS_TYPES = {
    "geometry_msgs::msg::dds_::Twist_": "geometry_msgs/msg/Twist",
    "geometry_msgs::msg::dds_::TwistStamped_": "geometry_msgs/msg/TwistStamped",
}
_ALIVE = 16  # DDS_IST_ALIVE


class CommandTypeError(BuvcError):
    """A robot's cmd_vel has no reader, or readers of a type the terminal cannot write."""


@dataclass(frozen=True)
class Endpoint:
    """A reader or writer as discovery announces it: its GUID, its participant's GUID,
    its DDS type name and its instance handle (a sample's ``publication_handle``)."""

    guid: str
    participant: str
    type_name: str
    handle: int = 0


@dataclass(frozen=True)
class Intrusion:
    """A foreign writer on a watched topic (ROS name)."""

    topic: str
    writer: Endpoint

    def line(self) -> str:
        """The one line ``buvc ros`` and ``buvc agent --ros`` end with."""
        return (
            f"intrusion: {self.topic} has a foreign writer (participant "
            f"{self.writer.participant}, writer {self.writer.guid}); every robot was sent "
            "zero. Plain DDS cannot refuse such a writer; --secure permissions do "
            "(docs/robots.md)"
        )


def ros_name(dds_topic: str) -> str:
    """``rt/a/odom`` -> ``/a/odom``.

    >>> ros_name("rt/tb3_0/cmd_vel")
    '/tb3_0/cmd_vel'
    """
    return dds_topic[2:] if dds_topic.startswith("rt/") else dds_topic


def command_type(readers: Iterable[Endpoint], own: str) -> str | None:
    """The ROS type of a robot's ``cmd_vel`` readers (other participants' than ``own``):
    ``None`` while there is none.

    Raises
    ------
    CommandTypeError
        If a reader's type is neither ``Twist`` nor ``TwistStamped``, or both are read.
    """
    found = {r.type_name for r in readers if r.participant != own}
    if not found:
        return None
    unknown = sorted(t for t in found if t not in DDS_TYPES)
    if unknown:
        raise CommandTypeError(f"read as {unknown[0]}, neither Twist nor TwistStamped")
    if len(found) > 1:
        raise CommandTypeError("read as both Twist and TwistStamped")
    return DDS_TYPES[found.pop()]


def intrusions(
    writers: Mapping[str, Sequence[Endpoint]],
    allowed: Mapping[str, int],
    own: str,
    bound: Mapping[str, str] | None = None,
    trusted: Mapping[str, Iterable[str]] | None = None,
) -> list[Intrusion]:
    """The foreign writers on the watched topics.

    ``writers`` maps a DDS topic to the writers alive on it (oldest first), ``allowed``
    each watched topic to how many writers of other participants than ``own`` (and than
    the topic's ``trusted`` participants) it may have, ``bound`` a topic to the GUID of
    the writer its samples are taken from. The writers beyond the allowed number are
    foreign, the bound one never.

    >>> dog = Endpoint("w5", "p5", "geometry_msgs::msg::dds_::Twist_")
    >>> spy = Endpoint("w6", "p6", "geometry_msgs::msg::dds_::Twist_")
    >>> [i.writer.guid for i in intrusions(
    ...     {"rt/a/cmd_vel": [spy, dog]}, {"rt/a/cmd_vel": 0}, "p0",
    ...     trusted={"rt/a/cmd_vel": ["p5"]})]
    ['w6']
    """
    out: list[Intrusion] = []
    for topic, limit in allowed.items():
        ok = {own, *(trusted or {}).get(topic, ())}
        others = [w for w in writers.get(topic, ()) if w.participant not in ok]
        if len(others) <= limit:
            continue
        keep = (bound or {}).get(topic)
        ordered = sorted(others, key=lambda w: w.guid != keep)  # the bound one first
        out.extend(Intrusion(ros_name(topic), w) for w in ordered[limit:])
    return out


class Graph:
    """The readers and writers of the watched DDS topics, as discovery announces them.

    Parameters
    ----------
    participant
        The DDS participant whose discovery is read (a :class:`~buvc.ros2.node.RosNode`'s).
    topics
        The DDS topic names to keep (``rt/<ns>/cmd_vel`` ...).
    """

    def __init__(self, participant: Any, topics: Iterable[str]) -> None:
        from cyclonedds.builtin import (
            BuiltinDataReader,
            BuiltinTopicDcpsPublication,
            BuiltinTopicDcpsSubscription,
        )

        self.own = str(participant.guid)
        self.topics = set(topics)
        self._pubs = BuiltinDataReader(participant, BuiltinTopicDcpsPublication)
        self._subs = BuiltinDataReader(participant, BuiltinTopicDcpsSubscription)
        self.writers: dict[str, dict[str, Endpoint]] = {t: {} for t in self.topics}
        self.readers: dict[str, dict[str, Endpoint]] = {t: {} for t in self.topics}

    def poll(self) -> None:
        """Take what discovery announced since the last call (never blocks)."""
        for reader, table in ((self._pubs, self.writers), (self._subs, self.readers)):
            while True:
                batch = reader.take(N=256)
                for e in batch:
                    if e.topic_name not in self.topics:
                        continue
                    info = e.sample_info
                    guid = str(e.key)
                    if int(info.instance_state) != _ALIVE:
                        table[e.topic_name].pop(guid, None)
                        continue
                    table[e.topic_name][guid] = Endpoint(
                        guid, str(e.participant_key), e.type_name, int(info.instance_handle)
                    )
                if len(batch) < 256:
                    break

    def writer_guid(self, topic: str, handle: int) -> str | None:
        """The GUID of the writer of ``topic`` with instance handle ``handle``."""
        for w in self.writers.get(topic, {}).values():
            if w.handle == handle:
                return w.guid
        return None

    def writers_of(self) -> dict[str, list[Endpoint]]:
        """Each watched topic's writers alive."""
        return {t: list(ws.values()) for t, ws in self.writers.items()}

    def readers_of(self, topic: str) -> list[Endpoint]:
        """``topic``'s readers alive."""
        return list(self.readers.get(topic, {}).values())


__all__ = [
    "DDS_TYPES",
    "CommandTypeError",
    "Endpoint",
    "Graph",
    "Intrusion",
    "command_type",
    "intrusions",
    "ros_name",
]
