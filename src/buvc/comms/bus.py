"""A deterministic in-memory bus of :class:`~buvc.comms.transport.Transport` endpoints,
for simulation and tests: simulated time in steps (:meth:`InMemoryBus.tick`), seeded
loss and a delay range, safe to share between threads.

Examples
--------
>>> from buvc.comms.messages import Control
>>> bus = InMemoryBus(delay_steps=1)
>>> world, agent = bus.endpoint("world"), bus.endpoint("agent-0")
>>> world.publish(Control("start"))
>>> agent.poll()          # published at step 0 with delay 1: not yet
[]
>>> bus.tick()
1
>>> agent.poll()
[Control(kind='start', id=-1, stamp=0.0)]
>>> bus.stats
BusStats(published=1, delivered=1, dropped=0, pending=0)
"""

from __future__ import annotations

import heapq
import threading
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .messages import Message, check_topics, topic_of
from .transport import EndpointBase

__all__ = ["BusStats", "InMemoryBus", "InMemoryEndpoint"]


@dataclass(frozen=True)
class BusStats:
    """Message counts of an :class:`InMemoryBus` since it was created.

    Attributes
    ----------
    published
        ``publish`` calls.
    delivered
        Copies handed to receivers by ``poll``.
    dropped
        Copies the bus decided to lose (one decision per receiver).
    pending
        Copies scheduled but not yet polled (in flight, or due and waiting for ``poll``).
    """

    published: int = 0
    delivered: int = 0
    dropped: int = 0
    pending: int = 0


@dataclass
class _Inbox:
    """One receiver's scheduled copies: a heap of ``(due_step, order, message, sender)``."""

    topics: frozenset[str]
    heap: list[tuple[int, int, Message, str]] = field(default_factory=list)


class InMemoryBus:
    """A simulated network shared by named endpoints, driven by simulation steps.

    Each receiver gets its own copy of a message, and for each copy the bus decides
    independently whether to drop it and by how many steps to delay it. A copy published
    at step ``k`` with delay ``d`` is returned by the receiver's first ``poll()`` at a step
    ``>= k + d``; copies come out ordered by due step, then publication order. Time only
    moves with :meth:`tick`, and every random decision comes from one seeded
    :class:`numpy.random.Generator`, so a run is reproducible: the same seed and the same
    sequence of calls give the same deliveries.

    Parameters
    ----------
    delay_steps
        A fixed delay ``d >= 0`` in steps, or an inclusive range ``(lo, hi)`` from which
        each copy's delay is drawn uniformly.
    drop
        Probability in ``[0, 1]`` that a copy is lost.
    seed
        Seed or generator for the drop and delay decisions (``None``: fresh OS entropy).
        It is drawn from only when needed (``drop > 0``, or a range with ``lo < hi``).

    Examples
    --------
    >>> from buvc.comms.messages import RobotState
    >>> bus = InMemoryBus(drop=0.5, seed=1)
    >>> a, b = bus.endpoint("a"), bus.endpoint("b")
    >>> for k in range(1000):
    ...     a.publish(RobotState(0, (0, 0), seq=k))
    >>> len(b.poll()) + bus.stats.dropped
    1000
    """

    def __init__(
        self,
        delay_steps: int | tuple[int, int] = 0,
        drop: float = 0.0,
        seed: int | np.random.Generator | None = None,
    ) -> None:
        span: Any = (delay_steps, delay_steps) if np.isscalar(delay_steps) else delay_steps
        lo, hi = span
        if int(lo) != lo or int(hi) != hi or not 0 <= lo <= hi:
            raise ValueError(
                f"delay_steps must be d >= 0 or (lo, hi) with 0 <= lo <= hi, got {delay_steps!r}"
            )
        if not 0.0 <= drop <= 1.0:
            raise ValueError(f"drop must be a probability in [0, 1], got {drop!r}")
        self._delay = (int(lo), int(hi))
        self._drop = float(drop)
        self._rng = np.random.default_rng(seed)
        self._step = 0
        self._order = 0
        self._inboxes: dict[str, _Inbox] = {}
        self._counts = {"published": 0, "delivered": 0, "dropped": 0}
        # Endpoints may live in different threads (a world and its agents): every
        # change happens under this condition, and waiting endpoints are woken by it.
        self._changed = threading.Condition()

    @property
    def step(self) -> int:
        """The current simulation step (starts at 0)."""
        return self._step

    @property
    def delay_steps(self) -> tuple[int, int]:
        """The inclusive delay range ``(lo, hi)`` in steps."""
        return self._delay

    @property
    def drop(self) -> float:
        """The drop probability of each copy."""
        return self._drop

    @property
    def endpoints(self) -> tuple[str, ...]:
        """Names of the open endpoints, in creation order."""
        with self._changed:
            return tuple(self._inboxes)

    @property
    def stats(self) -> BusStats:
        """A snapshot of the message counts."""
        with self._changed:
            pending = sum(len(box.heap) for box in self._inboxes.values())
            return BusStats(pending=pending, **self._counts)

    def tick(self, steps: int = 1) -> int:
        """Advance simulated time by ``steps`` (``>= 0``) and return the new step."""
        if int(steps) != steps or steps < 0:
            raise ValueError(f"steps must be an integer >= 0, got {steps!r}")
        with self._changed:
            self._step += int(steps)
            self._changed.notify_all()
            return self._step

    def endpoint(self, name: str, topics: Iterable[str] | str | None = None) -> InMemoryEndpoint:
        """A new transport attached to this bus.

        Parameters
        ----------
        name
            Unique among the open endpoints (a closed endpoint's name may be reused).
        topics
            The topics it may publish and will receive (default: all of them).

        Raises
        ------
        ValueError
            If ``name`` is taken or a topic is unknown.
        """
        chosen = check_topics(topics)
        with self._changed:
            if name in self._inboxes:
                raise ValueError(f"an open endpoint is already named {name!r}")
            self._inboxes[name] = _Inbox(frozenset(chosen))
            self._changed.notify_all()
        return InMemoryEndpoint(self, name, chosen)

    # -- used by the endpoints ---------------------------------------------------------

    def _send(self, sender: str, topic: str, msg: Message) -> None:
        with self._changed:
            self._counts["published"] += 1
            lo, hi = self._delay
            for name, box in self._inboxes.items():
                if name == sender or topic not in box.topics:
                    continue
                if self._drop > 0.0 and self._rng.random() < self._drop:
                    self._counts["dropped"] += 1
                    continue
                delay = lo if lo == hi else int(self._rng.integers(lo, hi, endpoint=True))
                heapq.heappush(box.heap, (self._step + delay, self._order, msg, sender))
                self._order += 1
            self._changed.notify_all()

    def _receive(self, name: str) -> list[tuple[Message, str]]:
        with self._changed:
            heap = self._inboxes[name].heap
            out = []
            while heap and heap[0][0] <= self._step:
                _, _, msg, sender = heapq.heappop(heap)
                out.append((msg, sender))
            self._counts["delivered"] += len(out)
            return out

    def _detach(self, name: str) -> None:
        with self._changed:
            del self._inboxes[name]  # its undelivered copies are discarded
            self._changed.notify_all()

    def _has_due(self, name: str) -> bool:
        heap = self._inboxes[name].heap
        return bool(heap) and heap[0][0] <= self._step

    def _peers(self, name: str, topic: str) -> int:
        return sum(
            1 for other, box in self._inboxes.items() if other != name and topic in box.topics
        )

    def _wait_until(self, ready: Callable[[], bool], timeout: float) -> bool:
        """Block (wall clock) until ``ready()`` holds under the lock, at most ``timeout`` s."""
        with self._changed:
            return self._changed.wait_for(ready, max(float(timeout), 0.0))


