"""The simulated TurtleBot3: the model's limits and drift, and a real process over DDS."""

from __future__ import annotations

import math
import os
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from buvc.cli import main
from buvc.ros2 import frames
from buvc.ros2.turtlebot import (
    FIRMWARE_MAX_SPEED,
    FIRMWARE_MAX_TURN_RATE,
    MAX_ACCEL,
    MAX_SPEED,
    MAX_TURN_RATE,
    AmclRule,
    Burger,
    Drift,
    clip_command,
    firmware_goal,
)
from ros2_support import SimulatedBot

finite = st.floats(-10, 10, allow_nan=False)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.tuples(finite, finite), min_size=1, max_size=30), st.integers(0, 2**16))
def test_model_keeps_the_burger_limits(commands, seed):
    bot = Burger.at((1.0, 2.0, 0.5), seed=seed)
    for v, w in commands:
        before = bot
        bot = bot.step(0.05, v, w, commanded=True)
        assert abs(bot.v) <= MAX_SPEED + 1e-12 and abs(bot.w) <= MAX_TURN_RATE + 1e-12
        assert abs(bot.v - before.v) <= MAX_ACCEL * 0.05 + 1e-12  # acceleration limit
        assert math.dist(bot.true[:2], before.true[:2]) <= MAX_SPEED * 0.05 * 1.2


def test_model_with_brake_after_stops_when_commands_stop():
    bot = Burger.at((0.0, 0.0, 0.0), seed=0, brake_after=0.5)
    for _ in range(40):
        bot = bot.step(0.05, 0.2, 0.5, commanded=True)
    assert bot.v > 0.15
    for _ in range(40):  # 2 s without a command: past the timeout, braking
        bot = bot.step(0.05)
    assert bot.v == 0.0 and bot.w == 0.0
    x = bot.true
    assert bot.step(0.05).true == x


def test_odometry_drifts_from_the_truth_and_is_seeded():
    def drive(seed):
        bot = Burger.at((0.0, 0.0, 0.0), seed=seed)
        for _ in range(200):
            bot = bot.step(0.05, 0.2, 0.3, commanded=True)
        return bot

    a, b = drive(1), drive(1)
    assert a.true == b.true and a.odom == b.odom
    assert 1e-4 < math.dist(a.true[:2], frames.odom_to_map((0, 0, 0), a.odom)[:2]) < 0.5
    assert drive(2).true != a.true


def test_clip_command_rejects_non_finite():
    assert clip_command(float("nan"), float("inf")) == (0.0, 0.0)


@settings(max_examples=50, deadline=None)
@given(st.tuples(finite, finite, st.floats(-7, 7)), st.tuples(finite, finite, st.floats(-7, 7)))
def test_frames_round_trip(start, pose):
    back = frames.map_to_odom(start, frames.odom_to_map(start, pose))
    assert np.allclose(back[:2], pose[:2], atol=1e-9)
    assert abs(frames.wrap(back[2] - pose[2])) < 1e-9


def test_odom_frame_is_the_start_pose_rotated():
    start = (2.0, 1.0, math.pi / 2)
    # one metre forward in odom (the robot's power-up heading) is +y in the map
    assert np.allclose(frames.odom_to_map(start, (1.0, 0.0, 0.0)), (2.0, 2.0, math.pi / 2))
    assert np.allclose(frames.odom_to_map(start, (0.0, 1.0, 0.0)), (1.0, 1.0, math.pi / 2))


def test_uncertainty_from_covariance_is_monotone_and_bounded():
    sig = [0.0, 0.01, 0.05, 0.1, 0.5]
    lam = [
        frames.uncertainty_from_covariance([s * s] + [0.0] * 6 + [s * s] + [0.0] * 28) for s in sig
    ]
    assert lam == sorted(lam) and lam[0] == 0.0 and lam[-1] == 1.0
    assert frames.uncertainty_from_covariance([float("nan")] * 36) == 1.0


