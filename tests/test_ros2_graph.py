"""The ROS 2 graph: ``ros_discovery_info`` and USER_DATA as a ROS 2 tool reads them.

A real ``buvc turtlebot`` process (node ``/<ns>/turtlebot3_node``) is watched from this
process by what ``ros2 node list`` / ``ros2 node info`` use: a reader of
``ros_discovery_info`` whose type is written here from rmw_dds_common's ``.msg`` files
(not from ``buvc.ros2.msgdefs``), its raw CDR bytes decoded by mcap-ros2-support, and the
DDS discovery topics (DCPSParticipant, DCPSPublication, DCPSSubscription). The type
hashes are checked against a ``rosbags`` type store of each distro.
"""

from __future__ import annotations

import os
import time
import uuid

import pytest

pytest.importorskip("cyclonedds")
rosbags_typesys = pytest.importorskip("rosbags.typesys")
mcap_dynamic = pytest.importorskip("mcap_ros2._dynamic")

from cyclonedds.builtin import (  # noqa: E402
    BuiltinDataReader,
    BuiltinTopicDcpsParticipant,
    BuiltinTopicDcpsPublication,
    BuiltinTopicDcpsSubscription,
)
from cyclonedds.idl import make_idl_struct  # noqa: E402
from cyclonedds.idl import types as t  # noqa: E402
from cyclonedds.idl.annotations import final  # noqa: E402
from cyclonedds.qos import Policy, Qos  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402
from cyclonedds.util import duration  # noqa: E402

from buvc.comms.dds import pid_domain_id  # noqa: E402
from buvc.ros2 import graph  # noqa: E402
from buvc.ros2.node import RosNode  # noqa: E402
from ros2_support import finish, turtlebot  # noqa: E402

pytestmark = pytest.mark.dds

GID_BYTES = {"jazzy": 16, "humble": 24}
STORES = {"jazzy": rosbags_typesys.Stores.ROS2_JAZZY, "humble": rosbags_typesys.Stores.ROS2_HUMBLE}


def _msg_text(distro: str) -> str:
    """rmw_dds_common's msg/*.msg of ``distro`` (github ros2/rmw_dds_common), as a schema."""
    sep = "=" * 80
    return (
        "Gid gid\nNodeEntitiesInfo[] node_entities_info_seq\n"
        f"{sep}\nMSG: rmw_dds_common/Gid\nchar[{GID_BYTES[distro]}] data\n"
        f"{sep}\nMSG: rmw_dds_common/NodeEntitiesInfo\n"
        "string<=256 node_namespace\nstring<=256 node_name\n"
        "Gid[] reader_gid_seq\nGid[] writer_gid_seq\n"
    )


def _raw_reader_type(distro: str) -> type:
    """``ParticipantEntitiesInfo`` written out for Cyclone by hand; ``deserialize`` keeps
    the raw bytes, so the reader hands them over undecoded."""

    def struct(name: str, fields: dict) -> type:
        return final(make_idl_struct(f"{name}_", f"rmw_dds_common::msg::dds_::{name}_", fields))

    gid = struct("Gid", {"data": t.array[t.uint8, GID_BYTES[distro]]})
    node = struct(
        "NodeEntitiesInfo",
        {
            "node_namespace": t.bounded_str[256],
            "node_name": t.bounded_str[256],
            "reader_gid_seq": t.sequence[gid],
            "writer_gid_seq": t.sequence[gid],
        },
    )
    info = struct(
        "ParticipantEntitiesInfo", {"gid": gid, "node_entities_info_seq": t.sequence[node]}
    )
    info.deserialize = classmethod(lambda cls, data, **kw: Raw(data))  # type: ignore[attr-defined]
    return info


class Raw(bytes):
    """A sample's bytes (a subclass: the reader attaches its ``sample_info``)."""


def _unsigned(data) -> bytes:
    return bytes(v & 0xFF for v in data)  # mcap-ros2-support reads char as int8


