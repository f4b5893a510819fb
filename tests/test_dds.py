"""The Cyclone DDS transport: IDL mapping, configs, and real round trips over loopback.

Tests that start DDS participants are marked ``dds`` (``pytest -m "not dds"`` skips them).
Every run uses its own domain id (derived from the pid), so parallel runs do not mix.
"""

from __future__ import annotations

import math
import os
import selectors
import subprocess
import time
import xml.etree.ElementTree as ET
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("cyclonedds")

from buvc.comms import (  # noqa: E402
    Command,
    Control,
    Pose,
    RobotState,
    Transport,
    TransportClosedError,
)
from buvc.comms.dds import (  # noqa: E402
    CONFIGS,
    DEFAULT_QOS,
    DdsTransport,
    TopicQos,
    config_xml,
    pid_domain_id,
)
from buvc.comms.messages import TOPICS, idl_types  # noqa: E402
from processes import echo_command  # noqa: E402

DOMAIN = pid_domain_id()
# Two runs whose pids map to the same domain are still kept apart by their topic names.
NS = f"buvc_test_{os.getpid()}"
CHILD_TIMEOUT = 15.0


def random_states(n: int, seed: int) -> list[RobotState]:
    rng = np.random.default_rng(seed)
    return [
        RobotState(
            int(i % 7),
            tuple(rng.uniform(-5, 5, 2)),
            tuple(rng.normal(0, 1, 2)),
            float(rng.uniform(0, 0.5)),
            float(rng.uniform(0, 1)),
            seq=i,
            stamp=time.time(),
        )
        for i in range(n)
    ]


def collect(transport: DdsTransport, want: int, timeout: float) -> list:
    got: list = []
    deadline = time.monotonic() + timeout
    while len(got) < want and time.monotonic() < deadline:
        if transport.wait(min(0.2, max(deadline - time.monotonic(), 0))):
            got += transport.poll()
    return got


# -- IDL mapping (no network) ---------------------------------------------------------

SAMPLES = [
    RobotState(3, (1.25, -2.5), (0.1, 0.2), 0.2, 0.75, seq=2**32 - 1, stamp=1.7e9),
    Pose(4, (0.0, 5.0), heading=-math.pi / 3, stamp=12.5, seq=8, velocity=(1e-9, -3.0)),
    Command(5, (2.0, 2.0), (0.0, -1.0), stamp=3.0, seq=9),
    Control("kill", 2, 4.5),
]


@pytest.mark.parametrize("msg", SAMPLES, ids=lambda m: type(m).__name__)
def test_idl_round_trip_is_exact_and_plain_cdr(msg):
    sample = msg.to_idl()
    data = sample.serialize()
    assert data[:2] in (b"\x00\x01", b"\x00\x00")  # XCDR1 (plain CDR) LE/BE: what ROS 2 uses
    back = type(msg).from_idl(type(sample).deserialize(data))
    assert back == msg


def test_idl_type_names_follow_ros2():
    names = {t: cls.__idl_typename__ for t, cls in idl_types().items()}
    assert names == {
        "state": "buvc_msgs::msg::dds_::RobotState_",
        "pose": "buvc_msgs::msg::dds_::Pose_",
        "cmd": "buvc_msgs::msg::dds_::Command_",
        "control": "buvc_msgs::msg::dds_::Control_",
    }
    for cls in idl_types().values():
        assert cls.__idl_annotations__.get("extensibility") == "final"


def test_idl_fields_match_message_fields():
    for topic, cls in TOPICS.items():
        idl_fields = [f.name for f in fields(idl_types()[topic])]
        assert idl_fields == [f.name for f in fields(cls)], topic


# -- configuration ----------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_packaged_configs_are_wellformed(name):
    text = config_xml(name)
    root = ET.fromstring(text)
    ns = {"c": "https://cdds.io/config"}
    assert root.find("c:Domain/c:General/c:AllowMulticast", ns).text == "false"
    assert root.findall("c:Domain/c:Discovery/c:Peers/c:Peer", ns)


def test_local_config_is_loopback_only():
    root = ET.fromstring(config_xml("local"))
    ns = {"c": "https://cdds.io/config"}
    interfaces = root.findall("c:Domain/c:General/c:Interfaces/c:NetworkInterface", ns)
    assert [i.get("address") for i in interfaces] == ["127.0.0.1"]
    peers = root.findall("c:Domain/c:Discovery/c:Peers/c:Peer", ns)
    assert [p.get("address") for p in peers] == ["127.0.0.1"]
    # Re-announced every second, not Cyclone's 30 s: with 100 processes starting at
    # once, lost announcements otherwise left pairs of agents unmatched for minutes.
    assert root.find("c:Domain/c:Discovery/c:SPDPInterval", ns).text == "1s"


