"""Child processes of a run: wait for all of them, or stop all of them cleanly.

Used by :func:`buvc.runtime.swarm.run_swarm` for the world and the agent processes.
"""

from __future__ import annotations

import subprocess
import time
from collections.abc import Sequence


def stop_processes(procs: Sequence[subprocess.Popen], grace: float = 3.0) -> None:
    """Terminate every process still running, wait ``grace`` s, kill the rest, and reap all."""
    for p in procs:
        if p.poll() is None:
            try:
                p.terminate()
            except ProcessLookupError:
                pass
    deadline = time.monotonic() + grace
    for p in procs:
        try:
            p.wait(max(deadline - time.monotonic(), 0.01))
        except subprocess.TimeoutExpired:
            p.kill()
    for p in procs:
        try:
            p.wait(5.0)
        except subprocess.TimeoutExpired:  # pragma: no cover - a process ignoring SIGKILL
            pass
        for pipe in (p.stdout, p.stderr):
            if pipe is not None:
                pipe.close()


def wait_all(procs: Sequence[subprocess.Popen], timeout: float) -> bool:
    """Wait up to ``timeout`` s for every process to exit; ``True`` if they all did."""
    deadline = time.monotonic() + timeout
    for p in procs:
        try:
            p.wait(max(deadline - time.monotonic(), 0.01))
        except subprocess.TimeoutExpired:
            return False
    return True
