"""``buvc run --foxglove``: a real server process watched by an independent client.

The client is the ``websockets`` library speaking the Foxglove WebSocket protocol as its
spec says (JSON ``serverInfo`` / ``advertise`` / ``subscribe``; binary opcode 1 message
data: subscription id u32, log time u64, payload), and decodes the protobuf payloads
with the ``protobuf`` library from the descriptors the server advertises.
"""

from __future__ import annotations

import asyncio
import base64
import json
import os
import re
import signal
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

websockets = pytest.importorskip("websockets")
pytest.importorskip("foxglove")
pb_pool = pytest.importorskip("google.protobuf.descriptor_pool")
shapely = pytest.importorskip("shapely")
from google.protobuf import descriptor_pb2, message_factory  # noqa: E402

SRC = str(Path(__file__).resolve().parents[1] / "src")
PROTOCOLS = ["foxglove.websocket.v1", "foxglove.sdk.v1"]  # the SDK's name for v1 today


def buvc(*args: str, **kw) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": SRC}
    return subprocess.Popen(
        [sys.executable, "-m", "buvc", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        **kw,
    )


def decoder(channel: dict):
    """A function bytes -> message for a protobuf channel, from its advertised schema."""
    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel["schema"]))
    pool = pb_pool.DescriptorPool()
    for f in fds.file:
        pool.Add(f)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(channel["schemaName"]))
    return cls.FromString


async def watch(port: int, seconds: float) -> tuple[dict, dict, str, list]:
    """serverInfo, channels by topic, the subprotocol, and (topic, payload) in order."""
    url = f"ws://127.0.0.1:{port}"
    async with websockets.connect(url, subprotocols=PROTOCOLS, max_size=None) as ws:
        info = json.loads(await ws.recv())
        channels: dict = {}
        while len(channels) < 6:
            msg = json.loads(await ws.recv())
            if msg["op"] == "advertise":
                channels.update({c["topic"]: c for c in msg["channels"]})
        subs = [{"id": 100 + k, "channelId": c["id"]} for k, c in enumerate(channels.values())]
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        by_sub = {s["id"]: t for s, t in zip(subs, channels, strict=True)}
        got = []
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            try:
                data = await asyncio.wait_for(ws.recv(), timeout=end - time.monotonic())
            except TimeoutError:
                break
            if isinstance(data, bytes):
                assert data[0] == 1  # message data
                sub, _log_time = struct.unpack_from("<IQ", data, 1)
                got.append((by_sub[sub], data[13:]))
        return info, channels, ws.subprotocol, got


@pytest.fixture
def served():
    proc = buvc("run", "paper-2", "--foxglove", "127.0.0.1:0", "--realtime", "--quiet")
    line = proc.stderr.readline()
    m = re.search(r"ws://127\.0\.0\.1:(\d+)", line)
    assert m, line + proc.stderr.read()
    yield proc, int(m.group(1))
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
    proc.communicate(timeout=30)


def test_independent_client_decodes_cells_and_poses(served):
    proc, port = served
    info, channels, proto, got = asyncio.run(watch(port, 3.0))
    assert proto in PROTOCOLS and info["op"] == "serverInfo" and info["name"] == "buvc paper-2"
    assert {t: c["schemaName"] for t, c in channels.items()} == {
        "/buvc/world": "foxglove.SceneUpdate",
        "/buvc/scene": "foxglove.SceneUpdate",
        "/buvc/robots": "foxglove.PosesInFrame",
        "/buvc/targets": "foxglove.PosesInFrame",
        "/tf": "foxglove.FrameTransforms",
        "/buvc/metrics": "buvc.Metrics",
    }
    assert channels["/buvc/metrics"]["encoding"] == "json"
    decode = {t: decoder(c) for t, c in channels.items() if c["encoding"] == "protobuf"}
    topics = [t for t, _ in got]
    assert "/buvc/world" in topics and topics.count("/buvc/metrics") >= 4  # 4 Hz, 3 s

    world = decode["/buvc/world"](next(p for t, p in got if t == "/buvc/world"))
    outline = [(p.x, p.y) for p in world.entities[0].lines[0].points]
    assert shapely.Polygon(outline).equals(shapely.box(0, 0, 5, 5))

    frames = 0
    for k, (topic, payload) in enumerate(got):
        if topic != "/buvc/robots" or k + 2 >= len(got) or k < 2:
            continue
        poses = decode[topic](payload)
        assert poses.frame_id == "map"
        p = np.array([[q.position.x, q.position.y] for q in poses.poses])
        assert p.shape == (9, 2)
        # the scene of the same frame came just before: disc i at pose i, cell i holds it
        scene = decode["/buvc/scene"](got[k - 1][1])
        cells = []
        for i, ent in enumerate(scene.entities):
            assert ent.id == f"robot_{i}" and ent.frame_id == "map"
            disc = ent.cylinders[0].pose.position
            assert (disc.x, disc.y) == (p[i, 0], p[i, 1])
            cell = shapely.Polygon([(v.x, v.y) for v in ent.lines[0].points])
            assert cell.buffer(1e-9).contains(shapely.Point(p[i]))
            cells.append(cell)
        for i in range(9):
            for j in range(i + 1, 9):
                assert cells[i].intersection(cells[j]).area < 1e-9  # cells never overlap
        # the transforms of the frame came first: map -> robot_<i>/base_footprint at pose i
        tf = decode["/tf"](got[k - 2][1])
        assert [x.child_frame_id for x in tf.transforms] == [
            f"robot_{i}/base_footprint" for i in range(9)
        ]
        assert all(x.parent_frame_id == "map" for x in tf.transforms)
        assert [(x.translation.x, x.translation.y) for x in tf.transforms] == [tuple(q) for q in p]
        # the metrics of the frame agree with the pair gap computed here from the poses
        m = json.loads(got[k + 2][1])
        d = np.hypot(*(p[:, None] - p[None]).transpose(2, 0, 1)) + np.eye(9) * 99
        assert m["min_pair_gap"] == pytest.approx(d.min() - 0.4, abs=1e-12)
        assert m["cost"] > 0 and m["iteration"] >= 0
        frames += 1
    assert frames >= 4
    assert proc.poll() is None  # still running, paced at dt = 0.25 s


