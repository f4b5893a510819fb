"""Runtime hardening beyond message validation: CLI arguments, silent robots, total loss,
agents that outlive their world, the summary's truth."""

import json
import os
import time

import numpy as np
import pytest

import buvc
from buvc.cli import main as cli
from buvc.comms.dds import DdsTransport, pid_domain_id
from buvc.comms.messages import Pose
from buvc.runtime.inmemory import run_inmemory
from processes import echo_command, start, start_agent


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--radius", "-1"], "--radius"),
        (["--radius", "nan"], "--radius"),
        (["--uncertainty", "2"], "--uncertainty"),
        (["--radius", "0.3"], "declared"),  # robot 0's radius is the scenario's
        (["--timeout", "inf"], "--timeout"),
        (["--state-wait", "-1"], "--state-wait"),
        (["--world-timeout", "0"], "--world-timeout"),
        (["--id", "9"], "--id"),
        (["--roster", "2"], "--roster"),
    ],
)
def test_agent_arguments_are_checked_like_scenario_values(argv, words, capsys):
    base = ["agent", "turtlebot-buvc", "--id", "0", "--domain", "5", "--quiet"]
    assert cli([*base, *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("buvc: error: agent: ") and words in err and "\n" not in err


@pytest.mark.parametrize(
    "argv, words",
    [
        (["--noise", "-1"], "--noise"),
        (["--cmd-timeout", "nan"], "--cmd-timeout"),
        (["--kill", "7@1"], "no robot 7"),
        (["--join", "9,9@1"], "free space"),
        (["--agents", "0"], "--agents"),
        (["--missing-limit", "0"], "--missing-limit"),
    ],
)
def test_world_arguments_are_checked(argv, words, capsys):
    assert cli(["world", "turtlebot-buvc", "--domain", "5", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("buvc: error: world: ") and words in err and "\n" not in err


def test_swarm_limits_grow_with_the_team():
    # 100 agents on one machine: a step costs all their CPU time, so the world waits
    # longer for commands, removes a robot later, and agents wait longer for poses.
    from buvc.runtime.swarm import SwarmPlan, Timing

    small, large = Timing.for_team(4), Timing.for_team(100)
    assert small.cmd_timeout < large.cmd_timeout and small.missing_limit < large.missing_limit
    assert large.world_timeout > large.cmd_timeout  # a slow step never looks like a dead world
    plan = SwarmPlan("team.yaml", robots=100)
    world, agent = " ".join(plan.world_argv()), " ".join(plan.agent_argv(7))
    assert f"--cmd-timeout {large.cmd_timeout!r}" in world
    assert f"--startup-timeout {large.startup_timeout!r}" in world
    assert f"--missing-limit {large.missing_limit}" in world
    assert f"--world-timeout {large.world_timeout!r}" in agent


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
def test_a_world_still_matched_but_silent_is_left_after_the_pose_timeout():
    # The fallback of docs/runtime.md, "The world is gone": DDS still matches the
    # world (tests/test_world_gone.py covers a world that closes or dies), but no pose
    # comes any more: the agent leaves after --world-timeout, not --world-grace.
    domain, ns = pid_domain_id(), f"gone{os.getpid()}"
    agent = start_agent(
        "turtlebot-buvc", domain, ns, "--world-timeout", "2.5", "--set", "grid.resolution=0.05"
    )
    try:
        with DdsTransport(domain, namespace=ns, topics=("pose", "cmd"), role="world") as world:
            assert world.wait_for_peers(1, timeout=30, topics=("pose",))
            deadline = time.monotonic() + 10
            got = False
            while not got and time.monotonic() < deadline:
                world.publish(Pose(0, (0.35, 4.65)))
                world.wait(0.3)
                got = any(m.id == 0 for m in world.poll())
            assert got  # the agent answered: it has had its pose
            silent = time.monotonic()
            out, _ = agent.communicate(timeout=15)  # the world stays open meanwhile
            waited = time.monotonic() - silent
    finally:
        if agent.poll() is None:
            agent.kill()
    # Not before the pose timeout (the world is still matched), and soon after it.
    assert 2.0 < waited < 8, waited
    report = json.loads(out.strip().splitlines()[-1])
    assert agent.returncode == 0 and report["stopped"] == "world_gone", report


ALONE = """\
name: alone
domain: {rectangle: [0, 0, 5, 5]}
robots: {defaults: {radius: 0.15}, positions: [[0.5, 0.5]]}
cells: {kind: buvc}
grid: {resolution: 0.1}
controller: {type: single_integrator, dt: 0.1, max_speed: 1.0}
"""


@pytest.mark.dds
def test_stop_holds_the_robot_and_start_moves_it_again(tmp_path):
    # The test is the world: it owns the session token, so its controls are obeyed.
    from buvc.comms.messages import Command, Control

    scenario = tmp_path / "alone.yaml"
    scenario.write_text(ALONE)
    domain, ns, token = pid_domain_id(), f"stop{os.getpid()}", "stop-test-session"
    agent = start_agent(str(scenario), domain, ns, "--world-timeout", "20", BUVC_SESSION=token)
    speeds: dict[str, list[float]] = {"go": [], "stopped": [], "started": []}
    try:
        with DdsTransport(
            domain,
            namespace=ns,
            topics=("control", "pose", "cmd"),
            role="world",
            session=token.encode(),
        ) as world:
            assert world.wait_for_peers(1, timeout=30)
            k, phase = 0, "go"
            deadline = time.monotonic() + 40
            while time.monotonic() < deadline and len(speeds["started"]) < 3:
                world.publish(Pose(0, (0.5, 0.5), 0.0, round(k * 0.1, 10), k))
                got = None
                until = time.monotonic() + 2.0
                while got is None and time.monotonic() < until:
                    world.wait(0.1)
                    got = next(
                        (m for m in world.poll() if isinstance(m, Command) and m.seq == k), None
                    )
                if got is None:
                    continue  # lost (best effort): send the pose again
                speeds[phase].append(float(np.hypot(*got.velocity)))
                k += 1
                if phase == "go" and len(speeds["go"]) >= 3:
                    world.publish(Control("stop", 0, k * 0.1))
                    phase = "stopping"
                    speeds["stopping"] = []
                elif phase == "stopping" and speeds["stopping"][-1] == 0.0:
                    phase = "stopped"  # the control arrived (reliable, not instantly)
                elif phase == "stopped" and len(speeds["stopped"]) >= 3:
                    world.publish(Control("start", 0, k * 0.1))
                    phase = "restarting"
                    speeds["restarting"] = []
                elif phase == "restarting" and speeds["restarting"][-1] > 0.0:
                    phase = "started"
            world.publish(Control("kill", 0, k * 0.1))
            out, _ = agent.communicate(timeout=15)
    finally:
        if agent.poll() is None:
            agent.kill()
    assert min(speeds["go"]) > 0.1 and len(speeds["started"]) >= 3, speeds
    assert speeds["stopped"] == [0.0] * len(speeds["stopped"]) and speeds["stopped"]
    assert min(speeds["started"]) > 0.1
    report = json.loads(out.strip().splitlines()[-1])
    assert report["stopped"] == "kill" and report["held"] >= 4, report


@pytest.mark.dds
def test_close_survives_a_reader_that_never_acknowledges():
    # cyclonedds 11.0.1's wait_for_acks raises AttributeError when it times out: a peer
    # that is stopped (SIGSTOP) never acknowledges the final reliable control.
    import signal

    from buvc.comms.messages import Control

    domain, ns = pid_domain_id(), f"acks{os.getpid()}"
    echo = start(echo_command(domain, "--namespace", ns, "--lifetime", "30"))
    try:
        t = DdsTransport(domain, namespace=ns, topics=("control",))
        assert t.wait_for_peers(1, timeout=30)
        echo.send_signal(signal.SIGSTOP)
        for k in range(40):  # more than the history: the writer must wait for acks
            t.publish(Control("stop", -1, float(k)))
        started = time.monotonic()
        t.close(ack_timeout=0.3)  # must neither raise nor hang
        assert time.monotonic() - started < 3
        assert t.closed
    finally:
        echo.send_signal(signal.SIGCONT)
        echo.kill()
        echo.wait(5)


@pytest.mark.dds
def test_an_agent_survives_failing_dds_calls():
    # Real Cyclone failures: the agent's command writer, state writer and wait set are
    # deleted underneath it (DDS_RETCODE_BAD_PARAMETER on every later call).
    import threading

    from buvc.comms._cyclone import _lib
    from buvc.runtime.agent import AgentState
    from buvc.runtime.agent_loop import AgentReport, serve

    sc = buvc.load("turtlebot-buvc", ["grid.resolution=0.1"])
    domain, ns = pid_domain_id(), f"fail{os.getpid()}"
    with (
        DdsTransport(domain, namespace=ns, topics=("pose", "cmd", "state")) as agent_side,
        DdsTransport(domain, namespace=ns, topics=("pose",)) as world,
    ):
        assert world.wait_for_peers(1, timeout=30)
        for key in (("cmd", None), ("state", None)):
            _lib().dds_delete(agent_side._writers[key]._ref)
        _lib().dds_delete(agent_side._waitset._ref)
        report = AgentReport()
        why: list[str] = []
        loop = threading.Thread(
            target=lambda: why.append(
                serve(
                    agent_side,
                    sc,
                    buvc.make_engine(sc),
                    AgentState.initial(sc, 0),
                    state_wait=0.05,
                    world_timeout=1.0,
                    report=report,
                )
            )
        )
        loop.start()
        for k in range(10):
            world.publish(Pose(0, (0.35, 4.65), 0.0, round(k * 0.1, 10), k))
            time.sleep(0.2)
        loop.join(timeout=20)
    assert why == ["world_gone"] and report.steps >= 5, (why, report)
    assert report.rejected.as_dict().get("dds_error", 0) >= 2 * report.steps
