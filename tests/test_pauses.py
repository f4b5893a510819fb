"""Issue 21's pauses, over real Cyclone DDS: honest outcomes of ``buvc swarm``.

- A world paused (SIGSTOP) for 8 s loses every agent (they see its lease run out):
  the run ends with exit 3 and an outcome that says the team was lost (it said
  "stopped at its limit stop.max_iterations" and exited 0).
- An agent paused 12 s is removed, and readmitted (as a join) when it answers again.
- ``buvc swarm --json`` under SIGTERM prints the summary so far, then one line.
- No NaN in any outcome (a run that removed a robot said "mean distance to target nan").
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

import buvc
from buvc.runtime.inmemory import run_inmemory
from processes import SRC


def _children(pid: int) -> list[int]:
    out = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        text = (task / "children").read_text().split()
        out += [int(c) for c in text]
    return out


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


class Swarm:
    """``buvc swarm turtlebot-buvc --local`` with its stderr watched line by line."""

    def __init__(self, tmp_path, *extra: str) -> None:
        from buvc.comms.dds import pid_domain_id

        argv = [sys.executable, "-m", "buvc", "swarm", "turtlebot-buvc", "--local"]
        self.domain = pid_domain_id(os.getpid() + len(extra) * 13 + 3)
        argv += ["--domain", str(self.domain)]
        argv += ["--out", str(tmp_path / "out"), "--timeout", "150", *extra]
        self.proc = subprocess.Popen(
            argv,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
            env={**os.environ, "PYTHONPATH": SRC},
        )
        self.err: list[str] = []
        self.stepped = threading.Event()
        self._watcher = threading.Thread(target=self._watch, daemon=True)
        self._watcher.start()

    def _watch(self) -> None:
        for line in self.proc.stderr:
            self.err.append(line)
            if line.startswith("buvc world: k="):
                self.stepped.set()

    def child(self, robot: int | None = None) -> int:
        """The pid of the world (``robot=None``) or of robot ``robot``'s agent."""
        for pid in _children(self.proc.pid):
            line = _cmdline(pid)
            is_agent = " agent " in line
            if (robot is None and not is_agent) or (is_agent and f"--id {robot} " in line):
                return pid
        raise AssertionError(f"no child for {robot!r}")

    def finish(self, timeout: float = 170) -> tuple[int, str]:
        try:  # stderr is read by the watcher, stdout (the summary) here at the end
            self.proc.wait(timeout)
        finally:
            if self.proc.poll() is None:
                self.proc.kill()
                self.proc.wait()
        self._watcher.join(10)
        return self.proc.returncode, self.proc.stdout.read()


def _pause(pid: int, seconds: float) -> None:
    os.kill(pid, signal.SIGSTOP)
    time.sleep(seconds)
    os.kill(pid, signal.SIGCONT)


@pytest.mark.dds
@pytest.mark.slow
def test_a_team_lost_to_a_paused_world_ends_with_status_3_and_says_so(tmp_path):
    run = Swarm(tmp_path)
    assert run.stepped.wait(90), "".join(run.err)
    _pause(run.child(), 8.0)
    status, out = run.finish()
    s = json.loads((tmp_path / "out" / "metrics.json").read_text())["summary"]
    assert status == 3, (status, out, s["events"])
    assert s["alive"] == [] and s["team_lost"] and not s["converged"]
    assert s["outcome"].startswith("team lost: no robot left"), s["outcome"]
    assert "stop.max_iterations" not in s["outcome"] and "nan" not in out


@pytest.mark.dds
@pytest.mark.slow
def test_an_agent_back_from_a_pause_is_readmitted(tmp_path):
    run = Swarm(tmp_path)
    assert run.stepped.wait(90), "".join(run.err)
    _pause(run.child(1), 12.0)
    status, out = run.finish()
    s = json.loads((tmp_path / "out" / "metrics.json").read_text())["summary"]
    events = " ".join(s["events"])
    assert "robot 1 removed" in events and "robot 1 readmitted" in events, events
    assert status == 0 and s["alive"] == [0, 1, 2, 3] and s["lost"] == [], s["outcome"]
    assert s["converged"] and s["min_pair_gap"] >= 0
    assert "nan" not in s["outcome"]


@pytest.mark.dds
def test_swarm_json_prints_its_summary_on_sigterm(tmp_path):
    from buvc.comms.dds import DdsTransport
    from buvc.comms.messages import Pose

    ns = f"term{os.getpid()}"
    run = Swarm(tmp_path, "--json", "--namespace", ns)
    with DdsTransport(run.domain, namespace=ns, topics=("pose",)) as watch:
        deadline, step = time.monotonic() + 120, -1
        while step < 3 and time.monotonic() < deadline:  # the world has taken steps
            if watch.wait(0.5):
                step = max([step, *(m.seq for m in watch.poll() if isinstance(m, Pose))])
    run.proc.send_signal(signal.SIGTERM)
    status, out = run.finish(60)
    assert status == 128 + signal.SIGTERM
    s = json.loads(out.strip().splitlines()[-1])
    assert s["stopped_early"] == "interrupted" and not s["converged"]
    assert "".join(run.err).strip() == "buvc: interrupted", run.err


def test_no_nan_in_the_outcome_of_a_run_that_removed_a_robot():
    sc = buvc.load("turtlebot-buvc", ["grid.resolution=0.05", "stop.max_iterations=60"])
    run = run_inmemory(sc, kills=[(1, 1.0)], seed=0)
    s = run.summary()
    assert "nan" not in s["outcome"], s["outcome"]
    assert s["alive"] == [0, 2, 3] and s["lost"] == []  # crashed by plan: not lost
