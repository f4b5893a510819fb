"""Typed errors raised for user mistakes (bad scenario files, bad arguments).

The CLI turns every :class:`BuvcError` into one line on stderr and exit status 2.
"""

from __future__ import annotations

import os

__all__ = [
    "BuvcError",
    "ContractError",
    "MapError",
    "MonteCarloError",
    "OutputError",
    "PartitionError",
    "ResourceError",
    "ScenarioError",
]


class BuvcError(Exception):
    """Base class of every error that is the user's to fix."""


class ScenarioError(BuvcError, ValueError):
    """A scenario file or override is invalid.

    Parameters
    ----------
    message
        What is wrong.
    source
        The file (or ``"<override>"``) the value came from, if known.
    key
        The dotted key path of the offending value, e.g. ``"robots.positions[3]"``.
    """

    def __init__(self, message: str, source: str | None = None, key: str | None = None):
        self.message = message
        self.source = source
        self.key = key
        super().__init__(self.__str__())

    def __str__(self) -> str:
        where = ": ".join(p for p in (self.source, self.key) if p)
        return f"{where}: {self.message}" if where else self.message


class MapError(BuvcError, ValueError):
    """A map file (nav2 map_server YAML and image) is invalid or unusable.

    Parameters
    ----------
    message
        What is wrong.
    path
        The file concerned, if known.
    """

    def __init__(self, message: str, path: str | os.PathLike[str] | None = None) -> None:
        self.message = message
        self.path = None if path is None else str(path)
        super().__init__(self.__str__())

    def __str__(self) -> str:
        return f"{self.path}: {self.message}" if self.path else self.message


class OutputError(BuvcError):
    """An output file or folder cannot be written (checked before a run starts)."""


class ResourceError(BuvcError):
    """A computation would need more memory (or work) than this machine can give."""


class ContractError(BuvcError):
    """An engine or a transport does not keep its protocol.

    Raised by the conformance checks :func:`buvc.engines.protocol.check_engine` and
    :func:`buvc.comms.transport.check_transport`, naming the first broken rule.
    """


class PartitionError(BuvcError):
    """A partition failed its self-check (cells overlap, or leave out free space).

    Parameters
    ----------
    message
        What is wrong, with the numbers.
    robots
        The robots whose cells are at fault.
    """

    def __init__(self, message: str, robots: tuple[int, ...] = ()):
        self.robots = tuple(int(i) for i in robots)
        super().__init__(message)


class MonteCarloError(BuvcError):
    """A campaign that cannot run (crowded starts, a mismatched resume, a bad scheduler)."""
