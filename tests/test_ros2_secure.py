"""``buvc ros --secure`` and ``buvc agent --ros --secure``: the ROS 2 topics under DDS
Security.

The secure processes run under ``$BUVC_SECURE_PYTHON`` (a ``cyclonedds`` binding with the
security plugins, see tests/test_dds_security.py); without it the end-to-end test is
skipped, except under CI, where it fails.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from buvc.cli import main
from buvc.comms.keystore import make_keystore
from buvc.comms.security import SecurityError, permissions_xml
from ros2_support import TWO_STARTS, finish, true_safety, truths, turtlebot, two_room

SECURE_PYTHON = os.environ.get("BUVC_SECURE_PYTHON")
SRC = str(Path(__file__).resolve().parents[1] / "src")

needs_secure = pytest.mark.skipif(
    not SECURE_PYTHON and not os.environ.get("CI"),
    reason="BUVC_SECURE_PYTHON (a cyclonedds with the security plugins) is not set",
)


def _secure_domain() -> int:
    """A secure domain id of this test process (xdist's two workers apart)."""
    from buvc.comms.dds import pid_domain_id
    from buvc.comms.security import MAX_SECURE_DOMAIN

    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    return pid_domain_id(low=120, high=MAX_SECURE_DOMAIN - 2) + (1 if worker.endswith("1") else 0)


def test_permissions_bind_each_robot_to_its_namespace():
    robot = permissions_xml("robot_0", "tb3_0")
    pub = robot.split("<publish>")[1].split("</publish>")[0]
    sub = robot.split("<subscribe>")[1].split("</subscribe>")[0]
    # the robot's drivers and its own agent (buvc agent --ros): both ways, its namespace
    for topic in (
        "rt/tb3_0/odom",
        "rt/tb3_0/amcl_pose",
        "rt/tb3_0/cmd_vel",
        "rt/tb3_0/buvc/cmd_vel",
    ):
        assert f"<topic>{topic}</topic>" in pub and f"<topic>{topic}</topic>" in sub
    assert "tb3_1" not in robot and "rt/*/odom" not in robot and "rt/*/cmd_vel" not in robot
    assert "<topic>rt/*/robot_0/state</topic>" in pub and "robot_*" not in pub
    world = permissions_xml("world")
    pub = world.split("<publish>")[1].split("</publish>")[0]
    assert "<topic>rt/*/cmd_vel</topic>" in pub and "odom" not in pub
    assert "odom" not in permissions_xml("robot_0")  # no namespace: no ROS topics


def test_keys_ros_namespaces_are_one_per_robot(tmp_path, capsys):
    with pytest.raises(SecurityError, match="2 namespaces for 1 robots"):
        make_keystore(tmp_path, 1, ros_namespaces=["a", "b"])
    assert main(["keys", str(tmp_path / "k"), "--robots", "2", "--ros", "a"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("buvc: error: keys: --ros") and err.count("\n") == 1


@needs_secure
@pytest.mark.dds
def test_secure_terminal_drives_a_secure_turtlebot(tmp_path):
    """Both sides authenticated by the team CA: the terminal hears the robot's odom and
    drives it; the robot's identity cannot publish another namespace's odom."""
    assert SECURE_PYTHON, "CI must set BUVC_SECURE_PYTHON (.ci/run builds it)"
    keys = tmp_path / "keys"
    make_keystore(keys, 1, ros_namespaces=["tb"])
    domain = _secure_domain()
    python = [SECURE_PYTHON, "-m", "buvc"]
    env = {**os.environ, "PYTHONPATH": SRC}
    secure = ("--secure", str(keys), "--id", "0")
    bot = turtlebot(
        "tb",
        domain,
        tmp_path,
        "--pose",
        "0.3,0.3,0.785",
        *secure,
        "--max-time",
        "90",
        python=python,
        env=env,
    )
    spoof = turtlebot(
        "other",
        domain,
        tmp_path,
        "--pose",
        "1,1,0",
        *secure,
        "--max-time",
        "30",
        python=python,
        env=env,
    )
    try:
        ros = subprocess.run(
            [
                *python,
                "ros",
                str(two_room(tmp_path)),
                "--set",
                "robots.positions=[[0.3, 0.3]]",
                "--robots",
                "tb",
                "--secure",
                str(keys),
                "--local",
                "--domain",
                str(domain),
                "--max-time",
                "2",
                "--json",
            ],
            capture_output=True,
            text=True,
            timeout=120,
            env=env,
        )
        spoofed = spoof.communicate(timeout=60)
    finally:
        finish([bot, spoof])
    assert ros.returncode == 0, ros.stderr
    summary = json.loads(ros.stdout)
    assert summary["stop"] == "max-time" and summary["rejected_poses"] == 0
    truth = truths(tmp_path, ["tb"])[0]
    traj = np.array(truth["trajectory"])
    assert truth["last_command"] == [0.0, 0.0] and truth["commands"] > 5
    assert np.hypot(*(traj[-1, 1:3] - traj[0, 1:3])) > 0.1
    # robot_0 may publish only /tb/odom: its writer of /other/odom is refused
    assert spoof.returncode == 2 and "NOT_ALLOWED_BY_SECURITY" in spoofed[1], spoofed


# Robot 0's identity, in the secure venv: its own cmd_vel is granted, robot 1's is not.
_SPOOF = """
import json, sys
from cyclonedds.core import DDSException
from buvc.ros2.node import RosNode
from buvc.ros2.topics import CMD_VEL, ODOM
out = {}
with RosNode(int(sys.argv[1]), "local", secure=sys.argv[2], enclave="robot_0") as node:
    own, other = sys.argv[3:5]
    for what, make in (("own", lambda: node.writer(CMD_VEL, own)),
                       ("cmd_vel", lambda: node.writer(CMD_VEL, other)),
                       ("odom", lambda: node.reader(ODOM, other))):
        try:
            make()
            out[what] = "created"
        except DDSException as e:
            out[what] = str(e)
print(json.dumps(out))
"""


@needs_secure
@pytest.mark.dds
def test_secure_robot_agents_drive_their_own_robots_only(tmp_path):
    """``buvc agent --ros NS --secure KEYS`` on two secure simulated TurtleBot3s: each
    agent drives its robot and hears the other's state. An agent with an identity of
    another CA, or with none, hears nothing and reaches no robot; robot 0's identity is
    refused robot 1's cmd_vel (and the agent of robot 0 on robot 1's namespace exits 2)."""
    assert SECURE_PYTHON, "CI must set BUVC_SECURE_PYTHON (.ci/run builds it)"
    keys, rogue = tmp_path / "keys", tmp_path / "rogue"
    ta, tb, team = (f"{n}{os.getpid()}" for n in ("ta", "tb", "team"))  # this test's own
    make_keystore(keys, 2, ros_namespaces=[ta, tb])
    make_keystore(rogue, 1, ros_namespaces=[ta])  # a CA of its own
    domain = _secure_domain()
    python = [SECURE_PYTHON, "-m", "buvc"]
    env = {**os.environ, "PYTHONPATH": SRC}
    scenario = str(two_room(tmp_path))
    bots = [
        turtlebot(
            ns,
            domain,
            tmp_path,
            "--pose",
            ",".join(map(str, start)),
            "--secure",
            str(keys),
            "--id",
            str(i),
            "--max-time",
            "60",
            python=python,
            env=env,
        )
        for i, (ns, start) in enumerate(zip((ta, tb), TWO_STARTS, strict=True))
    ]

    def agent(i: int, ns: str, *secure: str, py=python) -> subprocess.Popen:
        cmd = [*py, "agent", scenario, "--id", str(i), "--ros", ns, "--domain", str(domain)]
        return subprocess.Popen(
            [*cmd, "--namespace", team, "--max-time", "6", *secure],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )

    agents = [
        agent(0, ta, "--secure", str(keys)),
        agent(1, tb, "--secure", str(keys)),
        agent(0, ta, "--secure", str(rogue)),  # another CA's robot_0
        agent(0, ta, py=[sys.executable, "-m", "buvc"]),  # no credentials at all
        agent(0, tb, "--secure", str(keys)),  # robot 0's identity on robot 1's topics
    ]
    try:
        spoof = subprocess.run(
            [SECURE_PYTHON, "-c", _SPOOF, str(domain), str(keys), ta, tb],
            capture_output=True,
            text=True,
            timeout=60,
            env=env,
        )
        outs = [p.communicate(timeout=90) for p in agents]
    finally:
        finish(agents + bots)
    codes = [p.returncode for p in agents]
    assert codes == [0, 0, 0, 0, 2], outs
    summaries = [json.loads(out) for out, _ in outs[:4]]
    for i, summary in enumerate(summaries[:2]):  # robot i's agent on its own robot
        assert summary["steps"] > 10 and summary["cmd_vel_readers"] == 1, summary
        assert summary["neighbours_heard"] == [1 - i] and summary["rejected_states"] == {}
        assert summary["last_command"] == [0.0, 0.0]
    for summary in summaries[2:]:  # not authenticated: no pose, no robot, no team
        assert summary["poses_received"] == 0 and summary["cmd_vel_readers"] == 0, summary
        assert summary["steps"] == 0 and summary["neighbours_heard"] == []
    # (Cyclone logs the rogue's failed handshakes before it; ours is the one last line)
    err = outs[4][1].splitlines()[-1]
    assert err.startswith("buvc: error: agent:") and "NOT_ALLOWED_BY_SECURITY" in err, err
    assert spoof.returncode == 0, spoof.stderr
    refused = json.loads(spoof.stdout)
    assert refused["own"] == "created", refused
    assert "NOT_ALLOWED_BY_SECURITY" in refused["cmd_vel"], refused
    assert "NOT_ALLOWED_BY_SECURITY" in refused["odom"], refused
    # the robots moved under their agents' non-zero commands, and never touched
    trajectories = []
    for truth in truths(tmp_path, [ta, tb]):
        traj = np.array(truth["trajectory"])
        assert truth["commands"] > 10 and truth["last_command"] == [0.0, 0.0]
        assert np.hypot(*(traj[-1, 1:3] - traj[0, 1:3])) > 0.1, truth["start"]
        trajectories.append(traj)
    gap, _, _ = true_safety(trajectories, 0.15)
    assert gap > 0, gap


# A ROS 2 node's start-up traffic under its enclave (run in the secure venv): the graph
# (rmw_dds_common/ParticipantEntitiesInfo on ros_discovery_info) and the log
# (rcl_interfaces/Log on rt/rosout), as rmw_cyclonedds names, types and QoS them. The
# writer also tries another namespace's parameter service (refused).
_ROS_NODE = """
import json, sys, time
from dataclasses import dataclass
from cyclonedds.core import DDSException, Policy, Qos
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.idl import IdlStruct
from cyclonedds.idl.types import array, bounded_str, char, sequence, uint8, uint32, int32
from cyclonedds.pub import DataWriter
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration
from buvc.comms.dds import config_xml
from buvc.comms.security import with_security

@dataclass
class Gid(IdlStruct, typename="rmw_dds_common::msg::dds_::Gid_"):
    data: array[char, 16]

@dataclass
class NodeEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::NodeEntitiesInfo_"):
    node_namespace: bounded_str[256]
    node_name: bounded_str[256]
    reader_gid_seq: sequence[Gid]
    writer_gid_seq: sequence[Gid]

@dataclass
class ParticipantEntitiesInfo(
    IdlStruct, typename="rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"
):
    gid: Gid
    node_entities_info_seq: sequence[NodeEntitiesInfo]

@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32

@dataclass
class Log(IdlStruct, typename="rcl_interfaces::msg::dds_::Log_"):
    stamp: Time
    level: uint8
    name: str
    msg: str
    file: str
    function: str
    line: uint32

role, dom, keys, ns = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4]
enclave = "robot_0" if role == "node" else "world"
domain = Domain(dom, with_security(config_xml("local"), keys, enclave))
p = DomainParticipant(dom)
graph_qos = Qos(Policy.Reliability.Reliable(duration(seconds=1)),
                Policy.Durability.TransientLocal, Policy.History.KeepLast(1))
rosout_qos = Qos(Policy.Reliability.Reliable(duration(seconds=1)),
                 Policy.Durability.TransientLocal, Policy.History.KeepLast(1000))
graph = Topic(p, "ros_discovery_info", ParticipantEntitiesInfo)
rosout = Topic(p, "rt/rosout", Log)
out = {}
if role == "node":
    g = Gid(data=[chr(0)] * 16)
    info = ParticipantEntitiesInfo(gid=g, node_entities_info_seq=[NodeEntitiesInfo(
        node_namespace="/" + ns, node_name="buvc_agent", reader_gid_seq=[], writer_gid_seq=[g])])
    writers = [(DataWriter(p, graph, qos=graph_qos), info),
               (DataWriter(p, rosout, qos=rosout_qos), Log(stamp=Time(sec=1, nanosec=0),
                level=20, name=ns + ".buvc_agent", msg="started", file="", function="",
                line=0))]
    try:
        DataWriter(p, Topic(p, "rq/other/buvc_agent/get_parametersRequest", Log))
        out["other_namespace"] = "created"
    except DDSException as e:
        out["other_namespace"] = str(e)
    end = time.monotonic() + 5
    while time.monotonic() < end:
        for w, sample in writers:
            w.write(sample)
        time.sleep(0.1)
else:
    readers = {"graph": DataReader(p, graph, qos=graph_qos),
               "rosout": DataReader(p, rosout, qos=rosout_qos)}
    got = {k: [] for k in readers}
    end = time.monotonic() + 6
    while time.monotonic() < end:
        for k, r in readers.items():
            got[k] += r.take(N=64)
        time.sleep(0.05)
    out = {"graph": [[n.node_namespace, n.node_name] for s in got["graph"]
                     for n in s.node_entities_info_seq],
           "rosout": [s.msg for s in got["rosout"]]}
print(json.dumps(out))
"""


@needs_secure
@pytest.mark.dds
def test_a_ros2_node_announces_itself_and_logs_in_its_enclave(tmp_path):
    """``buvc keys --ros``: robot 0's enclave publishes the ROS 2 graph and rosout, the
    world's terminal reads them, and another namespace's services stay refused."""
    assert SECURE_PYTHON, "CI must set BUVC_SECURE_PYTHON (.ci/run builds it)"
    keys = tmp_path / "keys"
    make_keystore(keys, 2, ros_namespaces=["tb3_0", "other"])
    env = {**os.environ, "PYTHONPATH": SRC}
    domain = str(_secure_domain())
    procs = [
        subprocess.Popen(
            [SECURE_PYTHON, "-c", _ROS_NODE, role, domain, str(keys), "tb3_0"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
        for role in ("terminal", "node")
    ]
    outs = [p.communicate(timeout=60) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], [e[-2000:] for _, e in outs]
    terminal, node = (json.loads(o.strip().splitlines()[-1]) for o, _ in outs)
    assert ["/tb3_0", "buvc_agent"] in terminal["graph"], terminal
    assert "started" in terminal["rosout"], terminal
    assert "NOT_ALLOWED_BY_SECURITY" in node["other_namespace"], node
