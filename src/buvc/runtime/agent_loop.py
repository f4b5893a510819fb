"""One agent process's loop over a transport (``buvc agent``): receive, validate, step, send.

:func:`serve` answers the world's pose for each step with a command (lock-step: the
world waits for every live agent). Everything received is first checked by
:mod:`buvc.runtime.validate`; a rejected message changes nothing and is counted by
reason (:class:`AgentReport`). Controls are obeyed only when valid (and, over DDS, only
from the run's own world: the transport checks the sender):

- ``stop``: hold position. The agent still answers every pose, with a command of zero
  velocity and its own position as target, and still broadcasts its state (a stopped
  robot stays a known obstacle); the world's actuator guard brakes it within the
  robot's acceleration limit;
- ``start``: move again (the next pose is answered with a computed command);
- ``kill``: exit.

An agent whose world is gone exits by itself (``"world_gone"``). Over DDS it asks the
middleware: once a writer of its poses (the world) has been matched, the agent exits when
no pose writer has been matched for ``world_grace`` seconds. A world that closes its
participant is unmatched at once; a killed or frozen one when its participant's lease
(:data:`buvc.comms.dds.WORLD_LEASE`) runs out. The lease is renewed by Cyclone's own
threads, so a world that is merely slow (a long step on a loaded machine) keeps it. The
fallbacks: ``world_timeout`` seconds (wall clock) without a pose once it has had one (a
transport without matched counts, a world that hangs, another pose writer left on the
domain), and ``idle_timeout`` seconds without any pose at all (an agent started before
its world). See ``docs/runtime.md``, "The world is gone".
"""

from __future__ import annotations

import heapq
import os
import time
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np

from buvc.config.scenario import Scenario

from ..comms.messages import Command, Control, Message, Pose, RobotState
from ..comms.transport import TransportError, poll_sourced
from .agent import AgentSettings, AgentState, agent_step, announce, timeout_of
from .validate import (
    Limits,
    Rejections,
    SeqState,
    StateGate,
    admit_state,
    check_control,
    check_pose,
    check_seq,
    check_state,
)


class FaultyLink:
    """Received neighbour states, with simulated loss and delay (for ``buvc swarm``).

    On DDS the delay is applied on the receiving side, in the world's clock: a state
    stamped ``t`` is released to the agent at the first step whose time is at least
    ``t + d``, ``d`` drawn uniformly from ``delay`` (seconds). A dropped state counts as
    *arrived* for :meth:`has_all`, so a simulated loss does not also cost a wait.

    Parameters
    ----------
    drop
        Probability that a received state is discarded.
    delay
        ``(lo, hi)`` delay range in seconds of world time.
    seed
        Seed of the loss and delay decisions.
    """

    def __init__(
        self, drop: float = 0.0, delay: tuple[float, float] = (0.0, 0.0), seed: int | None = None
    ) -> None:
        self._drop = float(drop)
        self._delay = (float(delay[0]), float(delay[1]))
        self._rng = np.random.default_rng(seed)
        self._heap: list[tuple[float, int, RobotState]] = []
        self._order = 0
        self._arrived: dict[int, int] = {}

    def receive(self, msg: RobotState) -> None:
        """Take one state from the network."""
        self._arrived[msg.id] = max(self._arrived.get(msg.id, -1), msg.seq)
        if self._drop > 0 and self._rng.random() < self._drop:
            return
        lo, hi = self._delay
        d = lo if lo == hi else float(self._rng.uniform(lo, hi))
        heapq.heappush(self._heap, (msg.stamp + d, self._order, msg))
        self._order += 1

    def has_all(self, ids: Iterable[int], seq: int) -> bool:
        """Whether a state of step ``seq`` or later has arrived from every robot in ``ids``."""
        return all(self._arrived.get(i, -1) >= seq for i in ids)

    def release(self, now: float) -> list[RobotState]:
        """The states due at world time ``now``."""
        out = []
        while self._heap and self._heap[0][0] <= now + 1e-9:
            out.append(heapq.heappop(self._heap)[2])
        return out


def expected_ids(
    state: AgentState, pose: Pose, scenario: Scenario, settings: AgentSettings, tiling=None
) -> list[int]:
    """Neighbours the agent expects to hear from this step (fresh and in range; with
    ``tiling``, no farther than its tiles are sure to reach after a step of both)."""
    rc = scenario.cells.communication_range
    rc = np.inf if rc is None else 1.5 * float(rc)
    if tiling is not None:
        step = scenario.controller.max_speed * scenario.controller.dt
        rc = min(rc, tiling.reach + tiling.hold - 2 * step)
    limit = min(timeout_of(settings, scenario), 3 * scenario.controller.dt)
    out = []
    for n in state.neighbours:
        s = n.state
        if (
            pose.stamp - s.stamp <= limit
            and np.hypot(s.position[0] - pose.position[0], s.position[1] - pose.position[1]) <= rc
        ):
            out.append(s.id)
    return out


