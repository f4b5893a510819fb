"""Issue 21's attacks on the agents, replayed over real Cyclone DDS by the test's own
attacker (``tests/attacker.py``, no session, no credentials).

- Decentralised agents (``buvc agent --ros``, no world): forged ``RobotState`` s for
  both robots at the far corner, ``seq = 2**32 - 1``, wall-clock stamps, 50 Hz. Each
  robot took the other to be far away and both drove for the same centroid; now the
  ids are bound to their first writers and the forgeries are counted and ignored.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ros2_support import BUVC, TWO_STARTS, SimulatedBot, finish, true_safety, two_room

ATTACKER = str(Path(__file__).with_name("attacker.py"))


def attacker(spec: dict) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, ATTACKER, json.dumps(spec)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


@pytest.mark.dds
def test_forged_states_cannot_steer_decentralised_agents_into_contact(tmp_path):
    from buvc.comms.dds import pid_domain_id

    scenario = two_room(tmp_path)
    domain = pid_domain_id(os.getpid() + 131)
    ns = f"buvc_forge_{os.getpid()}"
    bots = [SimulatedBot(n, pose, domain) for n, pose in zip("ab", TWO_STARTS, strict=True)]
    agents = [
        subprocess.Popen(
            [
                *BUVC,
                "agent",
                str(scenario),
                "--id",
                str(i),
                "--ros",
                n,
                "--domain",
                str(domain),
                "--max-time",
                "12",
                "--quiet",
                "--namespace",
                ns,
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for i, n in enumerate("ab")
    ]
    forger = attacker(
        {
            "domain": domain,
            "seconds": 30,
            "states": {
                "topic": f"rt/{ns}/state",
                "ids": [0, 1],
                "position": [3.6, 3.6],
                "radius": 0.15,
                "uncertainty": 0.5,
                "seq": 2**32 - 1,
                "rate": 50,
                "after": True,
            },
        }
    )
    try:
        ends = [a.communicate(timeout=90) for a in agents]
    finally:
        finish([*agents, forger])
        found = [bot.stop() for bot in bots]
    assert [a.returncode for a in agents] == [0, 0], [e[1] for e in ends]
    summaries = [json.loads(out) for out, _ in ends]
    a, b = (np.array(t["trajectory"]) for t in found)
    gap = true_safety([a, b], 0.15)[0]
    assert gap > 0, (gap, summaries)
    for s in summaries:  # the forgeries reached them, and were refused
        assert s["rejected_states"].get("wrong_writer", 0) > 50, s["rejected_states"]


def swarm(tmp_path, domain: int, ns: str, *extra: str) -> subprocess.Popen:
    """``buvc swarm turtlebot-buvc --local --json`` on ``domain`` and ``ns``."""
    return subprocess.Popen(
        [
            *BUVC,
            "swarm",
            "turtlebot-buvc",
            "--local",
            "--domain",
            str(domain),
            "--namespace",
            ns,
            "--json",
            "--timeout",
            "150",
            *extra,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _pose_attack(kind: str, ns: str, dt: float) -> dict:
    topic = f"rt/{ns}/pose"
    if kind == "ratchet":  # robot 1's clock run ahead 1 s at a time, 20 times a second
        return {"ratchet": {"topic": topic, "id": 1, "lead": 1.0, "dt": dt, "rate": 20}}
    # a pose for every robot with seq 2**32 - 50, from before the world's first pose
    import buvc

    starts = buvc.load("turtlebot-buvc").robots.positions.tolist()
    return {
        "first_pose": {
            "topic": topic,
            "ids": [0, 1, 2, 3],
            "positions": starts,
            "seq": 2**32 - 50,
            "dt": dt,
            "rate": 20,
        }
    }


@pytest.mark.dds
@pytest.mark.slow
@pytest.mark.parametrize("kind", ["ratchet", "first_pose"])
def test_forged_poses_remove_no_live_robot(tmp_path, kind):
    import buvc
    from buvc.comms.dds import pid_domain_id

    dt = buvc.load("turtlebot-buvc").controller.dt
    domain = pid_domain_id(os.getpid() + (7 if kind == "ratchet" else 11))
    ns = f"poses{os.getpid()}{kind[0]}"
    forger = attacker({"domain": domain, "seconds": 40, **_pose_attack(kind, ns, dt)})
    run = swarm(tmp_path, domain, ns)
    try:
        out, err = run.communicate(timeout=170)
    finally:
        finish([run, forger])
    s = json.loads(out.splitlines()[-1]) if out.strip() else {}
    assert s.get("alive") == [0, 1, 2, 3], (s.get("events"), err[-1500:])
    assert run.returncode == 0 and s["converged"], (s.get("outcome"), err[-1500:])
    assert s["min_pair_gap"] >= 0
    refused = s["agents_rejected"]
    assert refused.get("transport_wrong_sender", 0) > 0, refused


@pytest.mark.dds
def test_an_agent_without_a_session_takes_poses_and_controls_only_from_its_world():
    """Hand deployment (no BUVC_SESSION): the agent binds the world at its first pose; a
    second participant's poses (a clock ratchet) and kill are refused."""
    import threading
    import time

    import buvc
    from buvc.comms.dds import DdsTransport, pid_domain_id
    from buvc.comms.messages import Control, Pose
    from buvc.runtime.agent import AgentState
    from buvc.runtime.agent_loop import AgentReport, serve

    sc = buvc.load("turtlebot-buvc", ["grid.resolution=0.1"])
    domain, ns = pid_domain_id(os.getpid() + 17), f"bind{os.getpid()}"
    topics = ("control", "pose", "cmd")
    with (
        DdsTransport(domain, namespace=ns, topics=("control", "pose", "cmd", "state")) as me,
        DdsTransport(domain, namespace=ns, topics=topics, role="world") as world,
        DdsTransport(domain, namespace=ns, topics=topics, role="world") as forger,
    ):
        assert world.wait_for_peers(1, timeout=30, topics=("pose",))
        assert forger.wait_for_peers(1, timeout=30, topics=("pose",))
        report = AgentReport()
        why: list[str] = []
        loop = threading.Thread(
            target=lambda: why.append(
                serve(
                    me,
                    sc,
                    buvc.make_engine(sc),
                    AgentState.initial(sc, 0),
                    state_wait=0.05,
                    report=report,
                )
            )
        )
        loop.start()
        for k in range(12):
            world.publish(Pose(0, (0.35, 4.65), 0.0, round(k * 0.1, 10), k))
            if k >= 2:  # after the binding: a clock run ahead, and a kill
                lead = 10 * (k - 1)
                forger.publish(Pose(0, (0.35, 4.65), 0.0, round((k + lead) * 0.1, 10), k + lead))
                forger.publish(Control("kill", -1, 0.0))
            time.sleep(0.15)
        world.publish(Control("kill", -1, 1.2))
        loop.join(timeout=20)
    assert why == ["kill"] and report.steps >= 10, (why, report)
    assert report.rejected.as_dict().get("wrong_writer", 0) >= 10, report.rejected
