"""Issue 11's attacks, replayed over real DDS on loopback by the test's own rogue.

One ``buvc swarm turtlebot-buvc --local`` run, while a bounded rogue participant
(``tests/dds_probe.py``, no session, no credentials) sends every forged message of the
issue's two tables: NaN and infinite poses, a pose with seq 2³² − 1, NaN, 3 m/s and
(−6, 5) commands (racing the real agent, with the real step numbers), a well-formed but
hostile command racing robot 1's agent, a robot 77 of radius 10⁶, a phantom of radius 5,
a state with stamp NaN, states with seq + 10⁶, and ``kill -1``. No process may crash, no
true gap may fall below zero, the swarm must converge with every robot alive, and the
rejections must be counted by reason.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from buvc.comms.dds import pid_domain_id

PROBE = str(Path(__file__).with_name("dds_probe.py"))
SRC = str(Path(__file__).resolve().parents[1] / "src")
NAN, INF = float("nan"), float("inf")


def _forged(ns: str) -> dict:
    t = f"rt/{ns}"
    state = {
        "id": 1,
        "position": [0.85, 4.65],
        "velocity": [0.0, 0.0],
        "radius": 0.15,
        "uncertainty": 0.7,
        "seq": 5,
        "stamp": 0.5,
    }
    pose = {
        "id": 0,
        "position": [0.35, 4.65],
        "heading": 0.0,
        "stamp": 0.0,
        "seq": 0,
        "velocity": [0.0, 0.0],
    }
    cmd = {"id": 0, "target": [2.5, 2.5], "velocity": [NAN, 0.0], "stamp": 0.0, "seq": 0}
    send = [
        [f"{t}/pose", "pose", {**pose, "position": [NAN, 4.65]}],
        [f"{t}/pose", "pose", {**pose, "position": [INF, 4.65]}],
        [f"{t}/pose", "pose", {**pose, "seq": 2**32 - 1}],
        [f"{t}/cmd", "cmd", cmd],
        [f"{t}/state", "state", {**state, "id": 77, "radius": 1e6, "position": [0.35, 4.65]}],
        [f"{t}/state", "state", {**state, "id": 3, "radius": 5.0, "uncertainty": 0.3}],
        [f"{t}/state", "state", {**state, "stamp": NAN}],
        *([f"{t}/state", "state", {**state, "id": i, "seq": 10**6}] for i in range(4)),
        [f"{t}/control", "control", {"kind": "kill", "id": -1, "stamp": 0.0}],
    ]
    race = [
        [f"{t}/pose", f"{t}/cmd", {**cmd, "velocity": [3.0, 0.0]}],
        [f"{t}/pose", f"{t}/cmd", {**cmd, "id": 2, "velocity": [-6.0, 5.0]}],
        # Well-formed (within the speed limit): robot 1 straight into robot 0.
        [f"{t}/pose", f"{t}/cmd", {**cmd, "id": 1, "velocity": [-0.22, 0.0]}],
    ]
    return {"send": send, "race": race}


@pytest.mark.dds
@pytest.mark.slow
def test_forged_messages_change_nothing_and_are_counted(tmp_path):
    domain, ns = pid_domain_id(), f"attack{os.getpid()}"
    env = {**os.environ, "PYTHONPATH": SRC}
    swarm = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "buvc",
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
            "--out",
            str(tmp_path / "out"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    rogue = subprocess.Popen(
        [
            sys.executable,
            PROBE,
            json.dumps({"domain": domain, "seconds": 12.0, "interval": 0.1, **_forged(ns)}),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        env=env,
    )
    try:
        out, err = swarm.communicate(timeout=170)
        probe, _ = rogue.communicate(timeout=30)
    finally:
        for p in (swarm, rogue):
            if p.poll() is None:
                p.kill()
    assert swarm.returncode == 0, err[-2000:]
    assert json.loads(probe)["sent"] > 100
    s = json.loads(out)
    assert s["converged"] and s["alive"] == [0, 1, 2, 3], s["events"]
    assert s["min_pair_gap"] >= 0 and (s["min_obstacle_clearance"] or 0.0) >= 0
    world, agents = s["rejected"], s["agents_rejected"]
    # The world: NaN and too fast commands (the racing forgeries) are refused.
    assert world.get("not_finite", 0) + world.get("too_fast", 0) > 0, world
    # The agents: NaN/inf poses, unknown robot, phantom radius, NaN stamp, seq leaps,
    # and the kill from a participant outside the run.
    for reason in ("not_finite", "unknown_id", "radius", "seq_jump", "transport_wrong_sender"):
        assert agents.get(reason, 0) > 0, (reason, agents)
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert metrics["summary"]["agents_rejected"] == agents
    assert metrics["summary"]["rejected"] == world
    print(
        f"\nrejected by the world {world}, by the agents {agents}; guard {s['guarded']}; "
        f"{s['iterations']} steps, smallest gap {s['min_pair_gap']:.3f}"
    )
