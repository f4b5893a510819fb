"""The quality of service of buvc's DDS topics (``docs/dds.md``, QoS).

- ``state``, ``pose``, ``cmd``: **best effort**. They are periodic samples superseded by
  the next step's; a retransmitted old state only arrives late and, on Wi-Fi, delays the
  fresh ones behind it. A lost sample costs one step of staleness, which the runtime
  tolerates (hold the last command; neighbours' uncertainty buffers).
- ``control``: **reliable** (``start``/``stop``/``kill`` are rare and must arrive);
  volatile, so a late joiner is never replayed an old ``kill``.
- All: ``KeepLast(depth)``. The topics are keyless (as in ROS 2), so one reader's history
  is shared by *all* writers of a topic: ``depth`` bounds the samples kept between two
  ``poll()`` calls for the whole team, not per robot (:func:`team_qos` scales it).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, replace
from types import MappingProxyType
from typing import Any

from cyclonedds.qos import Policy, Qos
from cyclonedds.util import duration

__all__ = ["DEFAULT_QOS", "TopicQos", "team_qos"]


@dataclass(frozen=True)
class TopicQos:
    """The QoS of one topic's reader and writer.

    Parameters
    ----------
    reliable
        Reliable (retransmit until acknowledged) or best-effort delivery. Both sides of
        a topic must agree: a reliable reader does not match a best-effort writer.
    depth
        ``KeepLast`` history depth of the reader and the writer (``>= 1``).
    max_blocking_ms
        How long a reliable ``publish`` may block when the writer's history is full.
    transient_local
        Transient-local durability (a writer keeps its last ``depth`` samples for readers
        that join later, as ROS 2's ``map`` and ``amcl_pose``) instead of volatile.
    """

    reliable: bool = False
    depth: int = 64
    max_blocking_ms: float = 100.0
    transient_local: bool = False

    def __post_init__(self) -> None:
        if int(self.depth) != self.depth or self.depth < 1:
            raise ValueError(f"depth must be an integer >= 1, got {self.depth!r}")

    def qos(self, *, ignore_local: bool = True, extra: Iterable[Any] = ()) -> Qos:
        """The Cyclone :class:`~cyclonedds.qos.Qos` for a reader or writer of the topic
        (plus the ``extra`` policies)."""
        policies: list[Any] = [
            Policy.Reliability.Reliable(duration(milliseconds=self.max_blocking_ms))
            if self.reliable
            else Policy.Reliability.BestEffort,
            Policy.History.KeepLast(int(self.depth)),
            (
                Policy.Durability.TransientLocal
                if self.transient_local
                else Policy.Durability.Volatile
            ),
            # XCDR1 ("plain CDR"), the representation ROS 2's rmw_cyclonedds_cpp uses.
            Policy.DataRepresentation(use_cdrv0_representation=True),
        ]
        if ignore_local:
            policies.append(Policy.IgnoreLocal.Participant)
        return Qos(*policies, *extra)


#: The default QoS of each topic (see the module docstring for why).
DEFAULT_QOS: Mapping[str, TopicQos] = MappingProxyType(
    {
        "control": TopicQos(reliable=True, depth=32),
        "pose": TopicQos(reliable=False, depth=64),
        "state": TopicQos(reliable=False, depth=64),
        "cmd": TopicQos(reliable=False, depth=64),
    }
)


def team_qos(robots: int, base: Mapping[str, TopicQos] = DEFAULT_QOS) -> dict[str, TopicQos]:
    """``base`` with each periodic topic's depth raised for a team of ``robots``.

    On a keyless topic every robot's sample of a step lands in one reader history; a
    process that is not scheduled while the team's burst arrives (100 agents on two
    cores) must still find its own pose in it. The depth is kept at ``4 * robots + 8``
    samples at least (four steps of the whole team).

    >>> team_qos(100)["pose"].depth, team_qos(4)["pose"].depth, team_qos(100)["control"].depth
    (408, 64, 32)
    """
    want = 4 * int(robots) + 8
    return {
        t: q if t == "control" or q.depth >= want else replace(q, depth=want)
        for t, q in base.items()
    }
