"""The message layer: messages, transports, and DDS.

- :mod:`buvc.comms.messages`: the four message types and their ROS 2 IDL mapping;
- :mod:`buvc.comms.transport`: the :class:`Transport` protocol and the deterministic
  :class:`InMemoryBus`;
- :mod:`buvc.comms.dds`: :class:`DdsTransport` over Cyclone DDS (``pip install 'buvc[dds]'``).

The DDS names are imported lazily, so ``import buvc.comms`` works without ``cyclonedds``.
This layer has no dependency on the geometry code.
"""

from typing import Any

from .bus import BusStats, InMemoryBus, InMemoryEndpoint
from .messages import (
    ALL_ROBOTS,
    CONTROL_KINDS,
    TOPICS,
    Command,
    Control,
    Message,
    Pose,
    RobotState,
    dds_topic_name,
    topic_of,
)
from .transport import Transport, TransportClosedError

_DDS_NAMES = frozenset({"DdsTransport", "TopicQos", "DEFAULT_QOS", "pid_domain_id"})

__all__ = [
    "ALL_ROBOTS",
    "CONTROL_KINDS",
    "TOPICS",
    "BusStats",
    "Command",
    "Control",
    "InMemoryBus",
    "InMemoryEndpoint",
    "Message",
    "Pose",
    "RobotState",
    "Transport",
    "TransportClosedError",
    "dds_topic_name",
    "topic_of",
    *sorted(_DDS_NAMES),
]


def __getattr__(name: str) -> Any:
    """``buvc.comms.DdsTransport`` etc., imported from :mod:`.dds` on first access."""
    if name in _DDS_NAMES:
        from . import dds

        return getattr(dds, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
