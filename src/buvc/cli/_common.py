"""Arguments and helpers shared by the ``buvc`` commands."""

from __future__ import annotations

import argparse
import math

from ..scenario import Scenario


def add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    """Add ``SCENARIO`` and ``--set KEY=VALUE`` to a command's parser."""
    parser.add_argument(
        "scenario", metavar="SCENARIO",
        help="a scenario YAML file or the name of a built-in scenario (buvc scenarios)",
    )
    parser.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
        help="override a scenario value, parsed as YAML (e.g. cells.kind=voronoi); repeatable",
    )


def load_scenario(args: argparse.Namespace) -> Scenario:
    """The scenario named by ``args.scenario`` with ``args.overrides`` applied.

    Errors caused by an override name ``--set`` as their source.
    """
    from .. import config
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


def add_record_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--record FILE.mcap`` (an MCAP file with ROS 2 schemas, docs/robots.md)."""
    parser.add_argument("--record", metavar="FILE.mcap",
                        help="record poses, commands, cells, the map and the metrics as MCAP "
                        "(ROS 2 schemas: Foxglove, ros2 bag)")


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
