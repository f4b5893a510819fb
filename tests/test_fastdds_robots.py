"""Fast DDS robots: buvc (Cyclone DDS) against a simulated TurtleBot3 built on Debian's
eProsima Fast DDS 2.x with rmw_fastrtps's names, types, QoS and participant settings
(tests/fastdds/tb3_fastdds.cpp; docs/robots.md, "Fast DDS robots"); the two-host lab is
tests/test_fastdds_lab.py.

Discovery both ways, every message both ways (odometry decoded by buvc against the
robot's own log of its poses; cmd_vel judged by the robot's motion), the data
representation, and ``buvc ros`` driving four of them to convergence. Skipped, with the
reason, only when the robot is not built (``.ci/fastdds.sh`` builds it)."""

from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import time

import numpy as np
import pytest

from fastdds_support import ROBOT, SOURCE, FastBot, domain_for, drive, needs_robot
from ros2_support import BUVC, true_safety

DISTROS = ["humble", "jazzy"]


def test_robot_type_hashes_are_rosidls():
    """The RIHS01 hashes the robot announces on Jazzy (REP-2011) equal rosbags'."""
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_JAZZY)
    found = dict(re.findall(r'(HASH_\w+) =\s+"(RIHS01_[0-9a-f]{64})"', SOURCE.read_text()))
    names = {
        "HASH_ODOMETRY": "nav_msgs/msg/Odometry",
        "HASH_TWIST": "geometry_msgs/msg/Twist",
        "HASH_TWIST_STAMPED": "geometry_msgs/msg/TwistStamped",
    }
    assert found == {k: store.hash_rihs01(t) for k, t in names.items()}


@needs_robot
@pytest.mark.parametrize("argv", [["--pose", "1,2"], ["--distro", "iron"], ["--domain"], []])
def test_robot_bad_arguments(argv):
    run = subprocess.run([str(ROBOT), *argv], capture_output=True, text=True, timeout=10)
    assert run.returncode == 2 and run.stderr.startswith("tb3_fastdds: error:"), run.stderr
    assert run.stderr.count("\n") == 1


@needs_robot
@pytest.mark.dds
@pytest.mark.parametrize("distro", DISTROS)
def test_discovery_both_ways(distro, tmp_path):
    """buvc's participant sees the robot's participant, writer and reader with
    rmw_fastrtps's names, types and QoS; the robot matches buvc's endpoints."""
    from cyclonedds.builtin import (
        BuiltinDataReader,
        BuiltinTopicDcpsParticipant,
        BuiltinTopicDcpsPublication,
        BuiltinTopicDcpsSubscription,
    )
    from cyclonedds.qos import Policy
    from rosbags.typesys import Stores, get_typestore

    from buvc.ros2.node import RosNode
    from buvc.ros2.topics import CMD_VEL, CMD_VEL_STAMPED, ODOM

    domain = domain_for(11 + DISTROS.index(distro))
    ns = f"fd_{distro}"
    stamped = distro == "jazzy"  # Jazzy's TurtleBot3: enable_stamped_cmd_vel
    bot = FastBot(ns, domain, tmp_path, "--distro", distro, *(["--stamped"] if stamped else []))
    try:
        # (the other type from another participant: a RosNode keys its topics by name)
        with RosNode(domain) as node, RosNode(domain) as other:
            pubs = BuiltinDataReader(node.participant, BuiltinTopicDcpsPublication)
            subs = BuiltinDataReader(node.participant, BuiltinTopicDcpsSubscription)
            parts = BuiltinDataReader(node.participant, BuiltinTopicDcpsParticipant)
            odom = node.reader(ODOM, ns)
            cmd = node.writer(CMD_VEL_STAMPED if stamped else CMD_VEL, ns)
            wrong = other.writer(CMD_VEL if stamped else CMD_VEL_STAMPED, ns)
            assert node.wait_matched([odom, cmd], timeout=15)
            writers = {s.topic_name: s for s in pubs.take(N=100)}
            readers = {s.topic_name: s for s in subs.take(N=100)}
            names = {s.qos[Policy.EntityName].name for s in parts.take(N=100)}
            # and the Fast DDS side matched buvc's reader and writer
            assert bot.wait_for("odom matched readers 1"), bot.log
            assert bot.wait_for("cmd_vel matched writers 1"), bot.log
            # the other cmd_vel type matches on neither side
            assert not bot.wait_for("cmd_vel matched writers 2", 1.0) and wrong.matched() == 0
    finally:
        truth = bot.stop()
    w, r = writers[f"rt/{ns}/odom"], readers[f"rt/{ns}/cmd_vel"]
    assert "/" in names  # rmw_fastrtps names a participant by its enclave
    assert w.type_name == "nav_msgs::msg::dds_::Odometry_"
    want = "TwistStamped_" if stamped else "Twist_"
    assert r.type_name == f"geometry_msgs::msg::dds_::{want}"
    store = get_typestore(Stores.ROS2_JAZZY)
    for ep, typename in ((w, "nav_msgs/msg/Odometry"), (r, f"geometry_msgs/msg/{want[:-1]}")):
        assert isinstance(ep.qos[Policy.Reliability], Policy.Reliability.Reliable)
        assert ep.qos[Policy.Durability] == Policy.Durability.Volatile
        assert ep.qos[Policy.DataRepresentation].use_cdrv0_representation
        user = ep.qos[Policy.Userdata].data if Policy.Userdata in ep.qos else b""
        # Jazzy: REP-2011's type hash; Humble: none
        want_user = f"typehash={store.hash_rihs01(typename)};".encode() if stamped else b""
        assert user == want_user, user
    assert truth["commands"] == 0


