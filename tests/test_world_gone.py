"""The world's end, seen from its agents and from its results, over real Cyclone DDS.

An agent knows from DDS that its world is gone (the world's pose writer is unmatched: at
once when the world closes its participant, when its lease runs out when it is killed),
not from a pose timeout, so it exits within seconds whatever the team size; a world
whose Python is merely busy keeps its lease. A world stopped by SIGTERM still writes
``metrics.json`` and its summary, which say that the run was interrupted.
"""

from __future__ import annotations

import json
import os
import selectors
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from buvc.comms.dds import WORLD_LEASE, DdsTransport, pid_domain_id
from buvc.comms.messages import ALL_ROBOTS, Command, Control, Pose, RobotState
from buvc.runtime.swarm import SwarmPlan

SRC = str(Path(__file__).resolve().parents[1] / "src")
GRACE = 1.5  # buvc agent's default --world-grace

# One slow robot on a coarse grid: cheap steps, and a run far longer than the tests need.
ALONE = """\
name: alone
domain: {rectangle: [0, 0, 5, 5]}
robots: {defaults: {radius: 0.15}, positions: [[0.5, 0.5]]}
cells: {kind: buvc}
grid: {resolution: 0.1}
controller: {type: single_integrator, dt: 0.1, max_speed: 0.2}
stop: {tolerance: 0.001, max_iterations: 5000}
"""


def _start(tmp_path: Path, name: str) -> tuple[SwarmPlan, subprocess.Popen, subprocess.Popen]:
    """A real world process and its agent (as ``buvc swarm`` starts them)."""
    scenario = tmp_path / "alone.yaml"
    scenario.write_text(ALONE)
    plan = SwarmPlan(
        str(scenario),
        robots=1,
        domain=pid_domain_id(),
        namespace=f"{name}{os.getpid()}",
        out=str(tmp_path / "out"),
        session=f"{name}-session",
        quiet=True,
    )
    env = {**plan.env(), "PYTHONPATH": SRC}
    world = subprocess.Popen(plan.world_argv(), stdout=subprocess.PIPE, text=True, env=env)
    agent = subprocess.Popen(plan.agent_argv(0), stdout=subprocess.PIPE, text=True, env=env)
    return plan, world, agent


def _wait_for_step(plan: SwarmPlan, step: int, timeout: float = 60.0) -> None:
    """Block until an agent broadcasts its state of ``step`` (the run is under way)."""
    with DdsTransport(plan.domain, namespace=plan.namespace, topics=("state",)) as ear:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            ear.wait(0.2)
            if any(isinstance(m, RobotState) and m.seq >= step for m in ear.poll()):
                return
    raise AssertionError(f"no agent reached step {step} within {timeout:g} s")


def _stopped(agent: subprocess.Popen, since: float, timeout: float) -> tuple[float, dict]:
    """When (seconds after ``since``) the agent printed its report (after it closed its
    participant, before Python's teardown), and the report."""
    assert agent.stdout is not None
    with selectors.DefaultSelector() as sel:
        sel.register(agent.stdout, selectors.EVENT_READ)
        deadline = time.monotonic() + timeout
        while (left := deadline - time.monotonic()) > 0 and sel.select(left):
            line = agent.stdout.readline()
            if not line:
                break  # it exited without a report
            if line.startswith("{"):
                return time.monotonic() - since, json.loads(line)
    return float("inf"), {}


def _report(agent: subprocess.Popen) -> dict:
    """The report of an agent that has exited."""
    out = agent.stdout.read() if agent.stdout else ""
    lines = [ln for ln in out.splitlines() if ln.startswith("{")]
    return json.loads(lines[-1]) if lines else {}


