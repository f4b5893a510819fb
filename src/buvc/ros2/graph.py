"""The ROS 2 graph: what makes a DDS participant show in ``ros2 node list`` and ``info``.

A ROS 2 node on ``rmw_cyclonedds_cpp`` announces itself in three ways, reproduced here:

- its participant's USER_DATA is ``enclave=<enclave>;`` (:func:`participant_user_data`);
- on Jazzy (REP-2011), the USER_DATA of each of its readers and writers is
  ``typehash=RIHS01_<sha256>;``, the hash of the endpoint's message type
  (:func:`endpoint_user_data`); Humble announces no hash;
- the participant publishes, on the DDS topic ``ros_discovery_info`` (no ``rt/``
  prefix; reliable, transient local, keep last 1), one
  ``rmw_dds_common/msg/ParticipantEntitiesInfo``: its own GID and, per node, the node's
  namespace, name and the GIDs of its readers and writers (:func:`entities_info`).

A GID is the endpoint's 16-byte DDS GUID, padded with zeros to the distro's
``rmw_dds_common/msg/Gid`` (16 bytes on Jazzy, 24 on Humble) as ``rmw_cyclonedds_cpp``'s
``convert_guid_to_gid`` does (:func:`gid`). ``ros2 node info`` then lists as the node's
publishers and subscriptions the endpoints discovered (DCPSPublication,
DCPSSubscription) whose GUIDs are those GIDs.

>>> split_node_name("/tb3_0/buvc_agent")
('/tb3_0', 'buvc_agent')
>>> split_node_name("/buvc_terminal")
('/', 'buvc_terminal')
>>> endpoint_user_data("std_msgs/msg/String", "jazzy")
b'typehash=RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18;'
>>> endpoint_user_data("std_msgs/msg/String", "humble")
b''
>>> parse_user_data(b"enclave=/;typehash=RIHS01_ab;")
{'enclave': '/', 'typehash': 'RIHS01_ab'}
"""

from __future__ import annotations

import uuid
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from ..comms.dds_qos import TopicQos
from . import msgdefs
from .topics import NamespaceError, check_namespace

#: The DDS topic of ``rmw_dds_common``'s graph cache (no ``rt/``: not a ROS topic).
DISCOVERY_TOPIC = "ros_discovery_info"
DISCOVERY_TYPE = "rmw_dds_common/msg/ParticipantEntitiesInfo"
#: rmw_cyclonedds_cpp's publisher of it: reliable, transient local, keep last 1.
DISCOVERY_QOS = TopicQos(reliable=True, depth=1, transient_local=True)
#: The longest node name or namespace (``NodeEntitiesInfo``: ``string<=256``).
NAME_MAX = 256


@dataclass(frozen=True)
class NodeEntities:
    """One node of a participant: its fully qualified name and its endpoints' GUIDs."""

    name: str
    readers: tuple[uuid.UUID, ...] = ()
    writers: tuple[uuid.UUID, ...] = ()


def split_node_name(fqn: str) -> tuple[str, str]:
    """``(namespace, name)`` of a fully qualified node name ``/ns/.../name``.

    Raises
    ------
    NamespaceError
        If a part breaks ROS 2's name rules or the name is longer than 256 characters.
    """
    namespace, _, name = ("/" + fqn.strip("/")).rpartition("/")
    check_namespace(namespace)
    if not name or len(fqn) > NAME_MAX:
        raise NamespaceError(f"ROS node name {fqn!r}: a name /ns/name of at most {NAME_MAX}")
    check_namespace(name)
    return namespace or "/", name


def node_name(name: str, namespace: str = "") -> str:
    """The fully qualified name of node ``name`` in ``namespace``.

    >>> node_name("buvc_agent", "tb3_1"), node_name("buvc_terminal")
    ('/tb3_1/buvc_agent', '/buvc_terminal')
    """
    ns = check_namespace(namespace)
    return f"/{ns}/{name}" if ns else f"/{name}"


def check_node_name(fqn: str) -> str:
    """``fqn`` as ``/ns/name``, checked (:func:`split_node_name`).

    >>> check_node_name("tb3_0/buvc_watchdog")
    '/tb3_0/buvc_watchdog'
    """
    namespace, name = split_node_name(fqn)
    return node_name(name, namespace)


def gid_size(distro: str) -> int:
    """The bytes of ``rmw_dds_common/msg/Gid`` in ``distro`` (16 Jazzy, 24 Humble)."""
    (data,) = msgdefs.fields("rmw_dds_common/msg/Gid", distro)
    assert data.size is not None
    return data.size


def gid(guid: uuid.UUID | bytes, distro: str) -> bytes:
    """The ROS 2 GID of a DDS entity: its GUID's 16 bytes, then zeros to the Gid's size.

    >>> gid(uuid.UUID(int=1), "humble").hex()
    '000000000000000000000000000000010000000000000000'
    """
    raw = guid.bytes if isinstance(guid, uuid.UUID) else bytes(guid)
    size = gid_size(distro)
    if len(raw) != 16:
        raise ValueError(f"a DDS GUID has 16 bytes, got {len(raw)}")
    return raw + bytes(size - len(raw))


def participant_user_data(enclave: str = "/") -> bytes:
    """The USER_DATA of a ROS 2 participant: ``enclave=<enclave>;``."""
    return f"enclave={enclave};".encode()


def endpoint_user_data(typename: str, distro: str) -> bytes:
    """The USER_DATA of a reader or writer of ``typename``: the type hash on Jazzy
    (rmw_dds_common's ``encode_type_hash_for_user_data_qos``), nothing on Humble."""
    if msgdefs.check_distro(distro) == "humble":
        return b""
    return f"typehash={msgdefs.type_hash(typename, distro)};".encode()


def parse_user_data(data: bytes | None) -> dict[str, str]:
    """The ``key=value;`` pairs of a ROS 2 USER_DATA (the rest ignored, as rmw does)."""
    out: dict[str, str] = {}
    for item in (data or b"").decode("utf-8", "replace").split(";"):
        key, sep, value = item.partition("=")
        if sep and key:
            out[key] = value
    return out


def entities_info(participant: uuid.UUID, nodes: Iterable[NodeEntities], distro: str) -> Any:
    """The ``ParticipantEntitiesInfo`` sample of a participant holding ``nodes``."""
    struct = msgdefs.idl_type(DISCOVERY_TYPE, distro)
    gid_t = msgdefs.idl_type("rmw_dds_common/msg/Gid", distro)
    node_t = msgdefs.idl_type("rmw_dds_common/msg/NodeEntitiesInfo", distro)

    def gids(guids: Sequence[uuid.UUID]) -> list[Any]:
        return [gid_t(data=list(gid(g, distro))) for g in guids]

    infos = []
    for node in nodes:
        namespace, name = split_node_name(node.name)
        infos.append(
            node_t(
                node_namespace=namespace,
                node_name=name,
                reader_gid_seq=gids(node.readers),
                writer_gid_seq=gids(node.writers),
            )
        )
    return struct(gid=gid_t(data=list(gid(participant, distro))), node_entities_info_seq=infos)