@needs_robot
@pytest.mark.dds
@pytest.mark.parametrize("distro", DISTROS)
def test_every_message_both_ways(distro, tmp_path):
    """cmd_vel from buvc moves the robot as turtlebot3_node and its board would (whole
    cm/s and 0.01 rad/s toward zero, clamped, kept until the next command); its odometry
    decoded by buvc is exactly the pose the robot logged, in its odom frame."""
    from buvc.ros2 import msgs
    from buvc.ros2.node import RosNode
    from buvc.ros2.topics import CMD_VEL, CMD_VEL_STAMPED, ODOM

    domain = domain_for(21 + DISTROS.index(distro))
    ns = f"fm_{distro}"
    stamped = distro == "jazzy"
    start = (1.0, 2.0, 0.5)
    bot = FastBot(
        ns,
        domain,
        tmp_path,
        "--distro",
        distro,
        "--pose",
        ",".join(map(str, start)),
        *(["--stamped"] if stamped else []),
    )
    # asked for, what the board runs: int32(x * 100) / 100, then its limits
    plan = [((0.159, 0.505), (0.15, 0.50)), ((-0.0999, -0.2999), (-0.09, -0.29))]
    plan += [((1.0, -9.0), (0.22, -2.84)), ((0.0, 0.0), (0.0, 0.0))]
    seen = []
    try:
        with RosNode(domain) as node:
            odom = node.reader(ODOM, ns)
            cmd = node.writer(CMD_VEL_STAMPED if stamped else CMD_VEL, ns)
            assert node.wait_matched([odom, cmd], timeout=15)
            for (v, w), _ in plan:  # one command, then a second of none
                seen.append(drive(odom, cmd, stamped, v, w, 1.0))
    finally:
        truth = bot.stop()
    traj = np.array(truth["trajectory"])
    assert truth["commands"] == len(plan) and truth["last_command"] == [0.0, 0.0]
    x0, y0, th0 = start
    for got, (_, (v, w)) in zip(seen, plan, strict=True):
        assert 20 <= len(got) <= 40  # 30 Hz
        last = got[-1]
        assert last.header.frame_id == "odom" and last.child_frame_id == "base_footprint"
        # the command is still the one given a second ago: kept, not timed out
        assert msgs.unicycle_of(last.twist) == pytest.approx((v, w), abs=1e-12)
        # the odometry, placed at the start, is the robot's logged pose at that stamp
        t = msgs.seconds(last.header.stamp)
        row = traj[np.argmin(np.abs(traj[:, 0] - t))]
        assert abs(row[0] - t) < 1e-6
        ox, oy, oth = msgs.planar(last.pose.pose)
        mx = x0 + ox * math.cos(th0) - oy * math.sin(th0)
        my = y0 + ox * math.sin(th0) + oy * math.cos(th0)
        assert np.allclose([mx, my], row[1:3], atol=1e-9)
        assert abs(math.remainder(th0 + oth - row[3], 2 * math.pi)) < 1e-9
    # the true motion between odometry samples of each phase: (v, w) exactly
    steps = np.diff(traj[:, 1:4], axis=0)
    turn = np.remainder(steps[:, 2] + math.pi, 2 * math.pi) - math.pi
    chord = np.hypot(steps[:, 0], steps[:, 1])
    rates = {(round(a * 30, 9), round(abs(c) * 30, 3)) for a, c in zip(turn, chord, strict=True)}
    for _, (v, w) in plan:
        arc = 2 * abs(v / w) * math.sin(abs(w) / 60) * 30 if w else abs(v)
        assert (round(w, 9), round(arc, 3)) in rates, (v, w, sorted(rates))


