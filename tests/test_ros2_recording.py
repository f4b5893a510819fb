"""``--record FILE.mcap``: read back with the ``mcap`` reader and mcap-ros2-support."""

from __future__ import annotations

import json
import subprocess
import sys
from collections import Counter

import numpy as np
import pytest

pytest.importorskip("mcap_ros2")
import yaml  # noqa: E402
from mcap.reader import make_reader  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402

from buvc.cli import main  # noqa: E402

SMALL = """\
name: rec-small
domain: {rectangle: [0, 0, 2, 1]}
obstacles:
  - circle: {center: [1.0, 0.5], radius: 0.15}
density: {constant: 1.0}
robots:
  defaults: {radius: 0.05, uncertainty: 0.5}
  positions: [[0.2, 0.2], [0.2, 0.8], [0.4, 0.5]]
cells: {kind: buvc}
grid: {resolution: 0.02}
controller: {type: single_integrator, dt: 0.1, max_speed: 0.5}
stop: {tolerance: 0.01, max_iterations: 40}
"""


def read_mcap(path):
    """``(messages, attachments, header profile)``: messages as (topic, schema, encodings,
    decoded) tuples, decoded by mcap-ros2-support from the file's own ros2msg schemas."""
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        profile = reader.get_header().profile
        messages = [
            (ch.topic, schema.name, schema.encoding, ch.message_encoding, dec)
            for schema, ch, _, dec in reader.iter_decoded_messages()
        ]
        attachments = {a.name: a.data for a in reader.iter_attachments()}
    return messages, attachments, profile


def _check_recording(rec, summary):
    """The file of a run of SMALL: every topic, type and count, and the values against
    the run's own summary (decoded from the file's schemas, not buvc's)."""
    k = summary["iterations"] + 1
    messages, attachments, profile = read_mcap(rec)
    assert profile == "ros2"
    assert {(encoding, message_encoding) for _, _, encoding, message_encoding, _ in messages} == {
        ("ros2msg", "cdr")
    }
    types = {topic: schema for topic, schema, *_ in messages}
    assert types == {
        "/map": "nav_msgs/msg/OccupancyGrid",
        "/buvc/poses": "geometry_msgs/msg/PoseArray",
        "/buvc/cmd": "buvc_msgs/msg/Command",
        "/buvc/cells": "visualization_msgs/msg/MarkerArray",
        "/buvc/metrics": "buvc_msgs/msg/Metrics",
        "/tf": "tf2_msgs/msg/TFMessage",
    }
    counts = Counter(topic for topic, *_ in messages)
    assert counts == {
        "/map": 1,
        "/buvc/poses": k,
        "/buvc/cmd": 3 * k,
        "/buvc/cells": k,
        "/buvc/metrics": k,
        "/tf": k,
    }
    by_topic: dict[str, list] = {}
    for topic, _, _, _, msg in messages:
        by_topic.setdefault(topic, []).append(msg)
    grid = by_topic["/map"][0]
    assert grid.info.width * grid.info.height == len(grid.data)
    data = np.asarray(grid.data).reshape(grid.info.height, grid.info.width)
    # the obstacle's centre (1.0, 0.5) is occupied, a corner near (0.1, 0.1) free
    res, ox, oy = grid.info.resolution, grid.info.origin.position.x, grid.info.origin.position.y
    assert data[int((0.5 - oy) / res), int((1.0 - ox) / res)] == 100
    assert data[int((0.1 - oy) / res), int((0.1 - ox) / res)] == 0
    final = by_topic["/buvc/poses"][-1]
    got = [[p.position.x, p.position.y] for p in final.poses]
    assert np.allclose(got, summary["final_positions"])
    assert by_topic["/buvc/poses"][0].header.frame_id == "map"
    cells = by_topic["/buvc/cells"][0].markers
    assert cells[0].action == 3 and {m.ns for m in cells[1:]} == {"cells", "targets"}
    outline = [m for m in cells if m.ns == "cells" and m.id == 0 and m.action == 0][0]
    assert outline.type == 4 and (outline.points[0].x, outline.points[0].y) == (
        outline.points[-1].x,
        outline.points[-1].y,
    )
    last = by_topic["/buvc/metrics"][-1]
    assert last.iteration == k - 1 and np.isclose(last.cost, summary["cost"])
    assert np.isclose(
        min(m.min_pair_gap for m in by_topic["/buvc/metrics"]), summary["min_pair_gap"]
    )
    assert json.loads(attachments["metrics.json"])["summary"]["iterations"] == k - 1
    # /tf: map -> each robot's frame, where /buvc/poses puts it
    for tf, poses in zip(by_topic["/tf"], by_topic["/buvc/poses"], strict=True):
        assert [x.header.frame_id for x in tf.transforms] == ["map"] * 3
        assert [x.child_frame_id for x in tf.transforms] == [
            f"robot_{i}/base_footprint" for i in range(3)
        ]
        got = [(x.transform.translation.x, x.transform.translation.y) for x in tf.transforms]
        assert got == [(p.position.x, p.position.y) for p in poses.poses]
    check_bag(rec, "jazzy", dict(counts))


