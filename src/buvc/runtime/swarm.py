"""Process orchestration for ``buvc swarm``: one world process and one agent process per
robot, over Cyclone DDS, and a clean stop of every process it started (the world process's
lock-step loop is :func:`buvc.runtime.world_loop.serve_world`). The command lines are parsed in
:mod:`buvc.cli` (``swarm``, ``agent``, and :mod:`buvc.cli._world` for the world process).

The children are ordinary commands, so the same run can be spread over machines by
hand (``python -m buvc.cli._world`` on the operator's laptop, ``buvc agent --id I``
on each robot)::

    python -m buvc.cli._world SCENARIO --domain D --config C --namespace NS ...
    python -m buvc agent --id I SCENARIO --domain D --config C --namespace NS ...

Each child runs in its own session (so a Ctrl-C on the terminal reaches only
``buvc swarm``, which then stops the children in order) and with ``--orphan-exit`` (so
it exits by itself if ``buvc swarm`` is killed outright).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
from collections.abc import Sequence
from dataclasses import dataclass, field

from ..errors import BuvcError
from .processes import stop_processes, wait_all


def step_of(t: float, dt: float) -> int:
    """The control step at time ``t`` (seconds)."""
    return int(round(float(t) / dt))


@dataclass(frozen=True)
class Timing:
    """The wall-clock limits of a run over DDS, for a team of a given size.

    All the agents may share one machine (``buvc swarm --local``): a step then costs
    the CPU time of every agent, so the limits grow with the team. With 100 agents on
    two cores a step takes about a second and the start (100 Python processes importing
    numpy and Cyclone DDS) about a minute.

    Attributes
    ----------
    cmd_timeout
        How long the world waits for a step's commands: ``2 + 0.05 n`` s.
    startup_timeout
        How long the world waits to discover every agent: ``60 + 2 n`` s.
    missing_limit
        Steps without a command after which the world removes a robot: ``5 + n // 10``
        (a loaded machine can delay a live agent's first answers by seconds).
    world_timeout
        The agents' fallback: how long an agent waits for its next pose before it
        decides that its world is gone even though DDS still matches a pose writer:
        ``2 cmd_timeout + 30`` s. The agents notice a world that exits or dies from
        DDS itself within a few seconds (``--world-grace``, the world's lease), whatever
        the team; a pose timeout is no such signal, since with 100 agents on two cores
        a step took more than ``cmd_timeout + 4`` s (measured: every agent left after
        step 0 as "world gone" with a shorter one).
    resend
        How often the world re-sends the poses of robots that have not answered:
        ``max(0.2, 0.02 n)`` s. The pose topic is shared, so every agent takes every
        re-sent pose; re-sending 100 poses every 0.2 s to 100 agents (50,000 samples a
        second) starved the agents of the CPU they needed to answer (measured: after
        step 0 no agent answered again).
    state_wait
        How long an agent waits each step for its neighbours' states of that step:
        ``max(0.2, 0.02 n)`` s. Each state reaches ``n - 1`` agents that all share the
        machine; an agent that computes before the states are in uses the older ones,
        grown by what the neighbours can have moved. That is safe but not what the
        centralized run computes. Measured with 100 agents on two cores over 60 steps:
        with 0.2 s, 5142 of the 6000 agent steps were computed stale; with 2 s, 31, and
        a step still took about 1.7 s (an agent stops waiting as soon as the states are
        in).

    Examples
    --------
    >>> t = Timing.for_team(4)
    >>> t.cmd_timeout, t.startup_timeout, t.missing_limit, t.world_timeout, t.resend
    (2.2, 68.0, 5, 34.4, 0.2)
    >>> t.state_wait, Timing.for_team(100).state_wait
    (0.2, 2.0)
    """

    cmd_timeout: float
    startup_timeout: float
    missing_limit: int
    world_timeout: float
    resend: float
    state_wait: float

    @classmethod
    def for_team(cls, agents: int) -> Timing:
        n = max(int(agents), 1)
        cmd = round(2.0 + 0.05 * n, 3)
        return cls(
            cmd,
            60.0 + 2.0 * n,
            5 + n // 10,
            round(2.0 * cmd + 30.0, 3),
            round(max(0.2, 0.02 * n), 3),
            round(max(0.2, 0.02 * n), 3),
        )


class SwarmError(BuvcError):
    """A swarm run failed (a child exited with an error, or the run timed out)."""


class _Terminated(KeyboardInterrupt):
    """Raised in ``buvc swarm`` when it receives SIGTERM."""


@dataclass(frozen=True)
class SwarmPlan:
    """What to start.

    Parameters
    ----------
    scenario
        A scenario file or built-in name (as the children will load it).
    robots
        Size of the scenario's team (agents ``0..robots-1``).
    overrides
        ``--set KEY=VALUE`` overrides for every child.
    kills, joins
        ``(i, t)`` and ``((x, y), t)`` events (seconds of world time). Joiners are robots
        ``robots, robots + 1, ...``; their agents start with the others and wait.
    domain, config, namespace
        DDS domain id, Cyclone configuration (``"local"``, ``"robots"``, a path, or
        ``None`` for Cyclone's defaults) and topic namespace.
    drop, delay
        Simulated loss probability and ``(lo, hi)`` delay (seconds of world time) of the
        agent-to-agent states, applied by each receiving agent.
    noise, seed
        World positioning noise ``R_u`` and the seed of every random decision.
    out, quiet
        Folder for ``metrics.json`` and ``summary.md``; no progress lines.
    join_lead
        Steps a joiner is announced before it enters (see :class:`~.world.World`).
    secure
        A keystore (``buvc keys``): every process uses DDS Security with its enclave.
    session
        A random token given to the children (in the environment, ``BUVC_SESSION``):
        agents obey only controls from a writer carrying it, i.e. from this run's world.
    """

    scenario: str
    robots: int
    overrides: tuple[str, ...] = ()
    kills: tuple[tuple[int, float], ...] = ()
    joins: tuple[tuple[tuple[float, float], float], ...] = ()
    domain: int = 0
    config: str | None = "local"
    namespace: str = "buvc"
    drop: float = 0.0
    delay: tuple[float, float] = (0.0, 0.0)
    noise: float = 0.0
    seed: int = 0
    out: str | None = None
    quiet: bool = False
    join_lead: int = 0
    secure: str | None = None
    session: str | None = None
    record: str | None = None
    foxglove: str | None = None  # HOST:PORT of the world's live view
    python: str = field(default=sys.executable)

    @property
    def agents(self) -> int:
        """Agent processes: the team plus the joiners."""
        return self.robots + len(self.joins)

    @property
    def timing(self) -> Timing:
        """The wall-clock limits for this many agents (:meth:`Timing.for_team`)."""
        return Timing.for_team(self.agents)

    def _common(self) -> list[str]:
        argv = [
            self.scenario,
            "--domain",
            str(self.domain),
            "--namespace",
            self.namespace,
            "--config",
            "" if self.config is None else str(self.config),
        ]
        if self.secure:
            argv += ["--secure", str(self.secure)]
        for o in self.overrides:
            argv += ["--set", o]
        return argv

    def world_argv(self) -> list[str]:
        """The world's command line."""
        argv = [
            self.python,
            "-m",
            "buvc.cli._world",
            *self._common(),
            "--agents",
            str(self.agents),
            "--seed",
            str(self.seed),
            "--noise",
            repr(self.noise),
            "--orphan-exit",
            "--cmd-timeout",
            repr(self.timing.cmd_timeout),
            "--startup-timeout",
            repr(self.timing.startup_timeout),
            "--missing-limit",
            str(self.timing.missing_limit),
            "--resend",
            repr(self.timing.resend),
        ]
        for i, t in self.kills:
            argv += ["--kill", f"{i}@{t!r}"]
        for (x, y), t in self.joins:
            argv += ["--join", f"{x!r},{y!r}@{t!r}"]
        if self.joins:
            argv += ["--join-lead", str(self.join_lead)]
        if self.out:
            argv += ["--out", str(self.out)]
        if self.record:
            argv += ["--record", str(self.record)]
        if self.foxglove:
            argv += ["--foxglove", self.foxglove]
        if self.quiet:
            argv.append("--quiet")
        return argv

    def agent_argv(self, robot_id: int) -> list[str]:
        """Robot ``robot_id``'s agent command line."""
        lo, hi = self.delay
        return [
            self.python,
            "-m",
            "buvc",
            "agent",
            "--id",
            str(robot_id),
            *self._common(),
            "--drop",
            repr(self.drop),
            "--delay",
            f"{lo!r}:{hi!r}",
            "--seed",
            str(self.seed * 1000 + robot_id),
            "--noise",
            repr(self.noise),
            "--roster",
            str(self.agents),
            "--idle-timeout",
            "600",
            "--orphan-exit",
            "--world-timeout",
            repr(self.timing.world_timeout),
            "--state-wait",
            repr(self.timing.state_wait),
            "--quiet",
        ]

    def env(self) -> dict[str, str]:
        """The children's environment (with the session token)."""
        env = dict(os.environ)
        if self.session:
            env["BUVC_SESSION"] = self.session
        return env


def run_swarm(
    plan: SwarmPlan, timeout: float = 600.0, started: list[subprocess.Popen] | None = None
) -> dict:
    """Start the world and the agents, wait for the world's summary, stop everything.

    Parameters
    ----------
    plan
        What to start.
    timeout
        Wall-clock limit of the whole run, in seconds.
    started
        If given, every process started is appended to it (for tests).

    Returns
    -------
    dict
        The world's summary (the ``buvc run --json`` keys plus ``alive``, ``events``),
        with the agents' reports: ``agents_rejected`` (their rejections by reason,
        summed) and ``agents`` (``stopped``: how many stopped for each reason;
        ``stale``: steps computed before every neighbour's state was in, summed;
        ``silent``: per agent that had any, the robots it had not heard from lately
        at its last step).

    Raises
    ------
    SwarmError
        If the world fails or the run exceeds ``timeout``.
    KeyboardInterrupt
        On Ctrl-C or SIGTERM, after every child has been stopped.
    """
    procs: list[subprocess.Popen] = [] if started is None else started
    restore = _on_sigterm()
    try:
        env = plan.env()
        world = subprocess.Popen(
            plan.world_argv(), stdout=subprocess.PIPE, text=True, start_new_session=True, env=env
        )
        procs.append(world)
        agents = []
        for i in range(plan.agents):
            agents.append(
                subprocess.Popen(
                    plan.agent_argv(i),
                    stdout=subprocess.PIPE,
                    text=True,
                    start_new_session=True,
                    env=env,
                )
            )
            procs.append(agents[-1])
        try:
            out, _ = world.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            # Interrupted, the world still writes the run so far (metrics.json) and its
            # summary before it exits.
            world.send_signal(signal.SIGINT)
            try:
                out, _ = world.communicate(timeout=30.0)
            except subprocess.TimeoutExpired:
                out = ""
            kept = f"; the run so far is in {plan.out}" if plan.out and _summary(out) else ""
            raise SwarmError(f"swarm: the run did not finish within {timeout:g} s{kept}") from None
        if world.returncode != 0:
            raise SwarmError(f"swarm: the world process exited with status {world.returncode}")
        summary = _summary(out)
        if summary is None:
            raise SwarmError("swarm: the world process printed no summary")
        wait_all(agents, 5.0 + 0.1 * len(agents))  # they were sent Control("kill") at the end
        summary["agents_rejected"], summary["agents"] = _agent_reports(agents)
        if plan.out:
            _add_to_metrics(plan.out, {k: summary[k] for k in ("agents_rejected", "agents")})
        return summary
    finally:
        stop_processes(procs)
        restore()


def _summary(out: str) -> dict | None:
    """The world's summary: its last JSON line on stdout (``None`` if there is none)."""
    for line in reversed(out.splitlines()):
        if line.startswith("{"):
            try:
                return json.loads(line)
            except ValueError:
                return None
    return None


def _agent_reports(agents: Sequence[subprocess.Popen]) -> tuple[dict[str, int], dict]:
    """The agents' rejected messages by reason (summed), and how they did: why they
    stopped (counts by reason, ``"no_report"`` for one that printed none) and their
    stale steps, summed (from each agent's last JSON line)."""
    total: dict[str, int] = {}
    stopped: dict[str, int] = {}
    stale = 0
    silent: dict[str, list[int]] = {}
    for p in agents:
        report: dict = {}
        if p.poll() is not None and p.stdout is not None:
            try:
                lines = [ln for ln in p.stdout.read().splitlines() if ln.startswith("{")]
                report = json.loads(lines[-1]) if lines else {}
            except (OSError, ValueError):
                report = {}
        if not isinstance(report, dict):
            report = {}
        why = str(report.get("stopped") or "no_report")
        stopped[why] = stopped.get(why, 0) + 1
        stale += int(report.get("stale", 0) or 0)
        if report.get("silent"):
            silent[str(report.get("id"))] = [int(i) for i in report["silent"]]
        for k, v in (report.get("rejected") or {}).items():
            total[k] = total.get(k, 0) + int(v)
    how = {"stopped": dict(sorted(stopped.items())), "stale": stale, "silent": silent}
    return dict(sorted(total.items())), how


def _add_to_metrics(out: str, extra: dict) -> None:
    """Add the agents' figures to ``metrics.json``'s summary (written by the world)."""
    path = os.path.join(out, "metrics.json")
    try:
        with open(path, encoding="utf-8") as f:
            metrics = json.load(f)
    except (OSError, ValueError):
        return
    metrics.setdefault("summary", {}).update(extra)
    from ..outputs import write_text

    write_text(path, json.dumps(metrics))


def _on_sigterm():
    """Turn SIGTERM into an exception (so ``finally`` clauses run); returns the undo."""
    if threading.current_thread() is not threading.main_thread():
        return lambda: None

    def handler(signum, frame):
        raise _Terminated()

    previous = signal.signal(signal.SIGTERM, handler)
    return lambda: signal.signal(signal.SIGTERM, previous)
