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
