"""Shared options: the runtime's flag values (``--kill I@T``, ``--join X,Y@T``, ``--delay
S|LO:HI``) and ``--distro`` of the commands that speak ROS 2 types.

The parsers are shared by ``buvc swarm``, ``buvc agent`` and the world process
(:mod:`buvc.cli._world`); each raises :class:`ValueError` with the expected form, and the
callers turn it into one ``error:`` line and exit status 2. :func:`add_distro_argument`
is shared by ``buvc ros``, ``buvc turtlebot``, ``buvc agent --ros`` and ``buvc watchdog``.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Mapping

from ..ros2.msgdefs import DEFAULT_DISTRO, DISTROS


def add_distro_argument(p: argparse.ArgumentParser | argparse._ArgumentGroup) -> None:
    """Add ``--distro jazzy|humble``: the robots' ROS 2 distro (default jazzy).

    It sets the message definitions, the type hashes announced in USER_DATA (Jazzy only,
    as its rmw does), the GID size of ``ros_discovery_info`` and the bag format.

    >>> p = argparse.ArgumentParser()
    >>> add_distro_argument(p)
    >>> p.parse_args([]).distro, p.parse_args(["--distro", "humble"]).distro
    ('jazzy', 'humble')
    """
    p.add_argument(
        "--distro",
        choices=DISTROS,
        default=DEFAULT_DISTRO,
        help=f"the robots' ROS 2 distro: message definitions, type hashes, GID size and bag "
        f"format (default {DEFAULT_DISTRO})",
    )


def parse_kill(text: str) -> tuple[int, float]:
    """``"I@T"``: robot ``I`` crashes at time ``T`` seconds (world clock).

    >>> parse_kill("3@2.5")
    (3, 2.5)
    """
    who, sep, when = str(text).partition("@")
    try:
        i, t = int(who), float(when)
    except ValueError:
        i, t = -1, -1.0
    if not sep or i < 0 or not (math.isfinite(t) and t >= 0):
        raise ValueError(f"a kill is I@T (robot id >= 0, time >= 0 s), got {text!r}")
    return i, t


def parse_join(text: str) -> tuple[tuple[float, float], float]:
    """``"X,Y@T"``: a new robot appears at ``(X, Y)`` at time ``T`` seconds.

    >>> parse_join("1.5,2@3")
    ((1.5, 2.0), 3.0)
    """
    where, sep, when = str(text).partition("@")
    try:
        x, y = (float(v) for v in where.split(","))
        t = float(when)
    except ValueError:
        x = y = t = math.nan
    if not sep or not all(math.isfinite(v) for v in (x, y, t)) or t < 0:
        raise ValueError(f"a join is X,Y@T (a point, time >= 0 s), got {text!r}")
    return (x, y), t


def parse_delay(text: str | float | Mapping | None) -> tuple[float, float]:
    """``"S"`` or ``"LO:HI"`` (seconds) as a ``(lo, hi)`` range.

    >>> parse_delay("0.1:0.3")
    (0.1, 0.3)
    """
    if text is None:
        return (0.0, 0.0)
    parts = str(text).split(":")
    try:
        lo, hi = (float(parts[0]), float(parts[-1])) if len(parts) <= 2 else (None, None)
    except ValueError:
        lo = hi = None
    if lo is None or hi is None or not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo <= hi):
        raise ValueError(f"a delay is S or LO:HI seconds with 0 <= LO <= HI, got {text!r}")
    return (lo, hi)
