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

import importlib
from typing import TYPE_CHECKING, Any

# The public names, each from the module that defines it. They are imported on first
# use (PEP 562), so `buvc <command>` can install its Ctrl-C handling before numpy,
# scipy and shapely load: an early Ctrl-C is one line, not an import's traceback.
_LAZY = {
    "builtin_names": ("buvc.config.builtins", "builtin_names"),
    "load": ("buvc.config.load", "load"),
    "CellSettings": ("buvc.config.scenario", "CellSettings"),
    "ControllerSettings": ("buvc.config.scenario", "ControllerSettings"),
    "Scenario": ("buvc.config.scenario", "Scenario"),
    "StopSettings": ("buvc.config.scenario", "StopSettings"),
    "RunResult": ("buvc.core.result", "RunResult"),
    "Partition": ("buvc.engines.partition", "Partition"),
    "partition": ("buvc.engines.protocol", "compute_partition"),
    "make_engine": ("buvc.engines.protocol", "make_engine"),
    "ArrayDensity": ("buvc.world.density", "ArrayDensity"),
    "ConstantDensity": ("buvc.world.density", "ConstantDensity"),
    "GaussianDensity": ("buvc.world.density", "GaussianDensity"),
    "LinearDensity": ("buvc.world.density", "LinearDensity"),
    "MixtureDensity": ("buvc.world.density", "MixtureDensity"),
    "Circle": ("buvc.world.environment", "Circle"),
    "Environment": ("buvc.world.environment", "Environment"),
    "Polygon": ("buvc.world.environment", "Polygon"),
    "Robots": ("buvc.world.robots", "Robots"),
    "BuvcError": ("buvc.errors", "BuvcError"),
    "ScenarioError": ("buvc.errors", "ScenarioError"),
    "run": ("buvc.sim", "run"),
}

if TYPE_CHECKING:  # what type checkers and IDEs see
    from buvc.config.builtins import builtin_names
    from buvc.config.load import load
    from buvc.config.scenario import CellSettings, ControllerSettings, Scenario, StopSettings
    from buvc.core.result import RunResult
    from buvc.engines.partition import Partition
    from buvc.engines.protocol import compute_partition as partition
    from buvc.engines.protocol import make_engine
    from buvc.errors import BuvcError, ScenarioError
    from buvc.sim import run
    from buvc.world.density import (
        ArrayDensity,
        ConstantDensity,
        GaussianDensity,
        LinearDensity,
        MixtureDensity,
    )
    from buvc.world.environment import Circle, Environment, Polygon
    from buvc.world.robots import Robots


def __getattr__(name: str) -> Any:
    """A public name, imported from its module on first use (and kept)."""
    where = _LAZY.get(name)
    if where is None:
        raise AttributeError(f"module 'buvc' has no attribute {name!r}")
    value = getattr(importlib.import_module(where[0]), where[1])
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])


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
