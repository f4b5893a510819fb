"""The robot-side watchdog: the only writer of a robot's ``cmd_vel``, zero when commands stop.

A real TurtleBot3 keeps driving at its last command until the next one comes
(:mod:`buvc.ros2.turtlebot`), so a killed terminal or agent, or a lost network, leaves it
driving. ``buvc watchdog NS`` runs on the robot, next to its driver. It reads the
commands of the terminal or agent from the relay topic ``/<ns>/buvc/cmd_vel``
(:data:`~buvc.ros2.topics.RELAY_CMD_VEL`, ``geometry_msgs/msg/TwistStamped``, reliable),
clamps them to the robot's limits and writes ``/<ns>/cmd_vel`` at :data:`RATE` Hz. It
writes the latest fresh command, or zero whenever no fresh command arrived within the
timeout. It also writes zero on every way out: SIGTERM, SIGINT, an error, an intrusion.

A command is *fresh* for ``timeout`` seconds after it **arrived** (the watchdog's own
clock, so the robots' and terminal's clocks need not agree to the millisecond). A
command whose stamp is more than ``max_skew`` seconds from the watchdog's wall clock
does not count as fresh (a replayed or forged old command, or a clock far off).

Any other writer of ``/<ns>/cmd_vel`` (a terminal run without ``--watchdog``, a teleop,
an attacker) is an **intrusion**. The watchdog sees it in DDS discovery (Cyclone's
builtin ``DCPSPublication`` topic), writes zero and ends with :class:`Intrusion`.

The logic is pure (:class:`Relay`, :func:`receive`, :func:`tick`); :func:`run` is the
DDS loop.

>>> limits = Limits(0.22, 2.84)
>>> r = receive(Relay(), 0.5, -0.1, stamp=100.0, arrival=10.0, wall=100.05, limits=limits)
>>> r, out = tick(r, now=10.1, timeout=0.3)
>>> out
(0.22, -0.1)
>>> r, out = tick(r, now=10.31, timeout=0.3)   # nothing new within 0.3 s: zero
>>> out, r.timeouts, r.zeros
((0.0, 0.0), 1, 1)
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

from ..errors import BuvcError

#: How often the watchdog writes ``cmd_vel`` (Hz): at least 10, as the issue asks.
RATE = 20.0
#: How long a command stays fresh after it arrived (s).
DEFAULT_TIMEOUT = 0.3
#: A stamp further than this from the watchdog's clock is not fresh (s).
MAX_SKEW = 1.0
#: Exit status of an intrusion (the CLI's).
EXIT_INTRUSION = 3
#: How long ``buvc ros --watchdog`` / ``buvc agent --watchdog`` wait for the watchdogs (s).
WATCHDOG_WAIT = 5.0


class NoWatchdog(BuvcError):
    """A commander told ``--watchdog`` found no watchdog reading a robot's relay topic."""


class Intrusion(BuvcError):
    """Another writer on the robot's ``cmd_vel``: ``topic`` and its ``participant`` GUID."""

    def __init__(self, topic: str, participant: str) -> None:
        super().__init__(
            f"intrusion: another writer on {topic} (participant {participant}); "
            "wrote zero and stopped"
        )
        self.topic = topic
        self.participant = participant
        self.summary: dict = {}


@dataclass(frozen=True)
class Limits:
    """The robot's actuator limits: speed (m/s) and turn rate (rad/s)."""

    max_speed: float = 0.22
    max_turn_rate: float = 2.84


def clamp(v: float, w: float, limits: Limits) -> tuple[float, float]:
    """``(v, w)`` within ``limits``; a non-finite value becomes 0.

    >>> clamp(-1.0, float("nan"), Limits(0.26, 1.82))
    (-0.26, 0.0)
    """
    v = float(v) if math.isfinite(v) else 0.0
    w = float(w) if math.isfinite(w) else 0.0
    s, t = limits.max_speed, limits.max_turn_rate
    return (min(max(v, -s), s), min(max(w, -t), t))