QOS_FIELDS = {
    "history",
    "depth",
    "reliability",
    "durability",
    "deadline",
    "lifespan",
    "liveliness",
    "liveliness_lease_duration",
    "avoid_ros_namespace_conventions",
}
LATCHED_TOPICS = {"/map", "/buvc/map"}


def _check_qos(profiles: list, topic: str, distro: str) -> None:
    """A channel's offered QoS as rosbag2 reads it back (rosbag2_storage's qos.cpp)."""
    (qos,) = profiles
    assert set(qos) == QOS_FIELDS, topic
    for key in ("deadline", "lifespan", "liveliness_lease_duration"):
        assert set(qos[key]) == {"sec", "nsec"}
    latched = topic in LATCHED_TOPICS or topic.endswith("/amcl_pose")
    if distro == "jazzy":  # by name: rmw's *_to_str
        assert (qos["history"], qos["reliability"]) == ("keep_last", "reliable")
        assert qos["durability"] == ("transient_local" if latched else "volatile"), topic
    else:  # Humble: rmw's enum values
        assert (qos["history"], qos["reliability"]) == (1, 1)
        assert qos["durability"] == (1 if latched else 2), topic
    assert qos["depth"] == (1 if latched else 100 if topic == "/tf" else 10)


def check_bag(path, distro: str, counts: dict[str, int]) -> None:
    """The file as a rosbag2 MCAP bag: channel metadata, the ``rosbag2`` record, and
    rosbags' AnyReader (its own decoder, the bag's schemas) reading every message."""
    from rosbags.highlevel import AnyReader
    from rosbags.interfaces import QosDurability
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore({"jazzy": Stores.ROS2_JAZZY, "humble": Stores.ROS2_HUMBLE}[distro])
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        channels = list(summary.channels.values())
        records = list(reader.iter_metadata())
    for ch in channels:
        _check_qos(yaml.safe_load(ch.metadata["offered_qos_profiles"]), ch.topic, distro)
        schema = summary.schemas[ch.schema_id].name
        if distro == "jazzy":
            if not schema.startswith("buvc_msgs/"):
                assert ch.metadata["topic_type_hash"] == store.hash_rihs01(schema)
        else:
            assert "topic_type_hash" not in ch.metadata
    (record,) = [r for r in records if r.name == "rosbag2"]
    if distro == "humble":
        assert record.metadata == {"ROS_DISTRO": "humble"}
    else:
        meta = yaml.safe_load(record.metadata["serialized_metadata"])
        assert (meta["version"], meta["storage_identifier"], meta["ros_distro"]) == (
            9,
            "mcap",
            "jazzy",
        )
        assert meta["message_count"] == sum(counts.values())
        assert meta["relative_file_paths"] == [path.name]
        assert meta["files"][0]["message_count"] == sum(counts.values())
        listed = {
            t["topic_metadata"]["name"]: t["message_count"]
            for t in meta["topics_with_message_count"]
        }
        assert listed == counts
        for t in meta["topics_with_message_count"]:
            m = t["topic_metadata"]
            _check_qos(m["offered_qos_profiles"], m["name"], "jazzy")
            assert m["serialization_format"] == "cdr"
            assert m["type_description_hash"].startswith("RIHS01_")
    with AnyReader([path], default_typestore=store) as bag:
        decoded = Counter()
        for conn, _, raw in bag.messages():
            bag.deserialize(raw, conn.msgtype)
            decoded[conn.topic] += 1
        assert dict(decoded) == counts
        durability = {c.topic: c.ext.offered_qos_profiles[0].durability for c in bag.connections}
        for topic, value in durability.items():
            latched = topic in LATCHED_TOPICS or topic.endswith("/amcl_pose")
            assert value == (QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE)


