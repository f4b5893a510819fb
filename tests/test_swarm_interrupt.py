"""Ctrl-C in ``buvc swarm`` during its first seconds (issue 25): at every moment of the
start-up, one line ``buvc: interrupted`` in all, no traceback from any process, exit
130, and no process of the run left behind.

The moments are counted from the start of the first child (the world): its children
then import numpy and Cyclone DDS, discover each other and take the first steps. (A
Ctrl-C while the Python interpreter itself is still importing numpy, before any buvc
code runs, is Python's own KeyboardInterrupt.)"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from processes import SRC


def _running(word: str, but: int = 0) -> list[str]:
    """Command lines of the processes on this machine that mention ``word`` (but this
    one and process ``but``)."""
    out = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit() or int(proc.name) in (os.getpid(), but):
            continue
        try:
            line = (proc / "cmdline").read_bytes().replace(b"\0", b" ").decode()
            state = (proc / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except (OSError, IndexError):
            continue
        if word in line and state != "Z":
            out.append(line)
    return out


@pytest.mark.dds
@pytest.mark.parametrize("after", [0.0, 0.5, 1.5, 3.0, 6.0])
def test_an_early_ctrl_c_is_one_line_and_leaves_nothing_running(after):
    from buvc.comms.dds import pid_domain_id

    ns = f"intr{os.getpid()}x{int(after * 10)}"
    swarm = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "buvc",
            "swarm",
            "turtlebot-buvc",
            "--local",
            "--domain",
            str(pid_domain_id(os.getpid() + int(after * 10))),
            "--namespace",
            ns,
            "--quiet",
            # never converged, so still running at the latest moment on a fast machine
            "--set",
            "stop.tolerance=1e-9",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": SRC},
    )
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and not any(
        " buvc world " in line for line in _running(ns, but=swarm.pid)
    ):
        time.sleep(0.02)  # the world's command line names the namespace
    time.sleep(after)
    swarm.send_signal(signal.SIGINT)  # what a terminal's Ctrl-C sends it
    try:
        out, err = swarm.communicate(timeout=60)
    finally:
        if swarm.poll() is None:
            swarm.kill()
    assert "Traceback" not in out + err, err
    assert err == "buvc: interrupted\n", err
    assert swarm.returncode == 130
    assert _running(ns) == []


@pytest.mark.dds
@pytest.mark.parametrize("command", ["agent", "world"])
@pytest.mark.parametrize("after", [0.6, 1.2, 2.0, 3.5])
def test_a_child_stopped_while_it_starts_has_no_traceback(command, after):
    """What ``buvc swarm`` does to its children when interrupted: SIGTERM, at any
    moment of their start (importing numpy, cyclonedds, opening the participant)."""
    from buvc.comms.dds import pid_domain_id

    argv = [sys.executable, "-m", "buvc", command, "turtlebot-buvc", "--domain"]
    argv += [str(pid_domain_id(os.getpid() + 3)), "--namespace", f"child{os.getpid()}"]
    argv += ["--id", "0", "--quiet"] if command == "agent" else ["--quiet"]
    child = subprocess.Popen(
        argv,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": SRC},
    )
    time.sleep(after)
    child.send_signal(signal.SIGTERM)
    try:
        _, err = child.communicate(timeout=30)
    finally:
        if child.poll() is None:
            child.kill()
    if "Traceback" in err:
        Path(f"/tmp/child_tb_{command}_{after}.txt").write_text(err)
    assert "Traceback" not in err and "Error" not in err, err
    assert err in ("", "buvc: interrupted\n"), err