@needs_robot
@pytest.mark.dds
@pytest.mark.parametrize("distro", DISTROS)
def test_data_representation(distro, tmp_path):
    """A Cyclone writer offering only XCDR2 reaches no Fast DDS reader (nor a reader
    requesting only XCDR2 the robot's XCDR1 odometry); buvc's writers and readers
    (XCDR1) do."""
    from cyclonedds.pub import DataWriter
    from cyclonedds.qos import Policy, Qos
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from cyclonedds.util import duration

    from buvc.comms._cyclone import matched_count
    from buvc.ros2 import msgs
    from buvc.ros2.msgdefs import idl_type
    from buvc.ros2.node import RosNode
    from buvc.ros2.topics import CMD_VEL, ODOM

    domain = domain_for(31 + DISTROS.index(distro))
    ns = f"fr_{distro}"
    bot = FastBot(ns, domain, tmp_path, "--distro", distro)
    xcdr2 = [
        Policy.Reliability.Reliable(duration(milliseconds=100)),
        Policy.History.KeepLast(10),
        Policy.Durability.Volatile,
        Policy.DataRepresentation(use_xcdrv2_representation=True),
    ]
    try:
        with RosNode(domain) as node:
            p = node.participant
            cmd_topic = Topic(p, f"rt/{ns}/cmd_vel", idl_type("geometry_msgs/msg/Twist"))
            odom_topic = Topic(p, f"rt/{ns}/odom", idl_type("nav_msgs/msg/Odometry"))
            w2 = DataWriter(p, cmd_topic, qos=Qos(*xcdr2))
            r2 = DataReader(p, odom_topic, qos=Qos(*xcdr2))
            # long enough for discovery (buvc's own endpoints below match in < 1 s)
            deadline = time.monotonic() + 3.0
            while time.monotonic() < deadline:
                w2.write(msgs.twist(0.1, 0.0))
                time.sleep(0.1)
            unmatched = (matched_count(w2), matched_count(r2), len(r2.take(N=100)))
            odom, cmd = node.reader(ODOM, ns), node.writer(CMD_VEL, ns)
            assert node.wait_matched([odom, cmd], timeout=15)
            before = time.time()
            got = drive(odom, cmd, False, 0.1, 0.0, 1.0)
    finally:
        truth = bot.stop()
    assert unmatched == (0, 0, 0)
    traj = np.array(truth["trajectory"])
    moved_xcdr2 = float(np.ptp(traj[traj[:, 0] < before, 1]))
    assert moved_xcdr2 == 0.0 and truth["commands"] == 1  # only buvc's command came
    assert traj[-1, 1] - traj[0, 1] > 0.05 and got
    assert msgs.unicycle_of(got[-1].twist) == (0.1, 0.0)
    # Fast DDS 2.6 (Humble) and 2.9 (Debian) do not check the representation at all
    # (EDP::checkDataRepresentationQos is never called): the robot's reader counts the
    # XCDR2 writer as matched, though Cyclone sends it nothing. 2.14 (Jazzy) checks.
    version = re.search(r"fastdds (\d+)\.(\d+)", bot.log)
    assert version, bot.log
    if (int(version[1]), int(version[2])) < (2, 10):
        assert "cmd_vel matched writers 2" in bot.log, bot.log