@pytest.mark.parametrize(
    "argv, words",
    [
        (["turtlebot"], "--namespace"),
        (["turtlebot", "--namespace", "9x"], "namespace"),
        (["turtlebot", "--namespace", "tb", "--pose", "1,nan"], "--pose"),
        (["turtlebot", "--namespace", "tb", "--domain", "400"], "--domain"),
        (["turtlebot", "--namespace", "tb", "--scenario", "turtlebot-room", "--id", "4"], "--id 4"),
        (
            ["turtlebot", "--namespace", "tb", "--scenario", "turtlebot-room", "--pose", "1,1"],
            "--pose and --scenario",
        ),
        (["turtlebot", "--namespace", "tb", "--set", "stop.tolerance=1"], "--set needs"),
        (["turtlebot", "--namespace", "tb", "--secure", "/nonexistent"], "--secure"),
    ],
)
def test_bad_arguments(argv, words, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("buvc: error:") and err.count("\n") == 1 and words in err


def test_start_pose_from_the_scenario():
    from buvc.cli import build_parser
    from buvc.cli.turtlebot import start_pose

    args = build_parser().parse_args(
        [
            "turtlebot",
            "--namespace",
            "tb",
            "--scenario",
            "turtlebot-room",
            "--id",
            "2",
            "--set",
            "robots.list[2].heading=-1.5",
        ]
    )
    assert start_pose(args) == (0.35, 4.15, -1.5)


@pytest.mark.dds
def test_simulated_turtlebot_speaks_ros2():
    """cmd_vel (reliable Twist) drives it; odom comes as nav_msgs/Odometry in frame odom.
    (In-process: the ``buvc turtlebot`` processes run in tests/test_ros2_bridge.py.)"""
    from buvc.ros2 import msgs
    from buvc.ros2.node import RosNode
    from buvc.ros2.topics import CMD_VEL, ODOM

    domain = frames_domain()
    bot = SimulatedBot("tb3_7", (1.0, 1.0, math.pi / 2), domain, brake_after=0.5)
    try:
        with RosNode(domain) as node:
            cmd = node.writer(CMD_VEL, "tb3_7")
            odom = node.reader(ODOM, "tb3_7")
            assert node.wait_matched([cmd, odom], timeout=60)
            ros_default = _ros_default_reader(node, "rt/tb3_7/odom")
            t0 = time.monotonic()
            got = []
            while time.monotonic() - t0 < 2.0:
                cmd.write(msgs.twist(0.1, 0.0))
                time.sleep(0.05)
                got += odom.take()
            moving = got[-1]
            assert moving.header.frame_id == "odom" and moving.child_frame_id == "base_footprint"
            assert 0.1 < moving.pose.pose.position.x < 0.25 and moving.twist.twist.linear.x > 0.09
            time.sleep(1.0)  # no commands: --brake-after 0.5 stops it (0.5 s, then brakes)
            odom.take()
            time.sleep(0.5)
            still = odom.take()
            assert len(still) >= 3 and still[-1].twist.twist.linear.x == 0.0
            rate = len(still) / 0.5
            # a reader with ROS 2's default QoS, made without buvc's TopicQos, matches too
            assert len(ros_default.take(N=1000)) == 10  # its whole keep-last-10 history
    finally:
        summary = bot.stop()
    assert 3 < rate < 45  # 30 Hz nominal; a loaded machine (load 25) gave 10
    assert summary["last_command"] == [0.1, 0.0] and summary["commands"] > 20
    x, y, th = summary["trajectory"][-1][1:]
    assert abs(x - 1.0) < 0.05 and 1.1 < y < 1.3 and abs(th - math.pi / 2) < 0.1


def frames_domain() -> int:
    """A DDS domain for this test process (xdist-safe)."""
    from buvc.comms.dds import pid_domain_id

    return pid_domain_id(os.getpid() + 17)


def _ros_default_reader(node, topic_name):
    """A DataReader with rmw_qos_profile_default (reliable, keep last 10, volatile), XCDR1."""
    from cyclonedds.qos import Policy, Qos
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic

    from buvc.ros2.msgdefs import idl_type

    qos = Qos(
        Policy.Reliability.Reliable(0),
        Policy.History.KeepLast(10),
        Policy.Durability.Volatile,
        Policy.DataRepresentation(use_cdrv0_representation=True),
    )
    participant = node.participant
    topic = Topic(participant, topic_name, idl_type("nav_msgs/msg/Odometry"))
    return DataReader(participant, topic, qos=qos)


def test_model_keeps_its_last_command_when_commands_stop():
    """As a real TurtleBot3: no command timeout; 60 s later it still drives."""
    bot = Burger.at((0.0, 0.0, 0.0), seed=0, drift=Drift())
    for _ in range(20):
        bot = bot.step(0.05, 0.15, 0.0, commanded=True)
    x = bot.true[0]
    for _ in range(1200):  # 60 s, no command
        bot = bot.step(0.05)
    assert bot.v == pytest.approx(0.15) and bot.true[0] - x == pytest.approx(0.15 * 60)


@settings(max_examples=200, deadline=None)
@given(finite, finite)
def test_firmware_goal_is_whole_centimetres_toward_zero(v, w):
    from decimal import Decimal

    gv, gw = firmware_goal(v, w)
    for asked, got, top in ((v, gv, FIRMWARE_MAX_SPEED), (w, gw, FIRMWARE_MAX_TURN_RATE)):
        # independent: the exact decimal value of v * 100 (as a double), truncated
        cents = int(Decimal(asked * 100).to_integral_value(rounding="ROUND_DOWN"))
        assert got == pytest.approx(max(-top, min(top, cents / 100)), abs=1e-12)
        assert abs(got) <= abs(asked) + 1e-12 and got * asked >= 0


def test_firmware_goal_examples():
    assert firmware_goal(0.219, 0.0) == (0.21, 0.0)
    assert firmware_goal(-0.019, 0.009) == (-0.01, 0.0)
    assert firmware_goal(0.22, -2.84) == (FIRMWARE_MAX_SPEED, -FIRMWARE_MAX_TURN_RATE)
    assert round(FIRMWARE_MAX_SPEED, 4) == 0.2108 and round(FIRMWARE_MAX_TURN_RATE, 3) == 2.635
    assert firmware_goal(float("nan"), float("inf")) == (0.0, FIRMWARE_MAX_TURN_RATE)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(finite, finite, st.floats(-4, 4)), min_size=1, max_size=40))