@dataclass
class AgentReport:
    """What an agent process did (printed as JSON by ``buvc agent`` when it stops).

    Attributes
    ----------
    why
        ``"kill"``, ``"world_gone"``, ``"idle"``, ``"orphan"`` or ``"interrupted"``.
    steps
        Commands computed.
    held
        Poses answered with "hold still" because of a ``stop`` control.
    stale
        Steps computed before the state of every expected neighbour had arrived (the
        missing ones then count with their older states, grown by what they can have
        moved): a lossy link, or a machine too loaded for ``state_wait``.
    silent
        After the last step: the robots of the roster this agent had not heard from
        within its neighbour timeout (never, or not lately); they count as obstacles
        where last seen (:mod:`buvc.runtime.agent`). With tiles, only those last seen
        within the tiles' reach (the others are out of hearing, not silent).
    late
        With tiles: states of a robot within communication range that was not heard at
        the step before (a neighbour that entered range unheard; 0 when the tiles keep
        their promise and nothing is lost).
    rejected
        Messages dropped, by reason (:data:`buvc.runtime.validate.REASONS`).
    """

    why: str = ""
    steps: int = 0
    held: int = 0
    stale: int = 0
    silent: tuple[int, ...] = ()
    late: int = 0
    rejected: Rejections = field(default_factory=Rejections)

    def as_dict(self, robot_id: int) -> dict:
        return {
            "id": int(robot_id),
            "stopped": self.why,
            "steps": self.steps,
            "held": self.held,
            "stale": self.stale,
            "silent": list(self.silent),
            "late": self.late,
            "rejected": self.rejected.as_dict(),
        }


