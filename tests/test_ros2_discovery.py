"""cmd_vel's type from DDS discovery: TwistStamped robots driven by a terminal not told so;
the errors of a robot without a cmd_vel reader and of a type forced against the robot's."""

from __future__ import annotations

import json
import os
import subprocess
import threading
import time

import pytest

from buvc.cli import main
from buvc.ros2.discovery import CommandTypeError, Endpoint, command_type
from ros2_support import BUVC, TWO_STARTS, SimulatedBot, two_room


def test_command_type_from_the_readers():
    stamped = Endpoint("r", "p1", "geometry_msgs::msg::dds_::TwistStamped_")
    assert command_type([stamped], "p0") == "geometry_msgs/msg/TwistStamped"
    assert command_type([stamped], "p1") is None  # our own readers do not count
    assert command_type([], "p0") is None
    with pytest.raises(CommandTypeError, match="std_msgs::msg::dds_::String_"):
        command_type([Endpoint("r", "p1", "std_msgs::msg::dds_::String_")], "p0")
    twist = Endpoint("q", "p2", "geometry_msgs::msg::dds_::Twist_")
    with pytest.raises(CommandTypeError, match="both"):
        command_type([stamped, twist], "p0")


@pytest.mark.dds
def test_stamped_robots_found_by_discovery_converge(tmp_path):
    """Robots that take TwistStamped (TurtleBot3 on Jazzy), a terminal without
    --stamped: it reads the type from discovery, drives them to convergence and reports
    one matched reader each. (Before: it wrote Twist, nothing matched, "stalled".)"""
    from buvc.comms.dds import pid_domain_id

    scenario = two_room(tmp_path)
    domain = pid_domain_id(os.getpid() + 131)
    bots = [
        SimulatedBot(ns, pose, domain, stamped=True)
        for ns, pose in zip("ab", TWO_STARTS, strict=True)
    ]
    try:
        ros = subprocess.run(
            [
                *BUVC,
                "ros",
                str(scenario),
                "--robots",
                "a,b",
                "--local",
                "--domain",
                str(domain),
                "--max-time",
                "90",
                "--rate",
                "20",
                "--set",
                "stop.tolerance=0.05",  # converging is the point, not how closely
                "--json",
            ],
            capture_output=True,
            text=True,
            timeout=150,
        )
        time.sleep(0.3)
    finally:
        found = [bot.stop() for bot in bots]
    assert ros.returncode == 0, ros.stderr
    summary = json.loads(ros.stdout)
    assert summary["stop"] == "converged" and summary["converged"], summary
    assert summary["cmd_vel"] == {
        ns: {"type": "geometry_msgs/msg/TwistStamped", "matched_readers": 1} for ns in "ab"
    }
    assert all(f["commands"] > 20 and f["last_command"] == [0.0, 0.0] for f in found)
    print("stamped: converged in", summary["iterations"], "iterations")


def _odometry_only(ns: str, domain: int, stop: threading.Event) -> threading.Thread:
    """A robot whose odometry comes but whose cmd_vel nobody reads (a driver down)."""
    from buvc.ros2 import msgs
    from buvc.ros2.node import RosNode
    from buvc.ros2.topics import ODOM

    def run() -> None:
        with RosNode(domain) as node:
            out = node.writer(ODOM, ns)
            while not stop.is_set():
                out.write(msgs.odometry(time.time(), 0.0, 0.0, 0.0, 0.0, 0.0))
                time.sleep(0.05)

    t = threading.Thread(target=run, daemon=True)
    t.start()
    return t


@pytest.mark.dds
def test_no_cmd_vel_reader_and_forced_wrong_type_are_one_line(tmp_path, capsys):
    from buvc.comms.dds import pid_domain_id

    scenario = str(two_room(tmp_path))
    domain = pid_domain_id(os.getpid() + 137)
    stop = threading.Event()
    threads = [_odometry_only(ns, domain, stop) for ns in "ab"]
    base = ["ros", scenario, "--robots", "a,b", "--local", "--domain", str(domain)]
    try:
        assert main(base) == 2
    finally:
        stop.set()
        for t in threads:
            t.join(10)
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert "robot a: no reader on /a/cmd_vel within 5 s" in err and "bringup" in err, err
    domain = pid_domain_id(os.getpid() + 139)
    bots = [
        SimulatedBot(ns, pose, domain, stamped=True)
        for ns, pose in zip("ab", TWO_STARTS, strict=True)
    ]
    try:
        argv = ["ros", scenario, "--robots", "a,b", "--local", "--domain", str(domain)]
        assert main([*argv, "--no-stamped"]) == 2
    finally:
        for bot in bots:
            bot.stop()
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert "robot a: /a/cmd_vel is read as geometry_msgs/msg/TwistStamped" in err, err
    assert "drop --no-stamped" in err
