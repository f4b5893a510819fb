"""Runtime hardening beyond message validation: CLI arguments, silent robots, total loss,
agents that outlive their world, the summary's truth."""

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import buvc
from buvc.cli import main as cli
from buvc.comms.dds import DdsTransport, pid_domain_id
from buvc.comms.messages import Pose
from buvc.runtime.inmemory import run_inmemory

SRC = str(Path(__file__).resolve().parents[1] / "src")


@pytest.mark.parametrize("argv, words", [
    (["--radius", "-1"], "--radius"),
    (["--radius", "nan"], "--radius"),
    (["--uncertainty", "2"], "--uncertainty"),
    (["--radius", "0.3"], "declared"),           # robot 0's radius is the scenario's
    (["--timeout", "inf"], "--timeout"),
    (["--state-wait", "-1"], "--state-wait"),
    (["--world-timeout", "0"], "--world-timeout"),
    (["--id", "9"], "--id"),
    (["--roster", "2"], "--roster"),
])
def test_agent_arguments_are_checked_like_scenario_values(argv, words, capsys):
    base = ["agent", "turtlebot-buvc", "--id", "0", "--domain", "5", "--quiet"]
    assert cli([*base, *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("buvc: error: agent: ") and words in err and "\n" not in err


@pytest.mark.parametrize("argv, words", [
    (["--noise", "-1"], "--noise"), (["--cmd-timeout", "nan"], "--cmd-timeout"),
    (["--kill", "7@1"], "no robot 7"), (["--join", "9,9@1"], "free space"),
    (["--agents", "0"], "--agents"),
])
def test_world_arguments_are_checked(argv, words, capsys):
    from buvc.cli._world import main as world_main

    assert world_main(["turtlebot-buvc", "--domain", "5", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("buvc world: error: ") and words in err and "\n" not in err


def test_total_loss_never_converges_and_never_touches():
    sc = buvc.load("turtlebot-buvc", ["grid.resolution=0.05", "stop.max_iterations=150"])
    run = run_inmemory(sc, drop=1.0, seed=0)
    assert not run.converged
    assert np.all(run.pair_gaps >= 0), run.pair_gaps.min()
    assert run.summary()["alive"] == [0, 1, 2, 3]


def test_a_crashed_robot_stays_a_body_nobody_drives_into():
    sc = buvc.load("turtlebot-buvc", ["grid.resolution=0.05", "stop.max_iterations=250"])
    run = run_inmemory(sc, kills=[(0, 1.0)])
    s = run.summary()
    assert s["alive"] == [1, 2, 3]
    # pair_gaps include the wreck (the world keeps its body), and never go below zero
    assert np.all(run.pair_gaps >= 0), run.pair_gaps.min()


@pytest.mark.dds
def test_an_agent_whose_world_is_gone_exits_within_seconds():
    domain, ns = pid_domain_id(), f"gone{os.getpid()}"
    agent = subprocess.Popen(
        [sys.executable, "-m", "buvc", "agent", "turtlebot-buvc", "--id", "0", "--domain",
         str(domain), "--namespace", ns, "--world-timeout", "1.5", "--quiet",
         "--set", "grid.resolution=0.05"],
        stdout=subprocess.PIPE, text=True, env={**os.environ, "PYTHONPATH": SRC})
    try:
        with DdsTransport(domain, namespace=ns, topics=("pose", "cmd")) as world:
            assert world.wait_for_peers(1, timeout=30, topics=("pose",))
            deadline = time.monotonic() + 10
            got = False
            while not got and time.monotonic() < deadline:
                world.publish(Pose(0, (0.35, 4.65)))
                world.wait(0.3)
                got = any(m.id == 0 for m in world.poll())
            assert got  # the agent answered: it has had its pose
        gone = time.monotonic()
        out, _ = agent.communicate(timeout=15)
        assert time.monotonic() - gone < 6
    finally:
        if agent.poll() is None:
            agent.kill()
    report = json.loads(out.strip().splitlines()[-1])
    assert agent.returncode == 0 and report["stopped"] == "world_gone", report