def test_config_arguments(tmp_path: Path):
    assert config_xml(None) is None
    assert config_xml("<CycloneDDS/>") == "<CycloneDDS/>"
    f = tmp_path / "c.xml"
    f.write_text("<CycloneDDS/>")
    assert config_xml(f) == "<CycloneDDS/>"
    with pytest.raises(FileNotFoundError):
        config_xml("loopback")
    f.write_text("<CycloneDDS><!-- é --></CycloneDDS>", encoding="utf-8")
    with pytest.raises(ValueError, match="ASCII"):
        config_xml(f)


def test_pid_domain_ids_are_valid():
    ids = {pid_domain_id(p) for p in range(1000, 1500)}
    assert min(ids) >= 120 and max(ids) <= 231 and len(ids) == 112


def test_qos_choices():
    assert DEFAULT_QOS["control"].reliable
    assert not any(DEFAULT_QOS[t].reliable for t in ("state", "pose", "cmd"))
    with pytest.raises(ValueError):
        TopicQos(depth=0)


# -- real DDS ---------------------------------------------------------------------------


@pytest.mark.dds
def test_same_process_round_trip():
    with (
        DdsTransport(DOMAIN, namespace=NS) as a,
        DdsTransport(DOMAIN, topics=["state", "control"], namespace=NS) as b,
    ):
        assert isinstance(a, Transport)
        assert a.wait_for_peers(topics=["state", "control"], timeout=10)
        sent = random_states(25, seed=1)
        for msg in sent:
            a.publish(msg)
        a.publish(Control("stop", 1))
        got = collect(b, 26, timeout=5)
        assert got[0] == Control("stop", 1)  # control is reported first
        assert got[1:] == sent
        assert a.poll() == []  # no echo of one's own messages
        with pytest.raises(ValueError, match="no topic"):
            b.publish(Pose(0, (0, 0)))
    assert a.closed and b.closed
    with pytest.raises(TransportClosedError):
        a.publish(sent[0])
    with pytest.raises(TransportClosedError):
        b.poll()
    a.close()  # idempotent


@pytest.mark.dds
def test_transports_with_other_namespace_do_not_meet():
    with (
        DdsTransport(DOMAIN, topics="state", namespace=NS) as a,
        DdsTransport(DOMAIN, topics="state", namespace="elsewhere") as b,
    ):
        assert not a.wait_for_peers(timeout=0.5)
        a.publish(random_states(1, 0)[0])
        assert collect(b, 1, timeout=0.3) == []


def _readline(proc: subprocess.Popen, timeout: float) -> str:
    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    try:
        if not sel.select(timeout):
            return ""
        return proc.stdout.readline()
    finally:
        sel.close()


def _children() -> list[int]:
    """Pids of this process's live children (Linux /proc), excluding zombies."""
    me, out = os.getpid(), []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == me and fields[0] != "Z":
            out.append(int(stat.parent.name))
    return out


@pytest.mark.dds
def test_two_processes_exchange_robot_states_over_loopback():
    before = set(_children())
    options = ["--config", "local", "--namespace", NS, "--lifetime", str(CHILD_TIMEOUT)]
    cmd = echo_command(DOMAIN, *options, "--orphan-exit")
    env = {k: v for k, v in os.environ.items() if k != "CYCLONEDDS_URI"}
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        with DdsTransport(DOMAIN, "local", namespace=NS) as t:
            ready = _readline(proc, timeout=10)
            assert ready.startswith("ready"), (ready, proc.poll())
            assert t.wait_for_peers(topics=["state", "control"], timeout=10)
            sent = {m.seq: m for m in random_states(40, seed=7)}
            received: dict[int, RobotState] = {}
            deadline = time.monotonic() + 8
            # Best effort: re-send whatever has not come back (normally nothing).
            while len(received) < len(sent) and time.monotonic() < deadline:
                for seq in sorted(set(sent) - set(received)):
                    t.publish(sent[seq])
                for msg in collect(t, len(sent) - len(received), timeout=1.0):
                    assert isinstance(msg, RobotState)
                    received[msg.seq] = msg
            assert received == sent
            t.publish(Control("kill"))  # reliable; the echo acknowledges and exits
            ack = collect(t, 1, timeout=5)
            assert ack == [Control("kill")]
        out, err = proc.communicate(timeout=5)
        assert proc.returncode == 0, err
        assert out.strip().splitlines()[-1].startswith("echoed ")
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)
    assert proc.returncode is not None
    if Path("/proc/self/stat").exists():
        assert set(_children()) - before == set()


@pytest.mark.dds
def test_echo_exits_by_itself():
    cmd = echo_command(DOMAIN, "--namespace", NS, "--lifetime", "0.5")
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=CHILD_TIMEOUT)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    assert lines[0].startswith(f"ready domain={DOMAIN} pid=") and lines[1:] == ["echoed 0"]


def test_echo_reports_bad_config():
    cmd = echo_command(1, "--config", "/nonexistent.xml")
    done = subprocess.run(cmd, capture_output=True, text=True, timeout=CHILD_TIMEOUT)
    assert done.returncode == 2
    assert "nonexistent" in done.stderr and "Traceback" not in done.stderr
