"""Child processes of the multi-process tests: this checkout's ``buvc`` commands and the
DDS echo peer, started the same way by every test that needs one."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

SRC = str(Path(__file__).resolve().parents[1] / "src")


def echo_command(domain: int | str, *options: str) -> list[str]:
    """``python -m buvc.cli._dds echo --domain DOMAIN OPTIONS...``: a DDS peer that sends
    back every robot state it reads and acknowledges a kill control."""
    return [sys.executable, "-m", "buvc.cli._dds", "echo", "--domain", str(domain), *options]


def start(argv: list[str], **env: str) -> subprocess.Popen:
    """Start ``argv`` with its stdout piped as text and this checkout's ``src`` on
    ``PYTHONPATH`` (so the child runs the code under test), plus the variables ``env``."""
    return subprocess.Popen(
        argv, stdout=subprocess.PIPE, text=True, env={**os.environ, "PYTHONPATH": SRC, **env}
    )


def start_agent(scenario: str, domain: int, namespace: str, *options: str, **env: str):
    """``buvc agent SCENARIO`` for robot 0 on ``domain`` and ``namespace``, quiet, with
    ``options`` (its JSON report is the last line of its stdout)."""
    argv = [sys.executable, "-m", "buvc", "agent", scenario, "--id", "0"]
    argv += ["--domain", str(domain), "--namespace", namespace, "--quiet", *options]
    return start(argv, **env)