def serve(
    transport,
    scenario: Scenario,
    engine,
    state: AgentState,
    settings: AgentSettings | None = None,
    link: FaultyLink | None = None,
    state_wait: float = 0.2,
    idle_timeout: float = 120.0,
    parent_pid: int | None = None,
    *,
    limits: Limits | None = None,
    world_timeout: float = 30.0,
    world_grace: float = 1.5,
    report: AgentReport | None = None,
    batch: float | None = None,
    tiling=None,
) -> str:
    """Run one agent over a transport until told to stop; returns why it stopped.

    A repeated pose (the world re-sends when a command is late) gets the same command
    again. Before computing, the agent waits up to ``state_wait`` seconds (wall clock)
    for this step's state from each neighbour it expects; on its first step it listens
    that long in any case.

    Parameters
    ----------
    limits
        What a valid message is (default: :meth:`Limits.from_scenario`, no joiners).
    world_timeout
        Exit (``"world_gone"``) after this many seconds without a pose, once poses came
        (the fallback; see the module docstring).
    world_grace
        Exit (``"world_gone"``) once the transport has matched no pose writer for this
        many seconds, after it had one (:func:`pose_writers`, :func:`world_gone`).
    report
        Filled in with the counts (rejections by reason, steps, why it stopped).
    batch
        After a wake-up, let messages gather this long before taking them (seconds;
        default :func:`batch_window` of the roster). Each step brings a state from
        every neighbour, one by one; taking them together saves wake-ups.
    tiling
        The transport's :class:`~buvc.comms.tiles.Tiling` (``None``: it delivers every
        state): bounds whom the agent waits for, binds a robot to its participant (it
        writes from a new writer in each tile) and counts ``late`` states.

    Returns
    -------
    str
        ``"kill"`` (a valid ``Control("kill")`` for it or all), ``"world_gone"``,
        ``"idle"`` (no pose at all for ``idle_timeout`` s), or ``"orphan"`` (the
        parent process ``parent_pid`` died).
    """
    settings = AgentSettings() if settings is None else settings
    link = FaultyLink() if link is None else link
    limits = Limits.from_scenario(scenario) if limits is None else limits
    report = AgentReport() if report is None else report
    rejected = report.rejected
    me = state.id
    last_seq = -1
    answer: tuple[RobotState, Command] | None = None
    pending: Pose | None = None
    clock: float | None = None  # world time of the newest accepted pose
    gate = StateGate()  # neighbours' states: writers, serial numbers, physics
    world_seq = SeqState()  # our poses (times: this process's monotonic clock)
    # The world: the participant (writer GUID prefix) of the first accepted pose, and
    # that pose's stamp against this process's clock (the bound on later stamps).
    world: str | None = None
    bound: tuple[float, float] | None = None
    starts = {i: (x, y) for i, x, y, *_ in state.roster}
    dt = float(scenario.controller.dt)
    started = heard = time.monotonic()
    stopped = False  # a valid Control("stop") and no "start" since
    watch = WorldWatch()  # the world's presence in DDS

    # A failing middleware call is counted (dds_error) and the loop goes on: a lost
    # command or state is what the world and the neighbours already tolerate.
    def send(msg: Message) -> None:
        try:
            transport.publish(msg)
        except TransportError:
            rejected.add("dds_error")

    gather = batch_window(len(state.roster)) if batch is None else float(batch)

    def wait(timeout: float) -> None:
        try:
            if transport.wait(timeout) and gather > 0:
                time.sleep(gather)
        except TransportError:
            rejected.add("dds_error")
            time.sleep(max(min(timeout, 0.1), 0.0))

    def from_world(source: str | None) -> bool:
        return source is None or (world is not None and source[:24] == world)

    def drain() -> str | None:
        nonlocal pending, gate, world_seq, stopped, world, bound
        for msg, source in poll_sourced(transport):
            if isinstance(msg, Control):
                reason = check_control(msg, limits)
                if reason is None and world is not None and not from_world(source):
                    reason = "wrong_writer"  # not the world this agent bound to
                if reason is None and world is None and source is not None:
                    world = source[:24]  # a control before any pose binds the world too
                rejected.add(reason)
                if reason is None and msg.applies_to(me):
                    if msg.kind == "kill":
                        return "kill"
                    stopped = msg.kind == "stop"
            elif isinstance(msg, Pose):
                if msg.id != me:
                    continue  # another robot's pose on a shared topic: not for us
                reason = check_pose(msg, limits, None, step_dt=dt)
                if reason is None and world is not None and not from_world(source):
                    reason = "wrong_writer"
                wall = time.monotonic()
                if reason is None and clock is not None and msg.stamp < clock - limits.stamp_window:
                    reason = "stamp"  # older than the window behind the newest pose
                if reason is None and bound is not None:
                    # Ahead: measured from the first pose, never from the last, so that a
                    # stream of small steps ahead adds up to nothing; a world that ran on
                    # while this agent was paused is within it.
                    lead = limits.future + limits.clock_rate * (wall - bound[1])
                    if msg.stamp > bound[0] + lead:
                        reason = "stamp"
                if reason is None and msg.seq != last_seq:  # a re-sent pose is fine
                    reason, world_seq = check_seq(world_seq, me, msg.seq, wall, limits)
                rejected.add(reason)
                if reason is None and world is None and source is not None:
                    world, bound = source[:24], (msg.stamp, wall)
                if reason is None and (pending is None or _newer(msg.seq, pending.seq)):
                    pending = msg
            elif isinstance(msg, RobotState) and msg.id == me:
                rejected.add("wrong_writer")  # another writer speaking for this robot
            elif isinstance(msg, RobotState):
                now = msg.stamp if clock is None else clock  # no clock before a pose
                reason = check_state(msg, limits, now, step_dt=dt)
                if reason is None:
                    # Tiles: one writer per tile, one participant per robot.
                    src = source[:24] if tiling is not None and source else source
                    reason, gate = admit_state(
                        gate, msg, src, limits, now, own=me, start=starts.get(msg.id)
                    )
                rejected.add(reason)
                if reason is None:
                    if tiling is not None:
                        note_late(msg)
                    link.receive(msg)
        return None

    stepped_at: float | None = None  # world time of the last step computed
    heard_seq: dict[int, int] = {}  # tiles: the newest step heard from each robot
    rc = scenario.cells.communication_range
    rc = np.inf if rc is None else float(rc)

    def note_late(msg: RobotState) -> None:
        # A robot within range, not heard at the step before (step 0 is everyone's first).
        last = heard_seq.get(msg.id)
        heard_seq[msg.id] = msg.seq if last is None or _newer(msg.seq, last) else last
        if state.previous is None or msg.seq == 0 or (last is not None and msg.seq - last <= 1):
            return
        here = state.previous
        if np.hypot(msg.position[0] - here[0], msg.position[1] - here[1]) <= rc:
            report.late += 1

    def stop(why: str) -> str:
        if stepped_at is not None:  # who had gone silent by the last step
            report.silent = silent_ids(state, stepped_at, timeout_of(settings, scenario))
            if tiling is not None and state.previous is not None:
                report.silent = out_of_reach(state, report.silent, tiling.reach)
        report.why = why
        return why

    while True:
        if parent_pid is not None and os.getppid() != parent_pid:
            return stop("orphan")
        now = time.monotonic()
        gone, watch = world_gone(watch, pose_writers(transport), now, world_grace)
        if gone or (clock is not None and now - heard > world_timeout):
            return stop("world_gone")
        if clock is None and time.monotonic() - started > idle_timeout:
            return stop("idle")
        wait(0.1)
        if (why := drain()) is not None:
            return stop(why)
        if pending is None:
            continue
        pose, pending = pending, None
        heard = time.monotonic()
        clock = pose.stamp
        if pose.seq == last_seq and answer is not None:
            for msg in answer:
                send(msg)
            continue
        mine = announce(state, pose)
        send(mine)
        expected = expected_ids(state, pose, scenario, settings, tiling)
        deadline = time.monotonic() + state_wait
        complete = link.has_all(expected, pose.seq)
        while (state.steps == 0 or not complete) and (left := deadline - time.monotonic()) > 0:
            wait(left)
            if (why := drain()) is not None:
                return stop(why)
            complete = link.has_all(expected, pose.seq)
        if state.steps and not complete:
            report.stale += 1
        states = link.release(pose.stamp)
        state, command, mine = agent_step(
            state, pose, states, pose.stamp, scenario, engine, settings, gate.doubtful
        )
        if stopped:  # the neighbour table is kept up to date; the robot holds still
            command = Command(me, pose.position, (0.0, 0.0), stamp=pose.stamp, seq=pose.seq)
            report.held += 1
        send(command)
        report.steps += 1
        stepped_at = pose.stamp
        answer, last_seq = (mine, command), pose.seq


