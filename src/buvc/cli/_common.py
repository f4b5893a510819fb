"""Arguments and helpers shared by the ``buvc`` commands."""

from __future__ import annotations

import argparse
import math

from buvc.config.scenario import Scenario


def add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``SCENARIO`` and ``--set KEY=VALUE`` to a command's parser."""
    parser.add_argument(
        "scenario",
        metavar="SCENARIO",
        help="a scenario YAML file or the name of a built-in scenario (buvc scenarios)",
    )
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scenario value, parsed as YAML (e.g. cells.kind=voronoi); repeatable",
    )


def load_scenario(args: argparse.Namespace) -> Scenario:
    """The scenario named by ``args.scenario`` with ``args.overrides`` applied.

    Errors caused by an override name ``--set`` as their source.
    """
    from buvc.config import load as config

    from ..errors import ScenarioError

    try:
        return config.load(args.scenario, args.overrides)
    except ScenarioError as e:
        if e.source != config.OVERRIDE:
            raise
        raise ScenarioError(e.message, source="--set", key=e.key) from None


def positive_float(text: str) -> float:
    """An ``argparse`` type: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return value


def foxglove_address(text: str) -> tuple[str, int]:
    """An ``argparse`` type: ``[HOST:]PORT`` (host default 127.0.0.1)."""
    from ..live import parse_address

    try:
        return parse_address(text)
    except ValueError as e:
        raise argparse.ArgumentTypeError(str(e)) from None


def add_foxglove_argument(parser: argparse.ArgumentParser, realtime: bool = False) -> None:
    """Add ``--foxglove [HOST:]PORT`` (the live view, docs/robots.md) and, for commands
    that run as fast as they can, ``--realtime``."""
    parser.add_argument(
        "--foxglove",
        type=foxglove_address,
        metavar="[HOST:]PORT",
        help="serve a live view to Foxglove (foxglove.websocket.v1) on HOST:PORT "
        "(HOST default 127.0.0.1; needs buvc[live])",
    )
    if realtime:
        parser.add_argument(
            "--realtime",
            action="store_true",
            help="with --foxglove: pace iterations at the controller's dt of wall time",
        )


def add_record_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--record FILE.mcap`` (an MCAP file with ROS 2 schemas, docs/robots.md)."""
    parser.add_argument(
        "--record",
        metavar="FILE.mcap",
        help="record poses, commands, cells, the map and the metrics as MCAP "
        "(ROS 2 schemas: Foxglove, ros2 bag)",
    )


def check_record_path(path: str | None):
    """``--record``'s path, checked before the run: its folder must exist; needs ``mcap``."""
    from pathlib import Path

    from . import UsageError

    if path is None:
        return None
    out = Path(path)
    if not out.parent.is_dir():
        raise UsageError(f"--record: folder {str(out.parent)!r} does not exist")
    if out.is_dir():
        raise UsageError(f"--record: {path!r} is a folder")
    try:
        import mcap.writer  # noqa: F401
    except ImportError:
        raise UsageError("--record needs the mcap package (pip install buvc[ros])") from None
    return out


def whole_number(minimum: int):
    """An ``argparse`` type: an integer ``>= minimum``.

    >>> whole_number(1)("3")
    3
    >>> whole_number(0)("-1")
    Traceback (most recent call last):
    argparse.ArgumentTypeError: must be >= 0, got -1
    """

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
        if value < minimum:
            raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
        return value

    parse.__name__ = f"whole number >= {minimum}"
    return parse


def add_dds_arguments(parser: argparse.ArgumentParser, domain_default: str) -> None:
    """Add ``--local``, ``--config`` and ``--domain`` (the DDS network of a command).

    ``domain_default`` completes the help of ``--domain`` ("default: ...").
    """
    parser.add_argument(
        "--local", action="store_true", help="loopback only (the packaged cyclonedds-local.xml)"
    )
    parser.add_argument(
        "--config",
        default=None,
        metavar="robots|PATH",
        help="Cyclone DDS configuration when not --local (default: Cyclone's)",
    )
    parser.add_argument(
        "--domain",
        type=int,
        default=None,
        metavar="D",
        help=f"DDS domain id 0..231 (default: {domain_default})",
    )


def domain_from_args(args: argparse.Namespace) -> int:
    """``--domain``, else ``ROS_DOMAIN_ID``, else 0 (ROS 2's default)."""
    import os

    from ..comms.dds import MAX_DOMAIN_ID
    from . import UsageError

    raw = args.domain if args.domain is not None else os.environ.get("ROS_DOMAIN_ID", "0")
    try:
        domain = int(raw)
    except ValueError:
        raise UsageError(f"--domain/ROS_DOMAIN_ID: not an integer: {raw!r}") from None
    if not 0 <= domain <= MAX_DOMAIN_ID:
        raise UsageError(f"--domain: must be in 0..{MAX_DOMAIN_ID}, got {domain}")
    return domain


def stop_on_signals():
    """Make SIGINT and SIGTERM ask a long-running loop to stop; return the question.

    The loop polls the returned function and ends at its next iteration (robots
    are sent zero velocity there), instead of being torn down mid-message.
    """
    import signal

    stop = {"now": False}

    def _stop(signum, frame) -> None:
        stop["now"] = True

    signal.signal(signal.SIGTERM, _stop)
    signal.signal(signal.SIGINT, _stop)
    return lambda: stop["now"]
