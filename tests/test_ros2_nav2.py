"""``buvc ros --pose amcl`` as a lab with nav2 runs it: four simulated TurtleBot3s with the
real firmware's behaviour (last command kept, commands truncated to whole cm/s, drifting
odometry) and nav2's AMCL rule (a pose only at start and after 0.25 m / 0.2 rad of
motion) converge on ROBOTIS's turtlebot3_world nav2 map (tests/data/turtlebot3_world,
unchanged, with its NOTICE) at the scenario's own tolerance, with no contact by the
robots' true trajectories. (Before: robots declared silent while AMCL
was quiet, and a 5 mm tolerance with 1 cm/s steps: not converged at 1500 iterations.)"""

from __future__ import annotations

import json
import os
import subprocess
import time
from pathlib import Path

import numpy as np
import pytest

from ros2_support import BUVC, finish, true_safety, truths, turtlebot

WORLD = str(Path(__file__).parent / "data" / "turtlebot3_world" / "scenario.yaml")
HEADINGS = [f"robots.list[{i}].heading={h}" for i, h in enumerate((-0.8, -0.3, -1.3, 0.4))]


@pytest.mark.dds
def test_four_nav2_turtlebots_converge_on_the_map(tmp_path):
    from buvc.comms.dds import pid_domain_id
    from buvc.config.load import load

    scenario = load(WORLD, HEADINGS)
    sets = [arg for h in HEADINGS for arg in ("--set", h)]
    domain = pid_domain_id(os.getpid() + 173)
    names = [f"nav_{os.getpid()}_{i}" for i in range(4)]
    bots = [
        turtlebot(
            ns,
            domain,
            tmp_path,
            "--scenario",
            WORLD,
            "--id",
            str(i),
            *sets,
            "--seed",
            str(i),
            "--amcl",
            "--max-time",
            "240",
        )
        for i, ns in enumerate(names)
    ]
    try:
        ros = subprocess.run(
            [
                *BUVC,
                "ros",
                WORLD,
                "--robots",
                ",".join(names),
                "--pose",
                "amcl",
                "--rate",
                "20",
                "--local",
                "--domain",
                str(domain),
                "--max-time",
                "150",
                "--json",
                *sets,
            ],
            capture_output=True,
            text=True,
            timeout=200,
        )
        time.sleep(0.3)
    finally:
        ends = finish(bots)
    assert ros.returncode == 0, ros.stderr
    assert [b.returncode for b in bots] == [0, 0, 0, 0], [e[1] for e in ends]
    summary = json.loads(ros.stdout)
    assert summary["stop"] == "converged" and summary["converged"], summary
    assert summary["stop_tolerance"] == 0.01  # 5 mm, raised to twice the 5 mm dead band
    assert not any("silent" in e for e in summary["events"]), summary["events"]
    assert summary["rejected_poses"] == 0 and summary["intrusion"] is None
    found = truths(tmp_path, names)
    assert all(t["last_command"] == [0.0, 0.0] for t in found)
    trajectories = [np.array(t["trajectory"]) for t in found]
    gap, clear, span = true_safety(trajectories, 0.15, scenario.environment)
    assert gap > 0 and clear > 0, (gap, clear)
    final = np.array([t[-1, 1:3] for t in trajectories])
    moved = np.hypot(*(final - scenario.robots.positions).T)
    assert moved.max() > 1.0 and moved.sum() > 3.0, moved  # the team spread over the arena
    # every robot's true pose within the error bound it was planned with
    error = np.hypot(*(final - np.array(summary["final_positions"])).T)
    assert np.all(error <= np.array(summary["error_bounds"])), (error, summary["error_bounds"])
    print(
        f"nav2 AMCL: converged in {summary['iterations']} iterations ({summary['seconds']} s);"
        f" smallest true gap {gap:.3f} m, clearance {clear:.3f} m; errors {error.round(3)}"
        f" within {summary['error_bounds']}"
    )