class Watcher:
    """What a ROS 2 tool sees of the domain."""

    def __init__(self, domain: int, distro: str) -> None:
        # the domain on loopback as the processes open it (--local), outside the ROS graph
        self.node = RosNode(domain)
        self.p = self.node.participant
        topic = Topic(self.p, "ros_discovery_info", _raw_reader_type(distro))
        qos = Qos(
            Policy.Reliability.Reliable(duration(seconds=1)),
            Policy.Durability.TransientLocal,
            Policy.History.KeepAll,  # as rmw's reader: the topic is keyless
            Policy.DataRepresentation(use_cdrv0_representation=True),
        )
        self.info = DataReader(self.p, topic, qos=qos)
        self.decode = mcap_dynamic.generate_dynamic(
            "rmw_dds_common/msg/ParticipantEntitiesInfo", _msg_text(distro)
        )["rmw_dds_common/msg/ParticipantEntitiesInfo"]
        self.participants = BuiltinDataReader(self.p, BuiltinTopicDcpsParticipant)
        self.pubs = BuiltinDataReader(self.p, BuiltinTopicDcpsPublication)
        self.subs = BuiltinDataReader(self.p, BuiltinTopicDcpsSubscription)
        self.seen: dict[str, dict] = {"participants": {}, "pubs": {}, "subs": {}}
        self.latest = None
        self.nodes: dict[bytes, list[str]] = {}  # participant GID -> its nodes

    def poll(self) -> None:
        for raw in self.info.take(N=64):
            if isinstance(raw, Raw):
                self.latest = self.decode(raw)
                self.nodes[_unsigned(self.latest.gid.data)] = [
                    f"{n.node_namespace.rstrip('/')}/{n.node_name}"
                    for n in self.latest.node_entities_info_seq
                ]
        for key, reader in (
            ("participants", self.participants),
            ("pubs", self.pubs),
            ("subs", self.subs),
        ):
            for s in reader.take(N=256):
                if hasattr(s, "key"):
                    self.seen[key][s.key] = s


def _user_data(sample) -> bytes:
    return sample.qos[Policy.Userdata].data if Policy.Userdata in sample.qos else b""


@pytest.mark.parametrize("distro", ["jazzy", "humble"])
def test_turtlebot_is_a_ros2_node(tmp_path, distro):
    domain = pid_domain_id(os.getpid() + {"jazzy": 31, "humble": 32}[distro])
    store = rosbags_typesys.get_typestore(STORES[distro])
    watcher = Watcher(domain, distro)
    bot = turtlebot(
        "tb3_4", domain, tmp_path, "--pose", "0,0,0", "--max-time", "15", "--distro", distro
    )
    try:
        deadline = time.monotonic() + 12
        node = None
        while time.monotonic() < deadline:
            time.sleep(0.1)
            watcher.poll()
            info = watcher.latest
            if info is None or not info.node_entities_info_seq:
                continue
            node = info.node_entities_info_seq[0]
            ours = {uuid.UUID(bytes=_unsigned(info.gid.data)[:16])}
            pubs = {k for k, s in watcher.seen["pubs"].items() if s.participant_key in ours}
            subs = {k for k, s in watcher.seen["subs"].items() if s.participant_key in ours}
            if len(node.writer_gid_seq) == 1 and len(node.reader_gid_seq) == 1 and len(pubs) == 2:
                if len(subs) == 1 and ours <= set(watcher.seen["participants"]):
                    break
        else:
            pytest.fail(f"no complete ros_discovery_info / discovery within 12 s: {node}")
    finally:
        finish([bot])
        watcher.node.close()
    assert (node.node_namespace, node.node_name) == ("/tb3_4", "turtlebot3_node")
    assert len(info.gid.data) == GID_BYTES[distro]
    gids = {
        kind: [_unsigned(g.data) for g in seq]
        for kind, seq in (("writers", node.writer_gid_seq), ("readers", node.reader_gid_seq))
    }
    for g in [_unsigned(info.gid.data), *gids["writers"], *gids["readers"]]:
        assert len(g) == GID_BYTES[distro] and g[16:] == bytes(GID_BYTES[distro] - 16)
    # the GIDs are the GUIDs of the endpoints DDS discovery shows for that participant
    pub, sub = watcher.seen["pubs"], watcher.seen["subs"]
    writers = {uuid.UUID(bytes=g[:16]) for g in gids["writers"]}
    readers = {uuid.UUID(bytes=g[:16]) for g in gids["readers"]}
    assert readers == subs and writers < pubs
    assert {pub[w].topic_name for w in writers} == {"rt/tb3_4/odom"}
    assert {sub[r].topic_name for r in readers} == {"rt/tb3_4/cmd_vel"}
    assert {pub[w].topic_name for w in pubs - writers} == {"ros_discovery_info"}
    (participant,) = ours
    assert _user_data(watcher.seen["participants"][participant]) == b"enclave=/;"
    # USER_DATA: the type hash on Jazzy (rosbags' hash of the distro's definition)
    for sample in [*(pub[k] for k in pubs), *(sub[k] for k in subs)]:
        pkg, _, _, name = sample.type_name.split("::")  # pkg::msg::dds_::Name_
        expected = store.hash_rihs01(f"{pkg}/msg/{name[:-1]}")
        want = {"typehash": expected} if distro == "jazzy" else {}
        assert graph.parse_user_data(_user_data(sample)) == want, sample.topic_name