def test_run_record_decodes_with_the_expected_topics_types_and_counts(tmp_path, capsys):
    scenario = tmp_path / "small.yaml"
    scenario.write_text(SMALL)
    rec = tmp_path / "run.mcap"
    assert main(["run", str(scenario), "--json", "--quiet", "--record", str(rec)]) == 0
    _check_recording(rec, json.loads(capsys.readouterr().out))


@pytest.mark.dds
def test_swarm_record_decodes_with_the_expected_topics_types_and_counts(tmp_path):
    """``buvc swarm --record``: the world process writes the same log from its record."""
    scenario = tmp_path / "small.yaml"
    scenario.write_text(SMALL)
    rec = tmp_path / "swarm.mcap"
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "buvc",
            "swarm",
            str(scenario),
            "--local",
            "--json",
            "--record",
            str(rec),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert summary["iterations"] == 40  # max_iterations: the whole run is in the file
    _check_recording(rec, summary)


def test_record_into_a_missing_folder_is_one_error_line(tmp_path, capsys):
    assert main(["run", "paper-1", "--record", str(tmp_path / "no" / "x.mcap")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("buvc: error: --record") and err.count("\n") == 1


def counts_of(path) -> dict[str, int]:
    """Messages per topic of an MCAP file."""
    with open(path, "rb") as f:
        return dict(Counter(ch.topic for _, ch, _ in make_reader(f).iter_messages()))


@pytest.mark.parametrize("distro", ["jazzy", "humble"])
def test_recorder_writes_each_distros_bag(tmp_path, distro):
    """McapRecorder alone: a latched map, /tf, a project type; explicit QoS kept."""
    from buvc.ros2 import msgs
    from buvc.ros2.recording import McapRecorder, write_tf
    from buvc.ros2.topics import LATCHED

    path = tmp_path / f"{distro}.mcap"
    with McapRecorder(path, distro=distro) as rec:
        grid = msgs.occupancy_grid(1.0, np.zeros((2, 3), dtype=np.int8), 0.5, (0, 0, 0))
        rec.write("/map", "nav_msgs/msg/OccupancyGrid", grid, 1.0)
        for k in range(3):
            write_tf(
                rec, 1.0 + k, {"a/base_footprint": (k, 0.0, 0.1), "b/base_footprint": (0, k, 0)}
            )
        rec.write(
            "/x/amcl_pose",
            "geometry_msgs/msg/PoseWithCovarianceStamped",
            msgs.pose_with_covariance_stamped(2.0, 0, 0, 0, [0.0] * 36),
            2.0,
            qos=LATCHED,
        )
    check_bag(path, distro, {"/map": 1, "/tf": 3, "/x/amcl_pose": 1})
    if distro == "jazzy":
        with open(path, "rb") as f:
            (record,) = list(make_reader(f).iter_metadata())
        meta = yaml.safe_load(record.metadata["serialized_metadata"])
        assert meta["starting_time"] == {"nanoseconds_since_epoch": 10**9}
        assert meta["duration"] == {"nanoseconds": 2 * 10**9}
