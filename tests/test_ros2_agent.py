"""``buvc agent --ros NS``: decentralised agents on simulated TurtleBot3s' own topics."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import numpy as np
import pytest

from buvc.ros2.robot_agent import command_of

TWO = """\
name: two-room
domain: {rectangle: [0, 0, 4, 4]}
density: {constant: 1.0}
robots:
  defaults: {radius: 0.15, uncertainty: 0.5}
  positions: [[0.5, 0.5], [0.5, 1.2]]
cells: {kind: buvc}
grid: {resolution: 0.04}
controller: {type: unicycle, k: 1.0, dt: 0.1, max_speed: 0.22, max_turn_rate: 2.84}
stop: {tolerance: 0.001, max_iterations: 5000}
"""


def test_command_of_turns_in_place_toward_the_target_and_never_reverses():
    assert command_of((0, 0), (0.5, 0.5), (0.5, 0.5), 1.0, 0.1, 2.84) == (0.0, 0.0)
    v, w = command_of((0, 0), (-1, 0), (0, 0), 0.0, 0.1, 2.84)
    assert v == 0.0 and abs(w) == pytest.approx(2.84)
    v, w = command_of((-0.1, 0.0), (-1, 0), (0, 0), 0.0, 0.1, 2.84)
    assert v == 0.0  # a step behind the robot: turn, do not reverse


@pytest.mark.dds
def test_two_robot_agents_spread_out_over_their_own_topics(tmp_path):
    from buvc.comms.dds import pid_domain_id

    scenario = tmp_path / "two.yaml"
    scenario.write_text(TWO)
    domain = str(pid_domain_id(os.getpid() + 97))
    python = [sys.executable, "-m", "buvc"]
    bots = [subprocess.Popen([*python, "turtlebot", "--namespace", ns, "--pose", pose,
                              "--local", "--domain", domain, "--max-time", "60", "--truth",
                              str(tmp_path / f"{ns}.json")],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            for ns, pose in (("a", "0.5,0.5,0"), ("b", "0.5,1.2,0"))]
    agents = [subprocess.Popen([*python, "agent", str(scenario), "--id", str(i), "--ros", ns,
                                "--domain", domain, "--max-time", "7", "--quiet",
                                "--namespace", f"buvc_agent_test_{os.getpid()}"],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
              for i, ns in enumerate("ab")]
    try:
        ends = [a.communicate(timeout=60) for a in agents]
    finally:
        for p in bots + agents:
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
            p.communicate(timeout=20)
    assert [a.returncode for a in agents] == [0, 0], [e[1] for e in ends]
    assert [b.returncode for b in bots] == [0, 0]
    summaries = [json.loads(out) for out, _ in ends]
    assert summaries[0]["neighbours_heard"] == [1] and summaries[1]["neighbours_heard"] == [0]
    assert all(s["rejected_states"] == {} for s in summaries)  # grown radii are accepted
    truths = [json.loads((tmp_path / f"{ns}.json").read_text()) for ns in "ab"]
    assert all(t["last_command"] == [0.0, 0.0] for t in truths)
    a, b = (np.array(t["trajectory"]) for t in truths)
    grid = np.arange(max(a[0, 0], b[0, 0]), min(a[-1, 0], b[-1, 0]), 1 / 60)
    pa = np.column_stack([np.interp(grid, a[:, 0], a[:, i]) for i in (1, 2)])
    pb = np.column_stack([np.interp(grid, b[:, 0], b[:, i]) for i in (1, 2)])
    assert (np.hypot(*(pa - pb).T) - 0.3).min() > 0
    # they spread toward their cells' centroids (x = 2 for both, b up the room)
    assert a[-1, 1] > 0.9 and b[-1, 1] > 0.9 and b[-1, 2] > 1.5
