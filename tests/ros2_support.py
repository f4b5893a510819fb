"""What the ROS 2 end-to-end tests share: a two-robot room, simulated TurtleBot3
processes, and safety judged by the robots' own true trajectories."""

from __future__ import annotations

import itertools
import json
import signal
import subprocess
import sys
from collections.abc import Iterable, Sequence
from pathlib import Path

import numpy as np

BUVC = [sys.executable, "-m", "buvc"]

# Two Burgers in a 4 m room, 0.7 m apart (the agent and AMCL tests).
TWO = """\
name: two-room
domain: {rectangle: [0, 0, 4, 4]}
density: {constant: 1.0}
robots:
  defaults: {radius: 0.15, uncertainty: 0.5}
  positions: [[0.5, 0.5], [0.5, 1.2]]
cells: {kind: buvc}
grid: {resolution: 0.04}
controller: {type: unicycle, k: 1.0, dt: 0.1, max_speed: 0.22, max_turn_rate: 2.84}
stop: {tolerance: 0.001, max_iterations: 5000}
"""
TWO_STARTS = ((0.5, 0.5, 0.0), (0.5, 1.2, 0.0))


def two_room(tmp_path: Path) -> Path:
    """The scenario file of :data:`TWO` in ``tmp_path``."""
    path = tmp_path / "two.yaml"
    path.write_text(TWO)
    return path


def turtlebot(
    ns: str,
    domain: int,
    tmp_path: Path,
    *extra: str,
    python: Sequence[str] = BUVC,
    env: dict | None = None,
) -> subprocess.Popen:
    """A ``buvc turtlebot`` process on loopback writing its truth to ``tmp_path/NS.json``
    (``extra``: its start, ``--pose X,Y,YAW`` or ``--scenario S --id I``, and more)."""
    return subprocess.Popen(
        [
            *python,
            "turtlebot",
            "--namespace",
            ns,
            "--local",
            "--domain",
            str(domain),
            "--truth",
            str(tmp_path / f"{ns}.json"),
            *extra,
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )


def finish(processes: Iterable[subprocess.Popen], timeout: float = 20) -> list[tuple[str, str]]:
    """SIGTERM every process still running, then collect each one's output."""
    processes = list(processes)
    for p in processes:
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
    return [p.communicate(timeout=timeout) for p in processes]


def truths(tmp_path: Path, names: Iterable[str]) -> list[dict]:
    """The ``--truth`` summaries the simulated robots wrote on exit."""
    return [json.loads((tmp_path / f"{ns}.json").read_text()) for ns in names]


def true_safety(trajectories: Sequence[np.ndarray], radius: float, env=None):
    """Smallest pair gap and wall clearance (``None`` without ``env``) over the common
    time span of ``[[t, x, y, heading], ...]`` trajectories, and that span (s)."""
    start = max(t[0, 0] for t in trajectories)
    end = min(t[-1, 0] for t in trajectories)
    grid = np.arange(start, end, 1 / 60)
    pts = np.stack(
        [
            np.column_stack([np.interp(grid, t[:, 0], t[:, 1]), np.interp(grid, t[:, 0], t[:, 2])])
            for t in trajectories
        ]
    )
    gap = min(
        float(np.hypot(*(pts[i] - pts[j]).T).min()) - 2 * radius
        for i, j in itertools.combinations(range(len(pts)), 2)
    )
    clear = None if env is None else float(env.clearance(pts.reshape(-1, 2)).min()) - radius
    return gap, clear, end - start


class SimulatedBot:
    """A simulated TurtleBot3 (:func:`buvc.ros2.turtlebot.serve`, the code behind
    ``buvc turtlebot``) on a thread of the test process: no process start-up."""

    def __init__(self, ns: str, pose: tuple[float, float, float], domain: int, **options):
        import threading

        from buvc.ros2.turtlebot import serve

        self._stop = threading.Event()
        ready = threading.Event()  # set at the first loop: its topics exist
        self.summary: dict = {}
        self._error: BaseException | None = None

        def should_stop() -> bool:
            ready.set()
            return self._stop.is_set()

        def run() -> None:
            try:
                self.summary = serve(
                    ns, pose, domain_id=domain, config="local", should_stop=should_stop, **options
                )
            except BaseException as e:  # noqa: BLE001 - raised again by stop()
                self._error = e
            finally:
                ready.set()

        self._thread = threading.Thread(target=run, name=f"turtlebot-{ns}", daemon=True)
        self._thread.start()
        # One robot at a time: Cyclone's Python binding can fail ("Non specific error")
        # when two threads of a process create the same topic at once.
        ready.wait(20)

    def stop(self, timeout: float = 20) -> dict:
        """Stop it (as SIGTERM does the process) and return its summary."""
        self._stop.set()
        self._thread.join(timeout)
        assert not self._thread.is_alive(), "the simulated robot did not stop"
        if self._error is not None:
            raise self._error
        return self.summary
