"""One entry point to partition a scenario with either engine."""

from __future__ import annotations

from .errors import BuvcError
from .partition import Partition
from .robots import Robots
from .scenario import Scenario

ENGINES = ("grid", "exact")


def make_engine(scenario: Scenario, engine: str = "grid", resolution: float | None = None):
    """Build (with its one-time set-up) the engine for a scenario's world.

    Parameters
    ----------
    scenario
        The experiment; its environment and density are used.
    engine
        ``"grid"`` or ``"exact"``.
    resolution
        Grid spacing for the grid engine (default: the scenario's).
    """
    if engine == "grid":
        from .grid import GridEngine

        h = scenario.resolution if resolution is None else resolution
        return GridEngine.build(scenario.environment, scenario.density, h)
    if engine == "exact":
        from .exact import ExactEngine

        return ExactEngine(scenario.environment, scenario.density)
    raise BuvcError(f"unknown engine {engine!r}; choose one of {', '.join(ENGINES)}")


def compute_partition(
    scenario: Scenario,
    engine: str = "grid",
    resolution: float | None = None,
    robots: Robots | None = None,
    labels: bool = False,
) -> Partition:
    """The cells of ``robots`` (default: the scenario's) in the scenario's world."""
    eng = make_engine(scenario, engine, resolution)
    team = scenario.robots if robots is None else robots
    if engine == "grid":
        return eng.partition(team, scenario.cells, labels=labels)
    return eng.partition(team, scenario.cells)
