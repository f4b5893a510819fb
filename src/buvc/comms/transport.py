"""The transport interface (the in-memory bus that implements it is :mod:`.bus`).

A :class:`Transport` moves the messages of :mod:`buvc.comms.messages` between the
participants of a run (the world and the agents). It is deliberately tiny:

- ``publish(msg)`` sends one message on its topic (``msg.topic``);
- ``poll()`` returns, without blocking, every message that arrived since the last poll;
- ``wait(timeout)`` blocks until something can be polled (or ``timeout`` seconds pass);
- ``wait_for_peers(count, timeout, topics)`` blocks until ``count`` other endpoints
  publish and receive each topic (DDS discovery; at once on a bus);
- ``close()`` releases it (idempotent; afterwards ``publish``/``poll`` raise
  :class:`TransportClosedError`); a transport is also a context manager.

An endpoint never receives its own publications. Two implementations exist:
:class:`~buvc.comms.bus.InMemoryBus` endpoints (simulated time; safe to share between threads)
and :class:`buvc.comms.dds.DdsTransport` (real processes over Cyclone DDS).
:func:`check_transport` checks that a pair of connected transports keeps this contract.

"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from types import TracebackType
from typing import Protocol, Self, runtime_checkable

from ..closing import Closing
from .messages import Message, check_topics


class TransportClosedError(RuntimeError):
    """``publish`` or ``poll`` was called on a closed transport."""


class TransportError(RuntimeError):
    """The middleware failed a call (a DDS return code, or a bug of the binding); the
    transport itself is still usable, and a caller may count the failure and go on."""


@runtime_checkable
class Transport(Protocol):
    """What the runtime (agents, the world's runner) needs from a message transport.

    Implementations must also be context managers (``__enter__`` returns the transport,
    ``__exit__`` closes it). Every method but ``close`` raises
    :class:`TransportClosedError` once the transport is closed.
    """

    @property
    def topics(self) -> tuple[str, ...]:
        """The topics this transport publishes and receives."""
        ...

    def publish(self, msg: Message) -> None:
        """Send ``msg`` to every other endpoint subscribed to its topic."""
        ...

    def poll(self) -> list[Message]:
        """Every message received since the previous call, oldest first; never blocks."""
        ...

    def wait(self, timeout: float) -> bool:
        """Block up to ``timeout`` seconds until something can be polled; ``True`` if so."""
        ...

    @property
    def rejections(self) -> dict[str, int]:
        """Received samples discarded (not valid messages, wrong sender), by reason."""
        ...

    def wait_for_peers(
        self, count: int = 1, timeout: float = 10.0, topics: Iterable[str] | None = None
    ) -> bool:
        """Block until each topic (default: all of :attr:`topics`) has ``count`` other
        endpoints that publish and receive it; ``False`` on timeout."""
        ...

    def close(self) -> None:
        """Release the transport. Calling it again does nothing."""
        ...

    def __enter__(self) -> Self: ...

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None: ...


def poll_sourced(transport) -> list[tuple[Message, str | None]]:
    """``transport.poll()``, each message with its source (the writer that sent it, as
    the transport knows it: a DDS writer GUID, a bus endpoint's name), or ``None`` for a
    transport that cannot tell.

    >>> from buvc.comms.bus import InMemoryBus
    >>> from buvc.comms.messages import RobotState
    >>> bus = InMemoryBus()
    >>> a, b = bus.endpoint("a"), bus.endpoint("b")
    >>> a.publish(RobotState(0, (1.0, 2.0)))
    >>> [(m.id, src) for m, src in poll_sourced(b)]
    [(0, 'a')]
    """
    sourced = getattr(transport, "poll_sourced", None)
    if sourced is not None:
        return list(sourced())
    return [(msg, None) for msg in transport.poll()]


class EndpointBase(Closing):
    """What every :class:`Transport` implementation shares: its topics, the closed state,
    the context manager (:class:`~buvc.closing.Closing`) and :meth:`wait_for_peers`.

    A subclass sets ``_topics`` and ``_closed`` and provides ``_peered(topic, count)``
    (whether ``count`` other participants are discovered on ``topic``) and
    ``_describe()`` (its identity in ``repr``); it may replace ``_wait_until`` (the
    default polls every 10 ms).
    """

    _topics: tuple[str, ...]
    _closed: bool

    def _describe(self) -> str:
        return ""

    def __repr__(self) -> str:
        state = "closed" if self._closed else "open"
        return f"<{type(self).__name__} {self._describe()} topics={list(self._topics)} {state}>"

    @property
    def topics(self) -> tuple[str, ...]:
        """The topics this transport publishes and receives."""
        return self._topics

    @property
    def closed(self) -> bool:
        return self._closed

    def _peered(self, topic: str, count: int) -> bool:
        raise NotImplementedError

    def _wait_until(self, ready: Callable[[], bool], timeout: float) -> bool:
        """Block (wall clock) until ``ready()`` holds, at most ``timeout`` s."""
        deadline = time.monotonic() + max(float(timeout), 0.0)
        while not ready():
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.01)
        return True

    def wait_for_peers(
        self, count: int = 1, timeout: float = 10.0, topics: Iterable[str] | None = None
    ) -> bool:
        """Block until each of ``topics`` (default: all of this transport's) has ``count``
        other participants that publish and receive it; ``False`` on timeout.

        DDS discovery takes a moment, and a best-effort sample written before a reader is
        matched is simply not sent: call this once at start-up. On a bus, an endpoint is
        discovered as soon as it exists.

        Raises
        ------
        ValueError
            If a topic is not one of this transport's.
        """
        self._check_open()
        chosen = self._topics if topics is None else check_topics(topics)
        unknown = set(chosen) - set(self._topics)
        if unknown:
            raise ValueError(f"{self!r} has no topic {sorted(unknown)[0]!r}")
        return self._wait_until(lambda: all(self._peered(t, count) for t in chosen), timeout)

    def _check_open(self) -> None:
        if self._closed:
            raise TransportClosedError(f"{self!r} is closed")


def check_transport(a: Transport, b: Transport, timeout: float = 10.0) -> None:
    """Check that two connected, freshly opened transports keep the :class:`Transport` contract.

    ``a`` and ``b`` must share the ``state`` topic (on one bus, or one DDS domain) and
    be otherwise idle. Both are closed at the end. In the spirit of Gymnasium's
    ``check_env``: call it on a new implementation before running agents over it.

    Raises
    ------
    buvc.errors.ContractError
        Naming the first rule that does not hold.

    Examples
    --------
    >>> from buvc.comms.bus import InMemoryBus
    >>> bus = InMemoryBus()
    >>> check_transport(bus.endpoint("a"), bus.endpoint("b"))
    """
    from ..errors import ContractError
    from .messages import RobotState

    def need(ok: bool, rule: str) -> None:
        if not ok:
            raise ContractError(f"{type(a).__name__}: {rule}")

    for t in (a, b):
        need(isinstance(t, Transport), "is not a Transport (missing methods)")
        need("state" in t.topics, "has no 'state' topic")
    need(a.wait_for_peers(1, timeout, ("state",)), "wait_for_peers(1) timed out")
    need(b.wait_for_peers(1, timeout, ("state",)), "wait_for_peers(1) timed out")
    need(isinstance(b.poll(), list), "poll() must return a list")
    sent = [RobotState(7, (1.0, 2.0), seq=k) for k in range(3)]
    deadline = time.monotonic() + timeout
    got: list[Message] = []
    for msg in sent:
        a.publish(msg)
    while len(got) < len(sent) and time.monotonic() < deadline:
        if b.wait(max(deadline - time.monotonic(), 0.0)):
            got += b.poll()
    need(got == sent, f"published {sent} but the peer polled {got}")
    need(all(m not in sent for m in a.poll()), "an endpoint received its own message")
    t0 = time.monotonic()
    need(not b.wait(0.05), "wait() reported a message when none was sent")
    need(time.monotonic() - t0 >= 0.04, "wait(timeout) returned early with nothing to poll")
    with a as entered:
        need(entered is a, "__enter__ must return the transport")
    for t in (a, b):
        t.close()
        t.close()  # idempotent
        for call in (t.poll, lambda t=t: t.publish(sent[0]), lambda t=t: t.wait(0.0)):
            try:
                call()
            except TransportClosedError:
                continue
            need(False, "a closed transport must raise TransportClosedError")
