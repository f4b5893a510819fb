"""Checks of every received message before it touches an agent's or the world's state.

A message from the network is untrusted: a foreign or faulty participant can send NaN,
infinity, a position off the map, a robot that does not exist, a radius of 10⁶ or a
sequence number that makes the real sender look old. Each ``check_*`` function here is
pure: it returns ``None`` for an acceptable message or the *reason* (a short string,
one of :data:`REASONS`) it must be dropped. A rejected message changes nothing; the
caller counts it by reason (:class:`Rejections`), and the counts end up in the JSON
summary and ``metrics.json`` (``rejected``).

What is checked (:class:`Limits` holds the numbers, built from the scenario by
:meth:`Limits.from_scenario`):

- every number is finite;
- positions and targets lie inside the region's bounding box grown by ``margin``;
- velocities are within the robots' speed limit (``speed_slack`` times
  ``controller.max_speed``);
- a known robot's radius and λ are exactly the scenario's; a joiner's are within
  ``joiner_radius`` / ``joiner_uncertainty`` (default: the team's range);
- ids are in the roster (the scenario's team plus the announced joiners);
- stamps are within ``stamp_window`` seconds of the receiver's clock (``now``), and at
  most ``future`` seconds ahead of it;
- sequence numbers (:func:`check_seq`, the rule below).

**Sequence rule.** Let ``L`` be the newest accepted ``seq`` of a sender and ``s`` a new
one, ``d = (s - L) mod 2³²``. ``s`` is accepted if ``1 <= d <= max_jump`` (this
includes the wrap from 2³² − 1 to 0). A *restart* is also accepted: ``s <= max_jump``
while ``L > s + max_jump`` (a robot whose counter began again at 0), or any ``s`` once
nothing was accepted from the sender for ``reset_after`` seconds. Anything else is
``"duplicate"`` (``d = 0``: dropped but not counted as a rejection), ``"seq_old"``
(``d > 2³¹``: an older sample) or
``"seq_jump"`` (a leap forward, e.g. a forger's ``seq + 1000`` or ``2³² − 1``).

Examples
--------
>>> from buvc.comms.messages import RobotState
>>> lim = Limits(bounds=(0.0, 0.0, 2.0, 2.0), max_speed=1.0, radii=(0.1, 0.1),
...              uncertainties=(0.0, 0.0))
>>> check_state(RobotState(1, (1.0, 1.0), radius=0.1), lim, now=0.0) is None
True
>>> check_state(RobotState(1, (float("nan"), 1.0), radius=0.1), lim, now=0.0)
'not_finite'
>>> check_state(RobotState(77, (1.0, 1.0), radius=1e6), lim, now=0.0)
'unknown_id'
>>> check_seq(SeqState(), 0, 2**32 - 1, now=0.0, limits=lim)[0]
>>> seen = SeqState(((0, 10, 0.0),))
>>> [check_seq(seen, 0, s, now=0.1, limits=lim)[0] for s in (11, 10, 1010, 2**32 - 1)]
[None, 'duplicate', 'seq_jump', 'seq_old']
"""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from ..comms.messages import ALL_ROBOTS, CONTROL_KINDS, Command, Control, Pose, RobotState

#: Every reason a message can be rejected for (and ``"decode"``: not a valid sample).
REASONS = (
    "decode",
    "not_finite",
    "unknown_id",
    "out_of_bounds",
    "too_fast",
    "radius",
    "uncertainty",
    "stamp",
    "seq_old",
    "seq_jump",
    "wrong_sender",
    "wrong_writer",
    "too_far",
    "bad_control",
    "dds_error",
)

_WRAP = 2**32

#: The most steps a second a world is believed to take (:attr:`Limits.clock_rate`).
CLOCK_STEPS = 200.0