class InMemoryEndpoint(EndpointBase):
    """One participant's :class:`Transport` on an :class:`InMemoryBus`.

    Made by :meth:`InMemoryBus.endpoint`; not meant to be built directly.
    """

    def __init__(self, bus: InMemoryBus, name: str, topics: tuple[str, ...]) -> None:
        self._bus = bus
        self._name = name
        self._topics = topics
        self._closed = False

    def _describe(self) -> str:
        return repr(self._name)

    @property
    def name(self) -> str:
        return self._name

    @property
    def rejections(self) -> dict[str, int]:
        """Always empty: the bus carries message objects, nothing undecodable or foreign."""
        return {}

    def publish(self, msg: Message) -> None:
        """Hand ``msg`` to the bus, which schedules (or drops) one copy per receiver.

        Raises
        ------
        TypeError
            If ``msg`` is not a runtime message.
        ValueError
            If its topic is not one of this endpoint's topics.
        TransportClosedError
            If the endpoint is closed.
        """
        self._check_open()
        topic = topic_of(msg)
        if topic not in self._topics:
            raise ValueError(f"endpoint {self._name!r} has no topic {topic!r}")
        self._bus._send(self._name, topic, msg)

    def poll(self) -> list[Message]:
        """The copies due at or before the bus's current step, oldest first."""
        return [msg for msg, _ in self.poll_sourced()]

    def poll_sourced(self) -> list[tuple[Message, str | None]]:
        """As :meth:`poll`, each copy with its source: the sending endpoint's name."""
        self._check_open()
        return list(self._bus._receive(self._name))

    def wait(self, timeout: float) -> bool:
        """Block up to ``timeout`` seconds (wall clock) until a copy is due; ``True`` if so.

        Copies become due when another thread publishes or ticks the bus; in a single
        thread, a ``False`` answer simply costs ``timeout``.
        """
        self._check_open()
        return (
            self._bus._wait_until(lambda: self._closed or self._bus._has_due(self._name), timeout)
            and not self._closed
        )

    def _peered(self, topic: str, count: int) -> bool:
        return self._bus._peers(self._name, topic) >= count

    def _wait_until(self, ready: Callable[[], bool], timeout: float) -> bool:
        return self._bus._wait_until(ready, timeout)

    def close(self) -> None:
        """Detach from the bus, discarding undelivered copies. Idempotent."""
        if not self._closed:
            self._closed = True
            self._bus._detach(self._name)