@dataclass(frozen=True)
class Relay:
    """What the watchdog knows and has done.

    Attributes
    ----------
    command
        The latest fresh command, clamped.
    arrived
        When it arrived (monotonic seconds), ``None`` before the first.
    received, stale
        Commands taken as fresh; commands refused for their stamp.
    relayed, zeros
        ``cmd_vel`` samples written with a fresh command; with zero.
    timeouts
        How often the commands stopped for longer than the timeout.
    """

    command: tuple[float, float] = (0.0, 0.0)
    arrived: float | None = None
    received: int = 0
    stale: int = 0
    relayed: int = 0
    zeros: int = 0
    timeouts: int = 0
    live: bool = False

    def summary(self) -> dict:
        """The counts, for the log."""
        keys = ("received", "stale", "relayed", "zeros", "timeouts")
        return {k: getattr(self, k) for k in keys}


def receive(
    relay: Relay,
    v: float,
    w: float,
    stamp: float,
    *,
    arrival: float,
    wall: float,
    limits: Limits,
    max_skew: float = MAX_SKEW,
) -> Relay:
    """``relay`` after a command ``(v, w)`` stamped ``stamp`` (wall-clock s) arrived at
    monotonic time ``arrival``, the wall clock then reading ``wall``.

    >>> r = receive(Relay(), 0.1, 0.0, stamp=50.0, arrival=1.0, wall=100.0, limits=Limits())
    >>> r.arrived, r.stale
    (None, 1)
    """
    if not (math.isfinite(stamp) and abs(wall - stamp) <= max_skew):
        return replace(relay, stale=relay.stale + 1)
    return replace(relay, command=clamp(v, w, limits), arrived=arrival, received=relay.received + 1)


def fresh(relay: Relay, now: float, timeout: float) -> bool:
    """Whether the latest command arrived at most ``timeout`` s before ``now``."""
    return relay.arrived is not None and now - relay.arrived <= timeout


def tick(relay: Relay, now: float, timeout: float) -> tuple[Relay, tuple[float, float]]:
    """One write: the fresh command, or zero (counting a timeout when commands stop)."""
    if fresh(relay, now, timeout):
        return replace(relay, relayed=relay.relayed + 1, live=True), relay.command
    timeouts = relay.timeouts + (1 if relay.live else 0)
    return replace(relay, zeros=relay.zeros + 1, timeouts=timeouts, live=False), (0.0, 0.0)


def stop(relay: Relay) -> tuple[Relay, tuple[float, float]]:
    """The write of a way out: always zero."""
    return replace(relay, zeros=relay.zeros + 1, live=False), (0.0, 0.0)


def wait_for_watchdogs(
    writers: Sequence[Any],
    namespaces: Sequence[str],
    timeout: float = WATCHDOG_WAIT,
    should_stop: Callable[[], bool] = lambda: False,
) -> None:
    """Wait up to ``timeout`` s until every relay writer (one per robot, in ``namespaces``'
    order) has matched a reader: the robot's watchdog. Else :class:`NoWatchdog`, one line
    naming the robots without one (a commander with ``--watchdog`` refuses to start)."""
    deadline = time.monotonic() + timeout
    while not all(w.matched() >= 1 for w in writers):
        if should_stop():
            raise KeyboardInterrupt
        if time.monotonic() >= deadline:
            missing = [ns for ns, w in zip(namespaces, writers, strict=True) if w.matched() < 1]
            raise NoWatchdog(
                f"--watchdog: no watchdog reads /{'/buvc/cmd_vel, /'.join(missing)}/buvc/cmd_vel "
                f"within {timeout:g} s: run `buvc watchdog NS` on each robot first"
            )
        time.sleep(0.02)


def _stamp(msg: Any) -> float:
    t = msg.header.stamp
    return t.sec + t.nanosec * 1e-9