@needs_robot
@pytest.mark.dds
def test_buvc_ros_drives_four_fastdds_turtlebots_to_convergence(tmp_path):
    """The headline: `buvc ros` and four Fast DDS TurtleBot3s (Humble's settings, Twist)
    on the paper's obstacle-free room converge, the robots' true poses never closer than
    the bodies allow."""
    from buvc.config.load import load

    scenario_name = "turtlebot-buvc"
    # start headings turned (as test_ros2_bridge's): odom frames a bridge placed wrong
    # would drive the true robots off their estimates
    headings = [f"robots.list[{i}].heading={h}" for i, h in enumerate((-0.8, -0.3, -1.3, 0.4))]
    sets = ["stop.tolerance=0.04", "grid.resolution=0.01", *headings]
    scenario = load(scenario_name, sets)
    domain = domain_for(41)
    names = [f"fb_{os.getpid()}_{i}" for i in range(4)]
    starts = [
        (float(x), float(y), float(h))
        for (x, y), h in zip(scenario.robots.positions, scenario.robots.headings, strict=True)
    ]
    bots = [
        FastBot(ns, domain, tmp_path, "--pose", ",".join(map(str, s)))
        for ns, s in zip(names, starts, strict=True)
    ]
    t0 = time.monotonic()
    try:
        ros = subprocess.run(
            [
                *BUVC,
                "ros",
                scenario_name,
                "--robots",
                ",".join(names),
                "--local",
                "--domain",
                str(domain),
                "--max-time",
                "120",
                "--json",
                "--out",
                str(tmp_path / "out"),
                *(a for s in sets for a in ("--set", s)),
            ],
            capture_output=True,
            text=True,
            timeout=180,
        )
        wall = time.monotonic() - t0
        time.sleep(0.3)  # the last zero command reaches the robots
    finally:
        found = [b.stop() for b in bots]
    assert ros.returncode == 0, ros.stderr
    summary = json.loads(ros.stdout)
    assert summary["converged"] and summary["stop"] == "converged", summary
    assert summary["rejected_poses"] == 0 and summary["held"] == [0, 0, 0, 0]
    assert all(t["last_command"] == [0.0, 0.0] for t in found)
    trajectories = [np.array(t["trajectory"]) for t in found]
    gap, clear, span = true_safety(trajectories, 0.15, scenario.environment)
    # odometry without slip: buvc's final positions are the true ones
    final = np.array([t[-1, 1:3] for t in trajectories])
    assert np.allclose(final, summary["final_positions"], atol=0.02)
    assert np.hypot(*(final - scenario.robots.positions).T).min() > 1.0
    print(
        f"fastdds headline: {summary['iterations']} iterations, {summary['seconds']} s in "
        f"buvc ros, {wall:.1f} s wall, true gap {gap:.3f} m, wall clearance {clear:.3f} m"
    )
    assert gap > 0 and clear > 0 and span > 5.0, (gap, clear, summary)