@dataclass(frozen=True)
class Limits:
    """What a valid message looks like in one run.

    Parameters
    ----------
    bounds
        ``(xmin, ymin, xmax, ymax)`` of the region.
    max_speed
        The robots' speed limit (``controller.max_speed``).
    radii, uncertainties
        ``r_i`` and ``λ_i`` of the scenario's team (ids ``0..n-1``).
    joiners
        Further ids ``n..n+joiners-1`` that may be announced (joins).
    joiner_radius, joiner_uncertainty
        Inclusive ranges allowed for a joiner (default: the team's own range).
    margin
        How far outside ``bounds`` a position may be (localisation error, a robot's
        body); default 10 % of the region's size.
    speed_slack
        Factor on ``max_speed`` a reported velocity may reach (rounding, noise).
    stamp_window
        Oldest acceptable stamp, in seconds before ``now``.
    future
        How far ahead of ``now`` a stamp may be (clock offsets).
    max_jump, reset_after
        The sequence rule (see the module docstring); ``reset_after`` in seconds.
    jump
        How far (beyond ``speed_slack * max_speed`` times the time between their stamps)
        a robot's state may be from its last accepted one: its position's error (the
        world's positioning noise, twice over; a robot's own pose estimate).
    clock_rate
        The fastest a world's clock may run against the agent's wall clock (world
        seconds per second; :meth:`from_scenario`: ``CLOCK_STEPS * dt``): a pose
        stamped later than the world's first one plus ``future``, plus ``clock_rate``
        times the wall time since, is refused (``"stamp"``). The bound is from the
        first pose, not the last, so a stream of small steps ahead cannot add up.
    """

    bounds: tuple[float, float, float, float]
    max_speed: float
    radii: tuple[float, ...]
    uncertainties: tuple[float, ...]
    joiners: int = 0
    joiner_radius: tuple[float, float] | None = None
    joiner_uncertainty: tuple[float, float] | None = None
    margin: float | None = None
    speed_slack: float = 1.5
    stamp_window: float = 10.0
    future: float = 1.0
    max_jump: int = 200
    reset_after: float = 5.0
    jump: float = 0.0
    clock_rate: float = 20.0

    @classmethod
    def from_scenario(cls, scenario, joiners: int = 0, **overrides) -> Limits:
        """The limits of a run of ``scenario`` with ``joiners`` announced joiners.

        The stamp window is the agents' neighbour timeout twice over (``40 dt``, at
        least 2 s) and ``reset_after`` the same: a sender silent that long is taken back
        whatever its sequence number.
        """
        team = scenario.robots
        dt = float(scenario.controller.dt)
        window = max(40 * dt, 2.0)
        loc = scenario.localization
        size = max(float(loc.bound), 3.0 * float(loc.sigma))
        lam = float(max(team.uncertainties, default=0.0)) if team.n else 0.0
        values: dict[str, Any] = dict(
            bounds=tuple(float(b) for b in scenario.environment.bounds),
            max_speed=float(scenario.controller.max_speed),
            radii=tuple(float(r) for r in team.radii),
            uncertainties=tuple(float(u) for u in team.uncertainties),
            joiners=int(joiners),
            stamp_window=window,
            reset_after=window,
            jump=2.0 * size * lam + 1e-6,
            clock_rate=CLOCK_STEPS * dt,
        )
        values.update(overrides)
        return cls(**values)

    @property
    def roster(self) -> range:
        """Every id that may appear: the team, then the joiners."""
        return range(len(self.radii) + self.joiners)

    def box(self) -> tuple[float, float, float, float]:
        """``bounds`` grown by the margin."""
        xmin, ymin, xmax, ymax = self.bounds
        m = 0.1 * max(xmax - xmin, ymax - ymin) if self.margin is None else self.margin
        return (xmin - m, ymin - m, xmax + m, ymax + m)


@dataclass(frozen=True)
class SeqState:
    """Per sender: ``(id, newest accepted seq, receiver's time of it)``, sorted by id."""

    senders: tuple[tuple[int, int, float], ...] = ()

    def get(self, sender: int) -> tuple[int, float] | None:
        for i, s, t in self.senders:
            if i == sender:
                return s, t
        return None

    def with_(self, sender: int, seq: int, now: float) -> SeqState:
        rest = [e for e in self.senders if e[0] != sender]
        return SeqState(tuple(sorted([*rest, (sender, seq, now)])))


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def _inside(p: tuple[float, float], limits: Limits) -> bool:
    xmin, ymin, xmax, ymax = limits.box()
    return xmin <= p[0] <= xmax and ymin <= p[1] <= ymax