class _Intrusions:
    """The foreign writers of one DDS topic, from the builtin ``DCPSPublication`` topic."""

    def __init__(self, participant: Any, topic: str) -> None:
        from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication

        self._reader = BuiltinDataReader(participant, BuiltinTopicDcpsPublication)
        self._own = participant.guid
        self._topic = topic

    def check(self) -> None:
        """Raise :class:`Intrusion` if an alive writer of the topic is not ours."""
        from cyclonedds.core import InstanceState

        for ep in self._reader.take(N=256):
            if (
                getattr(ep, "topic_name", None) == self._topic
                and ep.participant_key != self._own
                and ep.sample_info.instance_state == InstanceState.Alive
            ):
                raise Intrusion("/" + self._topic.removeprefix("rt/"), str(ep.participant_key))


def run(
    namespace: str,
    *,
    domain_id: int,
    config: str | None = "local",
    secure: str | None = None,
    enclave: str = "robot_0",
    stamped: bool = False,
    timeout: float = DEFAULT_TIMEOUT,
    limits: Limits = Limits(),
    rate: float = RATE,
    max_skew: float = MAX_SKEW,
    max_time: float | None = None,
    should_stop: Callable[[], bool] = lambda: False,
    log: Callable[[str], None] = lambda line: None,
    distro: str = "jazzy",
) -> dict:
    """Relay ``/<ns>/buvc/cmd_vel`` to ``/<ns>/cmd_vel`` until ``max_time``, ``should_stop()``
    or an intrusion (:class:`Intrusion`, raised after zero was written).

    Writes between two ticks of ``1 / rate`` s too, at the moment the latest command
    stops being fresh, so the zero follows the timeout without a tick's delay. Returns
    the :meth:`Relay.summary` with ``cmd_vel_readers`` (the robot's readers matched) and
    ``relay_writers`` (the commanders matched).
    """
    from . import msgs
    from .node import RosNode
    from .topics import CMD_VEL, CMD_VEL_STAMPED, RELAY_CMD_VEL, dds_topic

    relay = Relay()
    period = 1.0 / rate
    with RosNode(
        domain_id,
        config,
        name=f"buvc-watchdog-{namespace}",
        secure=secure,
        enclave=enclave,
        distro=distro,
        node=f"/{namespace}/buvc_watchdog",
    ) as node:
        out = node.writer(CMD_VEL_STAMPED if stamped else CMD_VEL, namespace)
        cmds = node.reader(RELAY_CMD_VEL, namespace)
        watch = _Intrusions(node.participant, dds_topic("cmd_vel", namespace))

        def write(vw: tuple[float, float]) -> None:
            out.write(msgs.twist_stamped(time.time(), *vw) if stamped else msgs.twist(*vw))

        t0 = time.monotonic()
        due = t0
        try:
            while not should_stop() and (max_time is None or time.monotonic() - t0 < max_time):
                now = time.monotonic()
                for msg in cmds.take():
                    relay = receive(
                        relay,
                        *msgs.unicycle_of(msg),
                        _stamp(msg),
                        arrival=now,
                        wall=time.time(),
                        limits=limits,
                        max_skew=max_skew,
                    )
                expiry = None if relay.arrived is None else relay.arrived + timeout
                if now >= due or (relay.live and expiry is not None and now > expiry):
                    was_live = relay.live
                    relay, vw = tick(relay, now, timeout)
                    write(vw)
                    if was_live and not relay.live:
                        log(f"no fresh command for {timeout:g} s: writing zero")
                    elif relay.live and not was_live:
                        log("commands resumed")
                    watch.check()
                    due = max(due + period, now)
                wake = due if not relay.live or expiry is None else min(due, expiry + 1e-3)
                node.wait(max(0.0, wake - time.monotonic()))
        except Intrusion as e:
            e.summary = stop(relay)[0].summary()  # the counts once the zero below is out
            raise
        finally:
            relay, vw = stop(relay)
            write(vw)
            out.flush(1.0)
        summary = relay.summary()
        summary["cmd_vel_readers"] = out.matched()
        summary["relay_writers"] = cmds.matched()
    return summary
