"""``buvc agent --ros NS``: decentralised agents on simulated TurtleBot3s' own topics."""

from __future__ import annotations

import json
import os
import subprocess

import numpy as np
import pytest

from buvc.ros2.robot_agent import command_of
from buvc.ros2.shaping import Actuator
from ros2_support import BUVC, TWO_STARTS, SimulatedBot, finish, true_safety, two_room


def test_command_of_turns_in_place_toward_the_target_and_never_reverses():
    assert command_of((0, 0), (0.5, 0.5), (0.5, 0.5), 1.0, 0.1, Actuator(0.22, 2.84)) == (0.0, 0.0)
    v, w = command_of((0, 0), (-1, 0), (0, 0), 0.0, 0.1, Actuator(0.22, 2.84))
    assert v == 0.0 and abs(w) == pytest.approx(2.84)
    v, w = command_of((-0.1, 0.0), (-1, 0), (0, 0), 0.0, 0.1, Actuator(0.22, 2.84))
    assert v == 0.0  # a step behind the robot: turn, do not reverse


@pytest.mark.dds
def test_two_robot_agents_spread_out_over_their_own_topics(tmp_path):
    from buvc.comms.dds import pid_domain_id

    scenario = two_room(tmp_path)
    domain = pid_domain_id(os.getpid() + 97)
    bots = [SimulatedBot(ns, pose, domain) for ns, pose in zip("ab", TWO_STARTS, strict=True)]
    agents = [
        subprocess.Popen(
            [
                *BUVC,
                "agent",
                str(scenario),
                "--id",
                str(i),
                "--ros",
                ns,
                "--domain",
                str(domain),
                "--max-time",
                "5",
                "--quiet",
                "--namespace",
                f"buvc_agent_test_{os.getpid()}",
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for i, ns in enumerate("ab")
    ]
    try:
        ends = [a.communicate(timeout=60) for a in agents]
    finally:
        finish(agents)
        found = [bot.stop() for bot in bots]
    assert [a.returncode for a in agents] == [0, 0], [e[1] for e in ends]
    summaries = [json.loads(out) for out, _ in ends]
    assert summaries[0]["neighbours_heard"] == [1] and summaries[1]["neighbours_heard"] == [0]
    assert all(s["rejected_states"] == {} for s in summaries)  # grown radii are accepted
    assert all(t["last_command"] == [0.0, 0.0] for t in found)
    a, b = (np.array(t["trajectory"]) for t in found)
    assert true_safety([a, b], 0.15)[0] > 0
    # they spread toward their cells' centroids (x = 2 for both, b up the room): in 5 s
    # less 1 s of listening, about 0.8 m each (the real firmware: 0.21 m/s at most)
    assert a[-1, 1] > 0.8 and b[-1, 1] > 0.8 and b[-1, 2] > 1.4, (a[-1], b[-1])


def test_agent_on_ros_topics_checks_its_keystore_first(tmp_path, capsys):
    """``--secure`` on ROS topics (tests/test_ros2_secure.py runs it): a keystore without
    this robot's enclave is one line before any DDS entity exists."""
    from buvc.cli import main

    keys = str(tmp_path / "keys")
    assert main(["agent", "turtlebot-room", "--id", "0", "--ros", "tb3_0", "--secure", keys]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"buvc: error: --secure {keys}: enclave 'robot_0' lacks cert.pem")
    assert err.count("\n") == 1