def silent_ids(state: AgentState, now: float, timeout: float) -> tuple[int, ...]:
    """Robots of ``state``'s roster not heard from within ``timeout`` s before ``now``."""
    fresh = {n.state.id for n in state.neighbours if now - n.state.stamp <= timeout}
    return tuple(i for i, *_ in state.roster if i != state.id and i not in fresh)


def out_of_reach(state: AgentState, ids: tuple[int, ...], reach: float) -> tuple[int, ...]:
    """Those of ``ids`` last known (or, never heard, starting) within ``reach`` of the
    agent's last position."""
    here = state.previous
    last = {n.state.id: n.state.position for n in state.neighbours}
    last.update({i: (x, y) for i, x, y, *_ in state.roster if i not in last})
    return tuple(i for i in ids if here is None or np.hypot(*np.subtract(last[i], here)) <= reach)


def batch_window(team: int) -> float:
    """How long an agent lets messages gather after a wake-up: 0.1 ms per robot of the
    team, at most 10 ms (:func:`serve`'s ``batch``).

    A step's states (and, on the shared pose topic, the other robots' poses) arrive
    one by one: profiled with 100 agents on two cores, one agent woke 163 times a step
    without gathering. Waiting a little costs the team only that little per step.
    Measured over 60 steps of 100 agents on two cores: a step took 1.88 s with the
    window and 2.96 s without, and the agents used 372 s of CPU against 497 s
    (start-up included).

    >>> batch_window(4), batch_window(100), batch_window(1000)
    (0.0004, 0.01, 0.01)
    """
    return min(1e-4 * max(int(team), 0), 0.01)


def pose_writers(transport) -> int | None:
    """How many remote writers of poses ``transport`` has matched (``None``: unknown, a
    transport without matched counts or a failed status call).

    >>> from buvc.comms.bus import InMemoryBus
    >>> pose_writers(InMemoryBus().endpoint("agent-0")) is None
    True
    """
    matched = getattr(transport, "matched", None)
    if matched is None:
        return None
    try:
        return int(matched("pose")[1])
    except (ValueError, RuntimeError):  # TransportError, TransportClosedError
        return None


@dataclass(frozen=True)
class WorldWatch:
    """What an agent knows of its world's presence (see :func:`world_gone`).

    Attributes
    ----------
    armed
        A writer of its poses has been matched once.
    since
        Since when (monotonic seconds) none has been, or ``None``.
    """

    armed: bool = False
    since: float | None = None


def world_gone(
    watch: WorldWatch, writers: int | None, now: float, grace: float
) -> tuple[bool, WorldWatch]:
    """Whether the world is gone, from the count of matched pose writers at time ``now``.

    Gone: a writer was matched once, and none has been for ``grace`` seconds since (a
    lease that ran out while a process was starved is matched again at the world's next
    sign of life, within that). An unknown count (``None``) changes nothing.

    >>> w, out = WorldWatch(), []
    >>> for writers, now in [(0, 0.0), (1, 1.0), (0, 2.0), (0, 3.4), (0, 3.6), (None, 9.0)]:
    ...     gone, w = world_gone(w, writers, now, grace=1.5)
    ...     out.append(gone)
    >>> out
    [False, False, False, False, True, True]
    """
    if writers:
        watch = WorldWatch(armed=True)
    elif writers == 0 and watch.armed and watch.since is None:
        watch = WorldWatch(armed=True, since=now)
    return watch.since is not None and now - watch.since >= grace, watch


def _newer(a: int, b: int) -> bool:
    """Whether sequence number ``a`` is after ``b`` (modulo 2³²)."""
    return 0 < (a - b) % 2**32 < 2**31