@needs_robot
@pytest.mark.dds
def test_buvc_agents_on_fastdds_robots(tmp_path):
    """``buvc agent --ros NS``, one per Fast DDS robot (Jazzy's: TwistStamped), hear each
    other and spread out over the robots' own topics, never touching."""
    from ros2_support import TWO_STARTS, two_room

    scenario = two_room(tmp_path)
    domain = domain_for(51)
    jazzy = ("--distro", "jazzy", "--stamped")
    bots = [
        FastBot(ns, domain, tmp_path, *jazzy, "--pose", ",".join(map(str, pose)))
        for ns, pose in zip(("fa", "fb"), TWO_STARTS, strict=True)
    ]
    agents = [
        subprocess.Popen(
            [*BUVC, "agent", str(scenario), "--id", str(i), "--ros", ns, "--stamped"]
            + ["--domain", str(domain), "--max-time", "5", "--quiet", "--namespace"]
            + [f"buvc_fastdds_agents_{os.getpid()}"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for i, ns in enumerate(("fa", "fb"))
    ]
    try:
        ends = [a.communicate(timeout=60) for a in agents]
    finally:
        for a in agents:
            if a.poll() is None:
                a.kill()
        found = [b.stop() for b in bots]
    assert [a.returncode for a in agents] == [0, 0], [e[1] for e in ends]
    summaries = [json.loads(out) for out, _ in ends]
    assert summaries[0]["neighbours_heard"] == [1] and summaries[1]["neighbours_heard"] == [0]
    assert all(t["last_command"] == [0.0, 0.0] for t in found)
    a, b = (np.array(t["trajectory"]) for t in found)
    assert true_safety([a, b], 0.15)[0] > 0
    # toward their cells' centroids (x = 2 for both, b up the room): in 5 s less 1 s of
    # listening, several decimetres each, whatever the agents' command shaping
    assert a[-1, 1] > 0.65 and b[-1, 1] > 0.65 and b[-1, 2] > 1.3, (a[-1], b[-1])


@needs_robot
@pytest.mark.dds
@pytest.mark.parametrize("distro", ["jazzy"])  # Humble's Twist: the tests above (time)
def test_watchdogs_stop_fastdds_robots_when_the_terminal_is_killed(distro, tmp_path):
    """`buvc ros --watchdog` drives two Fast DDS robots (which, as a real TurtleBot3,
    keep their last command) through `buvc watchdog` (Cyclone) and is SIGKILLed
    mid-run: each robot stands still, by its true trajectory, within the watchdog's
    timeout + 0.2 s, and nothing touched."""
    from buvc.config.load import load
    from buvc.ros2.node import RosNode
    from buvc.ros2.topics import ODOM
    from ros2_support import TWO_STARTS, two_room

    timeout = 0.3
    scenario = two_room(tmp_path)
    env = load(str(scenario)).environment
    domain = domain_for(61 + DISTROS.index(distro))
    names = [f"fw_{distro}_{i}" for i in range(2)]
    stamped = ["--stamped"] if distro == "jazzy" else []
    bots = [
        FastBot(ns, domain, tmp_path, "--distro", distro, *stamped, "--pose", ",".join(map(str, p)))
        for ns, p in zip(names, TWO_STARTS, strict=True)
    ]
    dogs = [
        subprocess.Popen(
            [*BUVC, "watchdog", ns, "--local", "--domain", str(domain), *stamped]
            + ["--scenario", str(scenario), "--timeout", str(timeout)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for ns in names
    ]
    ros = None
    try:
        with RosNode(domain) as node:
            odoms = [node.reader(ODOM, ns) for ns in names]
            assert node.wait_matched(odoms, timeout=30)
            ros = subprocess.Popen(
                [*BUVC, "ros", str(scenario), "--robots", ",".join(names), "--watchdog"]
                + ["--local", "--domain", str(domain), "--max-time", "60"],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )
            fastest = 0.0
            deadline = time.monotonic() + 40
            while fastest < 0.1 and time.monotonic() < deadline and ros.poll() is None:
                time.sleep(0.05)
                for r in odoms:
                    fastest = max([fastest, *(o.twist.twist.linear.x for o in r.take())])
            assert fastest >= 0.1, (ros.poll(), ros.stderr.read() if ros.poll() else "")
            time.sleep(0.3)
            killed = time.time()
            ros.kill()  # SIGKILL: no last word from the terminal
            time.sleep(1.5)
    finally:
        if ros is not None and ros.poll() is None:
            ros.kill()
        for d in dogs:
            d.send_signal(signal.SIGTERM)
        ends = [d.communicate(timeout=30) for d in dogs]
        found = [b.stop() for b in bots]
    assert [d.returncode for d in dogs] == [0, 0], [e[1] for e in ends]
    assert all(json.loads(out)["cmd_vel_readers"] == 1 for out, _ in ends)  # the Fast DDS one
    trajectories = [np.array(t["trajectory"]) for t in found]
    latencies, at_kill = [], []
    for t in trajectories:
        assert np.hypot(*(t[-1, 1:3] - t[0, 1:3])) > 0.05  # the commands reached it
        k = int(np.searchsorted(t[:, 0], killed))
        at_kill.append(
            float(np.hypot(*(t[k, 1:4] - t[k - 3, 1:4])[:2])) + abs(t[k, 3] - t[k - 3, 3])
        )
        moved = np.nonzero(np.abs(np.diff(t[:, 1:4], axis=0)).max(axis=1) > 1e-9)[0]
        latencies.append(float(t[moved[-1] + 1, 0]) - killed)
    assert max(at_kill) > 0.005, at_kill  # killed mid-motion
    assert all(0 < lat < timeout + 0.2 for lat in latencies), latencies
    gap, clear, _ = true_safety(trajectories, 0.15, env)
    assert gap > 0 and clear > 0, (gap, clear)
    print(f"fastdds watchdog {distro}: stop latencies {[round(x, 3) for x in latencies]} s")


def _ros_finds_cmd_vel_type() -> bool:
    """Whether this checkout's `buvc ros` reads cmd_vel's type from discovery."""
    run = subprocess.run([*BUVC, "ros", "--help"], capture_output=True, text=True, timeout=60)
    return "--no-stamped" in run.stdout


@needs_robot
@pytest.mark.dds
def test_buvc_ros_finds_twist_stamped_on_fastdds_robots(tmp_path):
    """Jazzy Fast DDS robots (TwistStamped) and a terminal not told so: `buvc ros` reads
    each robot's cmd_vel type from the Fast DDS reader's discovery data and drives it."""
    if not _ros_finds_cmd_vel_type():
        pytest.skip("this buvc ros has no cmd_vel type discovery (--no-stamped) yet")
    from ros2_support import TWO_STARTS, two_room

    scenario = two_room(tmp_path)
    domain = domain_for(71)
    names = ["fs_0", "fs_1"]
    jazzy = ("--distro", "jazzy", "--stamped")
    bots = [
        FastBot(ns, domain, tmp_path, *jazzy, "--pose", ",".join(map(str, p)))
        for ns, p in zip(names, TWO_STARTS, strict=True)
    ]
    try:
        ros = subprocess.run(
            [*BUVC, "ros", str(scenario), "--robots", ",".join(names), "--local"]
            + ["--domain", str(domain), "--max-time", "4", "--json"],
            capture_output=True,
            text=True,
            timeout=90,
        )
        time.sleep(0.3)
    finally:
        found = [b.stop() for b in bots]
    assert ros.returncode == 0, ros.stderr
    summary = json.loads(ros.stdout)
    want = {"type": "geometry_msgs/msg/TwistStamped", "matched_readers": 1}
    assert summary["cmd_vel"] == {ns: want for ns in names}, summary["cmd_vel"]
    for t in found:
        traj = np.array(t["trajectory"])
        assert t["commands"] > 10 and t["last_command"] == [0.0, 0.0]
        assert np.hypot(*(traj[-1, 1:3] - traj[0, 1:3])) > 0.1
