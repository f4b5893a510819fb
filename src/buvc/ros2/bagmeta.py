"""What ``ros2 bag`` stores beside the messages of an MCAP bag, per distro.

rosbag2's MCAP storage plugin (``rosbag2_storage_mcap``) writes

- per channel, the metadata ``offered_qos_profiles``: the YAML list of the QoS profiles
  the topic's publishers offered (:func:`qos_yaml`), which ``ros2 bag play`` gives its
  own publishers (a latched ``/map`` replays latched); on Jazzy also
  ``topic_type_hash``, the type's RIHS01 hash;
- one metadata record named ``rosbag2``: on Jazzy ``serialized_metadata``, the YAML of the
  bag's ``BagMetadata`` (version 9: topics with their QoS, hash and message count, start,
  duration, files, ``ros_distro``; :func:`serialized_metadata`), on Humble only
  ``ROS_DISTRO``.

Jazzy writes the QoS policies by name (``keep_last``, ``reliable``, ``transient_local``,
metadata version 9), Humble by number (rmw's enums: reliable 1, transient local 1,
volatile 2, keep last 1, automatic 1). An unset duration is rmw's infinite one,
``{sec: 9223372036, nsec: 854775807}``.

>>> from buvc.ros2.topics import LATCHED
>>> print(qos_yaml([LATCHED], "jazzy"))  # doctest: +ELLIPSIS
- history: keep_last
  depth: 1
  reliability: reliable
  durability: transient_local
  deadline:
    sec: 9223372036
    nsec: 854775807
...
>>> qos_profile(LATCHED, "humble")["durability"]
1
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import yaml

from ..comms.dds_qos import TopicQos
from .msgdefs import check_distro

#: rmw's ``RMW_DURATION_INFINITE`` as rosbag2 writes it.
INFINITE = {"sec": 9223372036, "nsec": 854775807}
#: The ``BagMetadata`` version rosbag2 writes on Jazzy.
METADATA_VERSION = 9

# rmw's enums (rmw/types.h) as Humble's rosbag2 writes them, by number.
_HUMBLE = {
    "keep_last": 1,
    "reliable": 1,
    "best_effort": 2,
    "transient_local": 1,
    "volatile": 2,
    "automatic": 1,
}


def qos_profile(qos: TopicQos, distro: str) -> dict[str, Any]:
    """One offered QoS profile as rosbag2 writes it (Jazzy: names; Humble: numbers)."""
    names = {
        "history": "keep_last",
        "reliability": "reliable" if qos.reliable else "best_effort",
        "durability": "transient_local" if qos.transient_local else "volatile",
        "liveliness": "automatic",
    }
    if check_distro(distro) == "humble":
        values: dict[str, Any] = {k: _HUMBLE[v] for k, v in names.items()}
    else:
        values = names
    return {
        "history": values["history"],
        "depth": int(qos.depth),
        "reliability": values["reliability"],
        "durability": values["durability"],
        "deadline": dict(INFINITE),
        "lifespan": dict(INFINITE),
        "liveliness": values["liveliness"],
        "liveliness_lease_duration": dict(INFINITE),
        "avoid_ros_namespace_conventions": False,
    }


def _dump(data: Any) -> str:
    return str(yaml.safe_dump(data, sort_keys=False, default_flow_style=False)).rstrip("\n")


def qos_yaml(profiles: Iterable[TopicQos], distro: str) -> str:
    """The channel metadata ``offered_qos_profiles``: a YAML list of profiles."""
    return _dump([qos_profile(q, distro) for q in profiles])


def channel_metadata(qos: TopicQos, type_hash: str, distro: str) -> dict[str, str]:
    """The metadata of one channel, as rosbag2's MCAP storage writes it in ``distro``."""
    out = {"offered_qos_profiles": qos_yaml([qos], distro)}
    if check_distro(distro) != "humble":
        out["topic_type_hash"] = type_hash
    return out


def serialized_metadata(
    *,
    file_name: str,
    topics: Sequence[Mapping[str, Any]],
    start_ns: int,
    end_ns: int,
    distro: str,
) -> str:
    """The Jazzy ``BagMetadata`` YAML of a one-file bag.

    ``topics``: per channel ``name``, ``type``, ``qos`` (a :class:`TopicQos`),
    ``type_hash`` and ``count``; ``start_ns`` / ``end_ns``: the first and last log times.
    """
    count = sum(int(t["count"]) for t in topics)
    duration = {"nanoseconds": max(0, end_ns - start_ns)}
    start = {"nanoseconds_since_epoch": start_ns}
    meta = {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": duration,
        "starting_time": start,
        "message_count": count,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t["name"],
                    "type": t["type"],
                    "serialization_format": "cdr",
                    "offered_qos_profiles": [qos_profile(t["qos"], distro)],
                    "type_description_hash": t["type_hash"],
                },
                "message_count": int(t["count"]),
            }
            for t in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [
            {
                "path": file_name,
                "starting_time": start,
                "duration": duration,
                "message_count": count,
            }
        ],
        "custom_data": {},
        "ros_distro": distro,
    }
    return _dump(meta)


def rosbag2_record(distro: str, **bag: Any) -> dict[str, str]:
    """The ``rosbag2`` metadata record's map in ``distro`` (``bag``: as for
    :func:`serialized_metadata`; Humble writes only ``ROS_DISTRO``)."""
    if check_distro(distro) == "humble":
        return {"ROS_DISTRO": "humble"}
    return {"serialized_metadata": serialized_metadata(distro=distro, **bag)}