def test_amcl_rule_is_nav2s_should_update_filter(odoms):
    """Against a direct transcription of shouldUpdateFilter's test on each axis."""
    rule, ref, count = AmclRule(), None, 0
    for pose in odoms:
        rule, published = rule.scan(pose)
        expect = ref is None or (
            abs(pose[0] - ref[0]) > 0.25
            or abs(pose[1] - ref[1]) > 0.25
            or abs(math.remainder(pose[2] - ref[2], 2 * math.pi)) > 0.2
        )
        assert published == expect
        if expect:
            ref, count = pose, count + 1
    assert count >= 1


def test_drift_is_seeded_bounded_and_off_switchable():
    drifts = [Drift.seeded(s) for s in range(200)]
    assert all(abs(d.scale) <= 0.02 and abs(d.heading_rate) <= 0.001 for d in drifts)
    assert np.std([d.scale for d in drifts]) == pytest.approx(0.01, rel=0.25)
    assert len({d.scale for d in drifts}) > 150 and Drift.seeded(5) == Drift.seeded(5)
    bot = Burger.at((0.0, 0.0, 0.3), seed=4, drift=Drift())
    for _ in range(200):
        bot = bot.step(0.05, 0.2, 0.3, commanded=True)
    assert np.allclose(frames.odom_to_map((0.0, 0.0, 0.3), bot.odom), bot.true, atol=1e-9)


