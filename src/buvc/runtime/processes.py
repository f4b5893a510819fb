"""Child processes of a run: wait for all of them, stop all of them cleanly, start them
without losing one to a signal, and read their output as it comes.

Used by :func:`buvc.runtime.swarm.run_swarm` for the world and the agent processes.
"""

from __future__ import annotations

import contextlib
import signal
import subprocess
import sys
import threading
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


@contextlib.contextmanager
def signals_deferred():
    """SIGINT and SIGTERM held back (then raised as they would have been) for the
    duration: an interrupt between a child's fork and its record would leave it running.
    A child does not inherit the Python-level handlers (exec resets them)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    got: list[int] = []
    old = {s: signal.signal(s, lambda signum, frame: got.append(signum)) for s in _STOPS}
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)
        for signum in got[:1]:
            handler = old[signum]
            if callable(handler):
                handler(signum, None)
            else:
                raise KeyboardInterrupt


_STOPS = (signal.SIGINT, signal.SIGTERM)


def relay(pipe, quiet: threading.Event) -> None:
    """Copy a child's stderr to ours, line by line, until ``quiet`` is set."""
    try:
        for line in pipe:
            if not quiet.is_set():
                sys.stderr.write(line)
                sys.stderr.flush()
    except (OSError, ValueError):  # the pipe was closed under us
        pass


class Collector:
    """A child's stdout gathered by a thread (so its stderr can be relayed apart)."""

    def __init__(self, pipe) -> None:
        self._parts: list[str] = []
        self._thread = threading.Thread(target=self._read, args=(pipe,), daemon=True)
        self._thread.start()

    def _read(self, pipe) -> None:
        try:
            for line in pipe:
                self._parts.append(line)
        except (OSError, ValueError):
            pass

    def wait(self, proc: subprocess.Popen, timeout: float) -> str:
        """Everything ``proc`` printed, once it has exited (``TimeoutExpired`` after
        ``timeout`` s)."""
        proc.wait(timeout)
        self._thread.join(5.0)
        return "".join(self._parts)
