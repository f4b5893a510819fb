"""Intrusion detection on the robots' topics (``buvc ros``, ``buvc agent --ros``): a second
writer on a robot's odom or a foreign cmd_vel writer, each an attacker process of its
own over real Cyclone DDS, ends the run with exit 3, one line naming the topic and the
attacker's participant, every robot sent zero, never "converged". (Before: the echo
and jitter attacks ended "converged" with robots that barely moved; a foreign cmd_vel
writer went unnoticed.)"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from ros2_support import BUVC, TWO_STARTS, SimulatedBot, finish, two_room

ATTACKER = [sys.executable, str(Path(__file__).with_name("ros2_attacker.py"))]


def driving(domain: int, ros: subprocess.Popen, iterations: int = 3) -> None:
    """Return once the terminal has published ``iterations`` views (it is driving)."""
    from buvc.ros2.node import RosNode
    from buvc.ros2.topics import POSES

    with RosNode(domain) as node:
        view = node.reader(POSES)
        seen, deadline = 0, time.monotonic() + 120
        while seen < iterations and time.monotonic() < deadline and ros.poll() is None:
            node.wait(0.2)
            seen += len(view.take())
    assert ros.poll() is None and seen >= iterations, ros.communicate()


def attacker(mode: str, ns: str, domain: int) -> tuple[subprocess.Popen, str]:
    """An attacker process and its participant's GUID (its first line)."""
    p = subprocess.Popen(
        [*ATTACKER, mode, ns, str(domain)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)},
    )
    assert p.stdout is not None
    return p, p.stdout.readline().strip()


@pytest.mark.dds
@pytest.mark.parametrize(
    "mode, topic, offset",
    [("echo", "/a/odom", 0), ("jitter", "/a/odom", 1), ("cmd_vel", "/a/cmd_vel", 2)],
)
def test_buvc_ros_detects_a_foreign_writer(tmp_path, mode, topic, offset):
    from buvc.comms.dds import pid_domain_id

    domain = pid_domain_id(os.getpid() + 151 + offset)
    bots = [SimulatedBot(ns, pose, domain) for ns, pose in zip("ab", TWO_STARTS, strict=True)]
    ros = subprocess.Popen(
        [
            *BUVC,
            "ros",
            str(two_room(tmp_path)),
            "--robots",
            "a,b",
            "--local",
            "--domain",
            str(domain),
            "--max-time",
            "60",
            "--json",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    spy = None
    try:
        driving(domain, ros)
        spy, guid = attacker(mode, "a", domain)
        started = time.monotonic()
        out, err = ros.communicate(timeout=120)
        latency = time.monotonic() - started
    finally:
        finish([p for p in (ros, spy) if p is not None])
        found = [bot.stop() for bot in bots]
    assert ros.returncode == 3, err
    line = err.strip().splitlines()[-1]
    assert line.startswith(f"buvc: intrusion: {topic} has a foreign writer (participant {guid}")
    summary = json.loads(out)
    assert summary["stop"] == "intrusion" and not summary["converged"], summary
    assert summary["intrusion"] == line.removeprefix("buvc: ")
    assert summary["iterations"] >= 3  # it was running when the attacker came
    assert summary["outcome"].startswith(f"not converged: ended on an intrusion ({topic})")
    assert "nan" not in summary["outcome"]
    # every robot was sent zero last (the attacker's cmd_vel may still reach robot a)
    assert found[1]["last_command"] == [0.0, 0.0]
    if mode != "cmd_vel":
        assert found[0]["last_command"] == [0.0, 0.0]
    print(
        f"{mode}: detected {latency:.2f} s after the attacker started",
        summary["rejected_pose_reasons"],
    )


@pytest.mark.dds
def test_robot_agent_detects_a_foreign_cmd_vel_writer(tmp_path):
    from buvc.comms.dds import pid_domain_id

    domain = pid_domain_id(os.getpid() + 157)
    bot = SimulatedBot("a", TWO_STARTS[0], domain)
    agent = subprocess.Popen(
        [
            *BUVC,
            "agent",
            str(two_room(tmp_path)),
            "--id",
            "0",
            "--ros",
            "a",
            "--domain",
            str(domain),
            "--max-time",
            "60",
            "--quiet",
            "--namespace",
            f"buvc_intrusion_{os.getpid()}",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    spy = None
    try:
        time.sleep(3.0)
        assert agent.poll() is None, agent.communicate()
        spy, guid = attacker("cmd_vel", "a", domain)
        out, err = agent.communicate(timeout=120)
    finally:
        finish([p for p in (agent, spy) if p is not None])
        bot.stop()
    assert agent.returncode == 3, err
    line = err.strip().splitlines()[-1]
    assert line.startswith(f"buvc: intrusion: /a/cmd_vel has a foreign writer (participant {guid}")
    summary = json.loads(out)
    assert summary["intrusion"] == line.removeprefix("buvc: ")


@pytest.mark.dds
def test_an_intruder_before_the_start_ends_it_at_once(tmp_path, capsys):
    """A foreign cmd_vel writer already there when the terminal starts: exit 3 before any
    iteration, one line."""
    from buvc.cli import main
    from buvc.comms.dds import pid_domain_id

    domain = pid_domain_id(os.getpid() + 163)
    bots = [SimulatedBot(ns, pose, domain) for ns, pose in zip("ab", TWO_STARTS, strict=True)]
    spy, guid = attacker("cmd_vel", "b", domain)
    try:
        argv = ["ros", str(two_room(tmp_path)), "--robots", "a,b", "--local"]
        assert main([*argv, "--domain", str(domain)]) == 3
    finally:
        finish([spy])
        for bot in bots:
            bot.stop()
    err = capsys.readouterr().err
    assert err.count("\n") == 1, err
    assert err.startswith(f"buvc: intrusion: /b/cmd_vel has a foreign writer (participant {guid}")
