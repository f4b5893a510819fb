"""The live view: a run watched in Foxglove while it runs (extra ``buvc[live]``).

``buvc run --foxglove [HOST:]PORT`` (and ``buvc swarm``, ``buvc ros``) serve the Foxglove
WebSocket protocol with the ``foxglove-sdk`` package (:mod:`buvc.live.server`); the
channels are :mod:`buvc.live.scene`'s, built from one :class:`~buvc.live.frame.Frame`
per iteration (docs/robots.md, "Live view").

Examples
--------
>>> parse_address("8765"), parse_address("0.0.0.0:9000"), parse_address("[::1]:7000")
(('127.0.0.1', 8765), ('0.0.0.0', 9000), ('::1', 7000))
"""

from __future__ import annotations

from buvc.errors import BuvcError

DEFAULT_PORT = 8765  # Foxglove's own default


def parse_address(text: str) -> tuple[str, int]:
    """``[HOST:]PORT`` as ``(host, port)``; the host defaults to 127.0.0.1 (loopback)."""
    host, sep, port = str(text).rpartition(":")
    host = host.strip("[]") if sep else "127.0.0.1"
    try:
        value = int(port)
    except ValueError:
        raise ValueError(f"expected [HOST:]PORT, got {text!r}") from None
    if not 0 <= value <= 65535 or (sep and not host):
        raise ValueError(f"expected [HOST:]PORT with a port in 0-65535, got {text!r}")
    return host, value


def open_view(scenario, address: tuple[str, int], realtime: bool = False, frames=None):
    """A started :class:`~buvc.live.server.LiveView` (one error line if foxglove-sdk
    is missing or the address cannot be served); ``frames``: the robots' ``/tf`` names."""
    try:
        from buvc.live.server import LiveView
    except ImportError as e:
        raise BuvcError(
            f"the live view needs foxglove-sdk (missing {e.name}): pip install 'buvc[live]'"
        ) from None
    host, port = address
    return LiveView(scenario, host=host, port=port, realtime=realtime, frames=frames)