def test_gid_and_names():
    guid = uuid.uuid4()
    assert graph.gid(guid, "jazzy") == guid.bytes
    assert graph.gid(guid, "humble") == guid.bytes + bytes(8)
    assert graph.check_node_name("buvc_terminal") == "/buvc_terminal"
    for bad in ("/", "/0bad/x", "/a/b-c", "/" + "a" * 300):
        with pytest.raises(graph.NamespaceError):
            graph.split_node_name(bad)


def test_node_announces_every_endpoint():
    """An in-process RosNode: one announcement at start, one per endpoint after."""
    from buvc.ros2.topics import CMD_VEL, ODOM

    with RosNode(pid_domain_id(os.getpid() + 33), node="/x/buvc_agent") as node:
        assert node.announced == 1
        node.reader(ODOM, "x")
        node.writer(CMD_VEL, "x")
        assert node.announced == 3
        entities = node.entities()
        assert entities.readers == (node._subscriptions[0].guid,)
        assert entities.writers == (node._publishers[0].guid,)
    with RosNode(pid_domain_id(os.getpid() + 34)) as anonymous:
        anonymous.reader(ODOM, "x")
        assert anonymous.announced == 0 and anonymous.entities() is None


def test_terminal_and_robots_are_listed(tmp_path):
    """``buvc ros --distro humble --record`` and two ``buvc turtlebot --distro humble``:
    ``ros2 node list`` would show ``/buvc_terminal`` and each ``/<ns>/turtlebot3_node``;
    the recording is a Humble bag (QoS by number, no hash) with /tf to each robot's
    frame, read back by rosbags and mcap-ros2-support."""
    import subprocess

    from ros2_support import BUVC, TWO_STARTS, two_room
    from test_ros2_recording import check_bag, counts_of, read_mcap

    domain = pid_domain_id(os.getpid() + 35)
    names = [f"g{os.getpid()}_{i}" for i in range(2)]
    watcher = Watcher(domain, "humble")
    bots = [
        turtlebot(ns, domain, tmp_path, "--pose", ",".join(map(str, p)), "--distro", "humble")
        for ns, p in zip(names, TWO_STARTS, strict=True)
    ]
    argv = [*BUVC, "ros", str(two_room(tmp_path)), "--robots", ",".join(names), "--local"]
    record = tmp_path / "ros.mcap"
    argv += ["--domain", str(domain), "--max-time", "2", "--distro", "humble"]
    argv += ["--record", str(record)]
    ros = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        while ros.poll() is None:
            watcher.poll()
            time.sleep(0.05)
    finally:
        ends = finish([ros, *bots])
        watcher.node.close()
    assert ros.returncode == 0, ends[0][1]
    listed = sorted(n for nodes in watcher.nodes.values() for n in nodes)
    assert listed == sorted(["/buvc_terminal", *(f"/{ns}/turtlebot3_node" for ns in names)])
    counts = counts_of(record)
    assert counts["/tf"] == counts["/buvc/poses"] > 0
    check_bag(record, "humble", counts)
    messages, _, _ = read_mcap(record)
    tfs = [tf for topic, *_, tf in messages if topic == "/tf"]
    assert {x.child_frame_id for tf in tfs for x in tf.transforms} == {
        f"{ns}/base_footprint" for ns in names
    }


def test_unknown_distro_is_one_error_line(capsys):
    from buvc.cli import main

    for argv in (
        ["turtlebot", "--namespace", "a", "--pose", "0,0,0", "--distro", "iron"],
        ["ros", "paper-1", "--robots", "a", "--distro", "rolling"],
    ):
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith("buvc: error:") and "--distro" in err and err.count("\n") == 1


def test_one_topic_one_type_in_a_node():
    """Opening cmd_vel as Twist then as TwistStamped in one node is refused, not mixed."""
    from buvc.errors import BuvcError
    from buvc.ros2.node import RosNode
    from buvc.ros2.topics import CMD_VEL, CMD_VEL_STAMPED

    with RosNode(pid_domain_id(os.getpid() + 34), "local", name="buvc-test-types") as node:
        node.writer(CMD_VEL, "tb3_0")
        node.writer(CMD_VEL, "tb3_0")  # the same type again is fine
        with pytest.raises(BuvcError, match="already open as geometry_msgs/msg/Twist"):
            node.writer(CMD_VEL_STAMPED, "tb3_0")
