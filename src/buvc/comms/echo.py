"""A peer that sends back every message it receives, over any
:class:`~buvc.comms.transport.Transport` (``python -m buvc.cli._dds echo`` runs one over
Cyclone DDS for the tests and ``benchmarks/dds_latency.py``).

Examples
--------
>>> from buvc.comms.bus import InMemoryBus
>>> from buvc.comms.messages import Control
>>> bus = InMemoryBus()
>>> me, peer = bus.endpoint("me"), bus.endpoint("echo")
>>> me.publish(Control("kill"))
>>> echo(peer, lifetime=1.0), me.poll()
(1, [Control(kind='kill', id=-1, stamp=0.0)])
"""

from __future__ import annotations

import os
import time

from .messages import Control
from .transport import Transport

__all__ = ["echo"]


def echo(
    transport: Transport,
    *,
    count: int | None = None,
    lifetime: float = 30.0,
    parent_pid: int | None = None,
) -> int:
    """Publish back every message ``transport`` receives; return how many were echoed.

    Stops after ``count`` messages, after ``lifetime`` seconds, when a ``Control('kill')``
    arrives (it is echoed first, as an acknowledgement), or when the process whose pid is
    ``parent_pid`` is no longer this process's parent (it died), so an echo never outlives
    the test or benchmark that started it.
    """
    deadline = time.monotonic() + lifetime
    echoed = 0
    while time.monotonic() < deadline:
        if parent_pid is not None and os.getppid() != parent_pid:
            break
        if not transport.wait(0.1):
            continue
        for msg in transport.poll():
            transport.publish(msg)
            echoed += 1
            if (isinstance(msg, Control) and msg.kind == "kill") or echoed == count:
                return echoed
    return echoed