def _stop_all(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        if p.poll() is None:
            p.kill()
        p.wait(10)


@pytest.mark.dds
def test_a_world_stopped_by_sigterm_writes_results_that_say_so(tmp_path):
    plan, world, agent = _start(tmp_path, "term")
    try:
        _wait_for_step(plan, 2)
        world.send_signal(signal.SIGTERM)
        out, _ = world.communicate(timeout=60)
        # Its last act is a Control("kill") to every agent.
        _, report = _stopped(agent, time.monotonic(), 15)
    finally:
        _stop_all([world, agent])
    assert world.returncode == 128 + signal.SIGTERM  # interrupted, as every buvc command
    summary = json.loads(out.strip().splitlines()[-1])
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert metrics["summary"] == summary
    assert summary["stopped_early"] == "interrupted" and not summary["converged"]
    assert summary["outcome"].startswith("stopped early (interrupted) after ")
    assert any("stopped early (interrupted)" in e for e in summary["events"])
    k, rows = summary["iterations"], len(metrics["series"]["cost"])
    assert k >= 2 and rows in (k, k + 1)  # every step so far (k + 1: stopped as it advanced)
    assert len(metrics["trajectories"]) == len(metrics["alive"]) == rows
    assert summary["alive"] == [0]
    text = (tmp_path / "out" / "summary.md").read_text()
    assert "stopped early (interrupted)" in text and "stop.max_iterations" not in text
    assert report["stopped"] == "kill", report


@pytest.mark.dds
def test_agents_of_a_killed_world_exit_when_its_lease_runs_out(tmp_path):
    plan, world, agent = _start(tmp_path, "kill9")
    # The pose timeout cannot explain an exit within the bound below.
    assert plan.timing.world_timeout > 4 * (WORLD_LEASE + GRACE)
    try:
        _wait_for_step(plan, 1)
        world.kill()  # SIGKILL: no goodbye, no Control("kill")
        killed = time.monotonic()
        world.wait(10)
        gone, report = _stopped(agent, killed, plan.timing.world_timeout)
    finally:
        _stop_all([world, agent])
    print(f"\nthe agent stopped {gone:.2f} s after its world's SIGKILL")
    assert report["stopped"] == "world_gone", report
    # The lease's rest (at most WORLD_LEASE), the grace, the participant's deletion.
    assert gone < WORLD_LEASE + GRACE + 3.0


def _answered(world: DdsTransport, k: int, timeout: float = 30.0) -> bool:
    """Publish robot 0's pose of step ``k`` until its command for ``k`` comes back."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        world.publish(Pose(0, (0.5, 0.5), 0.0, round(0.1 * k, 10), k))
        world.wait(0.3)
        if any(isinstance(m, Command) and m.seq == k for m in world.poll()):
            return True
    return False


@pytest.mark.dds
def test_a_busy_world_keeps_its_agents_and_one_that_closes_loses_them_at_once(tmp_path):
    scenario = tmp_path / "alone.yaml"
    scenario.write_text(ALONE)
    domain, ns = pid_domain_id(), f"close{os.getpid()}"
    argv = [sys.executable, "-m", "buvc", "agent", str(scenario), "--id", "0"]
    argv += ["--domain", str(domain), "--namespace", ns, "--world-timeout", "120", "--quiet"]
    agent = subprocess.Popen(
        argv, stdout=subprocess.PIPE, text=True, env={**os.environ, "PYTHONPATH": SRC}
    )
    try:
        with DdsTransport(domain, namespace=ns, topics=("pose", "cmd"), role="world") as world:
            assert world.wait_for_peers(1, timeout=60, topics=("pose",))
            assert _answered(world, 0), "the agent never answered its first pose"
            # The world's Python holds the GIL, longer than lease and grace together:
            # Cyclone's own threads keep the lease, so the agent is still there.
            busy = time.monotonic() + WORLD_LEASE + GRACE + 0.5
            while time.monotonic() < busy:
                pass
            assert agent.poll() is None, _report(agent)  # it did not leave
            assert _answered(world, 1)
        closed = time.monotonic()  # the participant is deleted: unmatched at once
        gone, report = _stopped(agent, closed, 60)
    finally:
        _stop_all([agent])
    print(f"\nthe agent stopped {gone:.2f} s after its world closed")
    assert report["stopped"] == "world_gone", report
    assert gone < GRACE + 3.0


@pytest.mark.dds
def test_a_kill_taken_after_its_world_left_is_still_obeyed():
    # A world's last act is a Control("kill") and closing: an agent that takes the
    # sample only after the world left can no longer read the writer's session, so it
    # must have noted it while the writer was matched.
    domain, ns, token = pid_domain_id(), f"late{os.getpid()}", b"late-session"
    with DdsTransport(domain, namespace=ns, topics=("control",), session=token) as agent:
        with DdsTransport(domain, namespace=ns, topics=("control",), session=token) as world:
            assert agent.wait_for_peers(1, timeout=30)
            assert agent.poll() == []  # the agent's loop polls all along
            world.publish(Control("kill", ALL_ROBOTS, 1.0))
        deadline = time.monotonic() + 10
        while agent.matched("control")[1] and time.monotonic() < deadline:
            time.sleep(0.02)
        assert agent.matched("control")[1] == 0  # the world has left
        assert agent.poll() == [Control("kill", ALL_ROBOTS, 1.0)]
        assert agent.rejections == {}


@pytest.mark.parametrize("value", ["0", "-1", "nan", "inf"])
def test_the_world_grace_is_checked_like_a_scenario_value(value, capsys):
    from buvc.cli import main

    argv = ["agent", "turtlebot-buvc", "--id", "0", "--domain", "5", "--world-grace", value]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("buvc: error: agent: argument --world-grace: ") and "\n" not in err
