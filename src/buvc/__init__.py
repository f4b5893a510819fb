"""buvc: safe multi-robot coverage control with buffered uncertain Voronoi cells.

The method is the buffered uncertain Voronoi cell (BUVC) of Cao et al.,
"Distributed Weighted Coverage for Multi-Robot Systems in Non-Convex
Environment", Appl. Sci. 2023, 13, 8530.

Examples
--------
>>> import buvc
>>> scenario = buvc.load("paper-2", ["stop.max_iterations=5"])
>>> result = buvc.run(scenario, seed=0)
>>> result.iterations
5
>>> cells = buvc.partition(scenario)
>>> len(cells.areas)
9
"""

from __future__ import annotations

from buvc.config.builtins import builtin_names
from buvc.config.load import load
from buvc.config.scenario import CellSettings, ControllerSettings, Scenario, StopSettings
from buvc.core.result import RunResult
from buvc.engines.partition import Partition
from buvc.engines.protocol import compute_partition as partition
from buvc.engines.protocol import make_engine
from buvc.world.density import (
    ArrayDensity,
    ConstantDensity,
    GaussianDensity,
    LinearDensity,
    MixtureDensity,
)
from buvc.world.environment import Circle, Environment, Polygon
from buvc.world.robots import Robots

from .errors import BuvcError, ScenarioError
from .sim import run

__all__ = [
    "ArrayDensity",
    "BuvcError",
    "CellSettings",
    "Circle",
    "ConstantDensity",
    "ControllerSettings",
    "Environment",
    "GaussianDensity",
    "LinearDensity",
    "MixtureDensity",
    "Partition",
    "Polygon",
    "Robots",
    "RunResult",
    "Scenario",
    "ScenarioError",
    "StopSettings",
    "builtin_names",
    "load",
    "make_engine",
    "partition",
    "run",
]