def _speed_ok(v: tuple[float, float], limits: Limits) -> bool:
    return math.hypot(*v) <= limits.speed_slack * limits.max_speed + 1e-9


def _stamp_ok(stamp: float, now: float, limits: Limits) -> bool:
    return now - limits.stamp_window <= stamp <= now + limits.future


def _step_ok(seq: int, stamp: float, step_dt: float | None) -> bool:
    # In a world-driven run seq is the world's step and stamp its time, seq * dt.
    return step_dt is None or abs(seq * step_dt - stamp) <= 0.5 * step_dt


def check_state(
    msg: RobotState, limits: Limits, now: float, step_dt: float | None = None
) -> str | None:
    """Why a neighbour's :class:`RobotState` must be dropped, or ``None``.

    ``step_dt``: the run is driven by a world whose step ``k`` is at time ``k dt``, so a
    state's ``seq`` and ``stamp`` must agree (``"seq_jump"`` otherwise).
    """
    if not _finite(*msg.position, *msg.velocity, msg.radius, msg.uncertainty, msg.stamp):
        return "not_finite"
    if msg.id not in limits.roster:
        return "unknown_id"
    n = len(limits.radii)
    if msg.id < n:
        if msg.radius != limits.radii[msg.id]:
            return "radius"
        if msg.uncertainty != limits.uncertainties[msg.id]:
            return "uncertainty"
    else:
        r_lo, r_hi = limits.joiner_radius or (min(limits.radii), max(limits.radii))
        u_lo, u_hi = limits.joiner_uncertainty or (
            min(limits.uncertainties),
            max(limits.uncertainties),
        )
        if not r_lo <= msg.radius <= r_hi:
            return "radius"
        if not u_lo <= msg.uncertainty <= u_hi:
            return "uncertainty"
    if not _inside(msg.position, limits):
        return "out_of_bounds"
    if not _speed_ok(msg.velocity, limits):
        return "too_fast"
    if not _stamp_ok(msg.stamp, now, limits):
        return "stamp"
    if not _step_ok(msg.seq, msg.stamp, step_dt):
        return "seq_jump"
    return None


def check_pose(
    msg: Pose, limits: Limits, now: float | None = None, step_dt: float | None = None
) -> str | None:
    """Why a :class:`Pose` must be dropped, or ``None`` (``now=None``: no stamp check,
    for an agent that has no clock of its own before its first pose; ``step_dt``: as
    for :func:`check_state`)."""
    if not _finite(*msg.position, *msg.velocity, msg.heading, msg.stamp):
        return "not_finite"
    if msg.id not in limits.roster:
        return "unknown_id"
    if not _inside(msg.position, limits):
        return "out_of_bounds"
    if not _speed_ok(msg.velocity, limits):
        return "too_fast"
    if now is not None and not _stamp_ok(msg.stamp, now, limits):
        return "stamp"
    if not _step_ok(msg.seq, msg.stamp, step_dt):
        return "seq_jump"
    return None


def check_command(msg: Command, limits: Limits, now: float) -> str | None:
    """Why a :class:`Command` must be dropped, or ``None``.

    A command faster than ``speed_slack * max_speed`` is rejected here; the actuator
    guard (:mod:`buvc.runtime.guard`) clips whatever passes to the exact limits.
    """
    if not _finite(*msg.target, *msg.velocity, msg.stamp):
        return "not_finite"
    if msg.id not in limits.roster:
        return "unknown_id"
    if not _inside(msg.target, limits):
        return "out_of_bounds"
    if not _speed_ok(msg.velocity, limits):
        return "too_fast"
    if not _stamp_ok(msg.stamp, now, limits):
        return "stamp"
    return None