@pytest.mark.dds
def test_process_keeps_its_last_command_truncates_and_publishes_amcl_by_nav2s_rule(tmp_path):
    """A real ``buvc turtlebot --amcl`` process: it stands (AMCL publishes once), takes
    0.219 m/s as 0.21 (odometry), drives on at it after commands stop (measured motion),
    and publishes AMCL again only after > 0.25 m of odometry."""
    from buvc.ros2 import msgs
    from buvc.ros2.node import RosNode
    from buvc.ros2.topics import AMCL_POSE, CMD_VEL, ODOM
    from ros2_support import finish, turtlebot

    domain = frames_domain() + 1
    ns = f"tbk_{os.getpid()}"
    bot = turtlebot(
        ns,
        domain,
        tmp_path,
        "--amcl",
        "--amcl-sigma",
        "0",
        "--amcl-sigma-yaw",
        "0",
        "--no-drift",
        "--pose",
        "1,1,0",
        "--max-time",
        "60",
    )
    try:
        with RosNode(domain) as node:
            cmd = node.writer(CMD_VEL, ns)
            odom = node.reader(ODOM, ns)
            amcl = node.reader(AMCL_POSE, ns)
            assert node.wait_matched([cmd, odom, amcl], timeout=60)
            time.sleep(1.5)  # standing: the first scan's pose only
            standing = amcl.take()
            odom.take()
            t0 = time.monotonic()
            while time.monotonic() - t0 < 0.5:  # then commands for 0.5 s, then none
                cmd.write(msgs.twist(0.219, 0.0))
                time.sleep(0.05)
            stopped = time.monotonic()
            got: list = []
            poses: list = []
            while time.monotonic() - stopped < 2.5:  # (amcl_pose keeps only its last)
                node.wait(0.02)
                got += odom.take()
                poses += amcl.take()
            cmd.write(msgs.twist(0.0, 0.0))
            cmd.flush()
    finally:
        finish([bot])
    assert len(standing) == 1 and standing[0].pose.pose.position.x == pytest.approx(1.0)
    assert standing[0].pose.covariance[0] == 0.0
    speeds = [o.twist.twist.linear.x for o in got]
    assert speeds[-1] == pytest.approx(0.21, abs=1e-12) and max(speeds) < 0.2100001
    # 2.5 s without a command: it drove on at 0.21 m/s (about 0.5 m)
    moved = got[-1].pose.pose.position.x - got[0].pose.pose.position.x
    span = (got[-1].header.stamp.sec + got[-1].header.stamp.nanosec * 1e-9) - (
        got[0].header.stamp.sec + got[0].header.stamp.nanosec * 1e-9
    )
    assert span > 2.0 and moved == pytest.approx(0.21 * span, rel=0.05)
    # AMCL: each new pose only once the odometry moved more than 0.25 m since the last
    xs = [1.0] + [p.pose.pose.position.x for p in poses]
    steps = np.diff(xs)
    assert len(poses) >= 2 and np.all(steps > 0.25) and np.all(steps < 0.25 + 0.21 / 5 + 0.01)


def test_amcl_error_matches_its_covariance():
    """The drawn errors' spread is what the published covariance says."""
    from buvc.ros2.turtlebot import amcl_sample

    rng = np.random.default_rng(3)
    samples = [amcl_sample((1.0, 2.0, 3.0), rng, 0.05, 0.03) for _ in range(4000)]
    poses = np.array([p for p, _ in samples])
    err = poses - (1.0, 2.0, 3.0)
    err[:, 2] = [frames.wrap(e) for e in err[:, 2]]
    cov = samples[0][1]
    assert np.allclose(err.var(axis=0), (cov[0], cov[7], cov[35]), rtol=0.1)
    assert abs(np.corrcoef(err[:, 0], err[:, 1])[0, 1]) < 0.05 and cov[1] == 0.0
