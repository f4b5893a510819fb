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