def check_control(msg: Control, limits: Limits, now: float | None = None) -> str | None:
    """Why a :class:`Control` must be dropped, or ``None`` (its sender is checked by the
    transport: :attr:`buvc.comms.dds.DdsTransport.trusted_controls`)."""
    if msg.kind not in CONTROL_KINDS or not math.isfinite(msg.stamp):
        return "bad_control"
    if msg.id != ALL_ROBOTS and msg.id not in limits.roster:
        return "unknown_id"
    if now is not None and not _stamp_ok(msg.stamp, now, limits):
        return "stamp"
    return None


def check_seq(
    state: SeqState, sender: int, seq: int, now: float, limits: Limits
) -> tuple[str | None, SeqState]:
    """Apply the sequence rule; returns ``(reason or None, updated state)``.

    The state changes only when the message is accepted.
    """
    last = state.get(sender)
    if last is not None:
        prev, when = last
        d = (seq - prev) % _WRAP
        restart = (
            seq <= limits.max_jump and prev > seq + limits.max_jump
        ) or now - when >= limits.reset_after
        if not (1 <= d <= limits.max_jump or restart):
            if d == 0:
                return "duplicate", state
            return ("seq_old" if d > _WRAP // 2 else "seq_jump"), state
    return None, state.with_(sender, seq, now)


@dataclass(frozen=True)
class Trusted:
    """What a receiver trusts of one robot: the writer bound to its id, and its last
    accepted state (``stamp``: the sender's; ``at``: the receiver's time of it)."""

    writer: str | None
    seq: int
    stamp: float
    position: tuple[float, float]
    at: float


@dataclass(frozen=True)
class StateGate:
    """The robots' states a receiver trusts (:func:`admit_state`), immutable.

    Attributes
    ----------
    robots
        ``(id, Trusted)`` per robot heard, sorted by id.
    doubtful
        Ids another writer has claimed, or whose states were refused as impossible:
        their news may be forged, so they are planned around as what they can have
        become since their last trusted state (:func:`buvc.runtime.agent.agent_step`).
    """

    robots: tuple[tuple[int, Trusted], ...] = ()
    doubtful: frozenset[int] = frozenset()

    def get(self, robot: int) -> Trusted | None:
        for i, t in self.robots:
            if i == robot:
                return t
        return None

    def _with(self, robot: int, trusted: Trusted) -> StateGate:
        rest = [e for e in self.robots if e[0] != robot]
        return StateGate(tuple(sorted([*rest, (robot, trusted)])), self.doubtful)

    def _doubt(self, robot: int) -> StateGate:
        return StateGate(self.robots, self.doubtful | {robot})


def newer(a: int, b: int) -> bool:
    """Whether sequence number ``a`` comes after ``b`` in 32-bit serial-number arithmetic
    (RFC 1982): ``0 < (a - b) mod 2³² < 2³¹``. ``2³² − 1`` is *before* 5, not after it.

    >>> newer(6, 5), newer(0, 2**32 - 1), newer(2**32 - 1, 5), newer(5, 5)
    (True, True, False, False)
    """
    return 0 < (a - b) % _WRAP < _WRAP // 2


def admit_state(
    gate: StateGate,
    msg: RobotState,
    source: str | None,
    limits: Limits,
    now: float,
    *,
    own: int | None = None,
    start: tuple[float, float] | None = None,
) -> tuple[str | None, StateGate]:
    """Whether a neighbour's state (already passed by :func:`check_state`) is taken, by
    who wrote it and where it says the robot is; returns ``(reason or None, gate)``.

    - **One writer per robot.** A robot id is bound to the first writer (``source``,
      the middleware's writer GUID) whose state is accepted for it; a state for it from
      any other writer is ``"wrong_writer"``, and the id becomes *doubtful*. The binding
      moves only once nothing was accepted from the bound writer for ``reset_after``
      seconds (an agent that restarted), and then the id is doubtful too. A state
      claiming the receiver's own id (``own``) is always ``"wrong_writer"``.
    - **Serial numbers** (per writer): as :func:`check_seq`, in RFC 1982 arithmetic.
    - **Physics**: a robot cannot be farther from its last accepted position than
      ``speed_slack * max_speed`` times the time between the stamps, plus
      ``limits.jump``; nor, at its first state, from ``start`` (its place at time 0,
      if known) at its stamp. Otherwise ``"too_far"``, and the id is doubtful.

    ``source=None`` (a transport that cannot tell writers apart) binds nothing.

    Examples
    --------
    >>> lim = Limits(bounds=(0.0, 0.0, 10.0, 10.0), max_speed=1.0, radii=(0.1, 0.1),
    ...              uncertainties=(0.0, 0.0))
    >>> g = StateGate()
    >>> why, g = admit_state(g, RobotState(1, (1.0, 1.0), seq=5, stamp=0.5), "w1", lim, 0.5)
    >>> why, g = admit_state(g, RobotState(1, (9.0, 9.0), seq=2**32 - 1, stamp=0.6), "w2", lim, 0.6)
    >>> why, sorted(g.doubtful)  # another writer: ignored, and robot 1 is doubtful now
    ('wrong_writer', [1])
    >>> admit_state(g, RobotState(1, (1.0, 1.0), seq=2**32 - 1, stamp=0.6), "w1", lim, 0.6)[0]
    'seq_old'
    >>> admit_state(g, RobotState(1, (3.0, 1.0), seq=6, stamp=0.6), "w1", lim, 0.6)[0]
    'too_far'
    >>> why, g = admit_state(g, RobotState(1, (1.1, 1.0), seq=6, stamp=0.6), "w1", lim, 0.6)
    >>> why, g.get(1).position
    (None, (1.1, 1.0))
    """
    old = gate.get(msg.id)
    if own is not None and msg.id == own:
        return "wrong_writer", gate
    fresh = old is not None and now - old.at < limits.reset_after
    if old is not None and source is not None and old.writer not in (None, source):
        if fresh:
            return "wrong_writer", gate._doubt(msg.id)
        gate = gate._doubt(msg.id)  # rebound after a silence: believed, never again fully
    elif old is not None and fresh:
        d = (msg.seq - old.seq) % _WRAP
        if d == 0:
            return "duplicate", gate
        if d >= _WRAP // 2:
            return "seq_old", gate
        if d > limits.max_jump:
            return "seq_jump", gate
    reach = limits.speed_slack * limits.max_speed
    if old is not None:
        far = math.dist(msg.position, old.position)
        if far > reach * max(msg.stamp - old.stamp, 0.0) + limits.jump + 1e-9:
            return "too_far", gate._doubt(msg.id)
    elif start is not None:
        far = math.dist(msg.position, start)
        if far > reach * max(msg.stamp, 0.0) + limits.jump + 1e-9:
            return "too_far", gate._doubt(msg.id)
    writer = source if source is not None else (old.writer if old is not None else None)
    return None, gate._with(msg.id, Trusted(writer, msg.seq, msg.stamp, msg.position, now))


def check(msg, limits: Limits, now: float) -> str | None:
    """Dispatch to the check of ``msg``'s type."""
    if isinstance(msg, RobotState):
        return check_state(msg, limits, now)
    if isinstance(msg, Pose):
        return check_pose(msg, limits, now)
    if isinstance(msg, Command):
        return check_command(msg, limits, now)
    if isinstance(msg, Control):
        return check_control(msg, limits, now)
    return "decode"


class Rejections(Counter):
    """Rejected messages counted by reason (a :class:`collections.Counter`).

    >>> r = Rejections()
    >>> r.add("stamp"); r.add(None); r.add("stamp")
    >>> r.as_dict()
    {'stamp': 2}
    """

    def add(self, reason: str | None, count: int = 1) -> None:
        """Count one rejection for ``reason`` (``None``: accepted; ``"duplicate"``, a
        sample seen already, e.g. re-sent with a late step: dropped, not counted)."""
        if reason is not None and reason != "duplicate" and count:
            self[reason] += count

    def merge(self, other: Mapping[str, int] | Iterable[tuple[str, int]]) -> None:
        items = other.items() if isinstance(other, Mapping) else other
        for k, v in items:
            self.add(k, int(v))

    def as_dict(self) -> dict[str, int]:
        """The counts as a plain ``dict`` sorted by reason (for JSON)."""
        return {k: int(v) for k, v in sorted(self.items()) if v}