def test_realtime_needs_foxglove_and_bad_address():
    p = buvc("run", "paper-2", "--realtime", "--quiet")
    out, err = p.communicate(timeout=60)
    assert p.returncode == 2 and err.strip().count("\n") == 0 and "--foxglove" in err
    p = buvc("run", "paper-2", "--foxglove", "localhost:99999", "--quiet")
    out, err = p.communicate(timeout=60)
    assert p.returncode == 2 and "PORT" in err and "Traceback" not in err


def test_port_in_use_is_one_line(served):
    _, port = served
    p = buvc("run", "paper-2", "--foxglove", f"127.0.0.1:{port}", "--quiet")
    out, err = p.communicate(timeout=60)
    assert p.returncode == 2 and "Traceback" not in err and f"127.0.0.1:{port}" in err


def test_layout_file_is_current_and_names_served_topics():
    from buvc.live.layout import layout_json
    from buvc.live.scene import TOPICS

    path = Path(__file__).resolve().parents[1] / "docs" / "foxglove-layout.json"
    text = path.read_text()
    assert text == layout_json(), "regenerate: python -m buvc.live.layout > " + str(path)
    doc = json.loads(text)
    three_d = doc["content"]["items"][0]["content"]
    assert three_d["panelType"] == "ThreeDee" and three_d["config"]["fixedFrame"] == "map"
    assert {TOPICS["world"], TOPICS["scene"], TOPICS["robots"]} <= set(three_d["config"]["topics"])
    plots = re.findall(r'"value": "([^"]+)"', text)
    assert plots and all(p.startswith(TOPICS["metrics"] + ".") for p in plots)


def test_record_writes_the_live_channels_beside_the_bag(tmp_path):
    """`buvc run --record run.mcap` also writes run.scene.mcap, the live view's channels,
    which decode (independently, from their own descriptors) to the run's positions; the
    bag itself stays readable by rosbags."""
    pytest.importorskip("mcap")
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader

    from buvc.cli import main

    rec, out = tmp_path / "run.mcap", tmp_path / "out"
    args = ["run", "paper-2", "--quiet", "--set", "grid.resolution=0.05"]
    assert main([*args, "--max-iterations", "6", "--record", str(rec), "--out", str(out)]) == 0
    positions = np.array(json.loads((out / "metrics.json").read_text())["trajectories"])
    with open(tmp_path / "run.scene.mcap", "rb") as f:
        poses, scenes, topics = [], 0, set()
        for schema, channel, message in make_reader(f).iter_messages():
            topics.add(channel.topic)
            decode = decoder({"schema": base64.b64encode(schema.data), "schemaName": schema.name})
            msg = decode(message.data)
            if channel.topic == "/buvc/robots":
                poses.append([[q.position.x, q.position.y] for q in msg.poses])
            elif channel.topic == "/buvc/scene":
                scenes += 1
                assert [e.id for e in msg.entities] == [f"robot_{i}" for i in range(9)]
    assert np.allclose(np.array(poses), positions)
    assert topics == {"/buvc/world", "/buvc/scene", "/buvc/robots", "/buvc/targets"}
    assert scenes == len(positions)
    with AnyReader([rec]) as bag:
        assert sum(1 for _ in bag.messages()) > 0


def test_swarm_frames_leave_out_a_crashed_robot():
    """The world's masked record (``buvc swarm``): after a crash the robot's column is
    empty and the scene draws only the robots left, each inside its own cell."""
    import buvc
    from buvc.cli._world import _with_view
    from buvc.live import scene
    from buvc.live.frame import frame_of
    from buvc.runtime.inmemory import run_inmemory

    sc = buvc.load("turtlebot-buvc", ["grid.resolution=0.05", "stop.max_iterations=40"])
    seen = []

    class View:  # stands in for LiveView.observe: keeps the frames it is handed
        def observe(self, recorder, partition, t):
            seen.append((frame_of(recorder, partition, t), t))

    run_inmemory(sc, kills=[(2, 1.0)], progress=_with_view(None, View()))
    frames = [f for f, _ in seen]
    assert [f.iteration for f in frames] == list(range(len(frames)))
    last = frames[-1]
    assert 2 not in last.present and len(last.present) == 3 and last.cells[2] is None
    update = scene.robots_update(last, [], seen[-1][1])
    schema = type(update).get_schema()
    decode = decoder({"schema": base64.b64encode(schema.data), "schemaName": schema.name})
    assert [e.id for e in decode(update.encode()).entities] == ["robot_0", "robot_1", "robot_3"]
    for i in last.present:
        cell = shapely.Polygon(last.cells[i])
        assert cell.buffer(1e-9).contains(shapely.Point(last.positions[i]))
