"""A whole experiment as frozen dataclasses (what a scenario YAML file describes).

Loading and validation live in :mod:`buvc.config.load`; this module only holds the
values and their defaults.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from buvc.config.cell_kinds import CellKind, cell_kind
from buvc.world.density import ConstantDensity, Density
from buvc.world.environment import Environment
from buvc.world.localization import LocalizationSettings, robust_margins
from buvc.world.robots import Robots

__all__ = [
    "CONTROLLER_TYPES",
    "CellSettings",
    "ControllerSettings",
    "OBSTACLE_STRATEGIES",
    "STOP_RULES",
    "Scenario",
    "StopSettings",
]

CONTROLLER_TYPES = ("lloyd", "single_integrator", "double_integrator", "unicycle")
OBSTACLE_STRATEGIES = ("paper", "paper-body", "project")
STOP_RULES = ("target", "paper")


@dataclass(frozen=True)
class CellSettings:
    """How cells are built (docs/method.md, "Cells, weights and buffers" and "Range").

    ``communication_range=None`` means all-to-all. ``cell_range=None`` means the
    safe default ``r_c / 2 - r_i`` when a communication range is set, and no
    range disk otherwise. ``localization`` is the scenario's error model (the
    :class:`Scenario` keeps it in step); only the ``robust`` kind uses it, to
    grow every radius by the robot's error margin.
    """

    kind: str = "buvc"
    communication_range: float | None = None
    cell_range: float | None = None
    visibility: bool = False
    localization: LocalizationSettings = field(default_factory=LocalizationSettings)

    def __post_init__(self) -> None:
        cell_kind(self.kind)  # an unknown kind is refused here, not computed as another

    @property
    def rules(self) -> CellKind:
        """What this kind puts into the cells (:mod:`buvc.config.cell_kinds`).

        >>> CellSettings(kind="robust").rules.margins
        True
        """
        return cell_kind(self.kind)

    def effective_radii(self, robots: Robots) -> np.ndarray:
        """Radii used in the cell formula (zero when the kind takes no radii).

        With margins (``robust``): ``r_i`` plus the pair margin of
        :func:`buvc.world.localization.robust_margins`.
        """
        rules = self.rules
        if not rules.radii:
            return np.zeros(robots.n)
        if rules.margins:
            return np.asarray(robots.radii) + self._margins(robots)[0]
        return np.asarray(robots.radii)

    def safety_radii(self, robots: Robots) -> np.ndarray:
        """Radii that steps and targets keep from walls (with margins: plus the wall margin)."""
        if self.rules.margins:
            return np.asarray(robots.radii) + self._margins(robots)[1]
        return np.asarray(robots.radii)

    def _margins(self, robots: Robots) -> tuple[np.ndarray, np.ndarray]:
        return robust_margins(self.localization, robots.uncertainties)

    def effective_uncertainties(self, robots: Robots) -> np.ndarray:
        """Uncertainties used in the cell formula (zero unless the kind takes them:
        ``buvc``, ``robust``)."""
        if self.rules.uncertainties:
            return np.asarray(robots.uncertainties)
        return np.zeros(robots.n)

    def link_ranges(self, robots: Robots) -> float | np.ndarray | None:
        """The communication range: per robot ``(n,)`` when the robots carry their
        own ``r_c,i``, else the one ``communication_range`` (``None``: all-to-all).

        Robots ``i`` and ``j`` are neighbours iff ``|p_i - p_j| <= min(r_c,i, r_c,j)``:
        each must hear the other (docs/method.md, Range).
        """
        rc = robots.communication_ranges
        if rc is None:
            return self.communication_range
        fill = np.inf if self.communication_range is None else float(self.communication_range)
        return np.where(np.isnan(rc), fill, rc)

    def ranges(self, robots: Robots) -> np.ndarray | None:
        """Per-robot cell range rho_i, or ``None`` when cells are unlimited.

        The safe default is ``r_c/2 - r_i``; with per-robot ranges ``r_c`` is the
        team's smallest, so that ``rho_i + rho_j <= min(r_c,i, r_c,j) - r_i - r_j``
        for every pair (docs/method.md, Range).
        """
        if self.cell_range is not None:
            return np.full(robots.n, float(self.cell_range))
        rc = self.link_ranges(robots)
        if rc is None:
            return None
        smallest = float(np.min(rc))
        if not np.isfinite(smallest):
            return None
        radii = self.effective_radii(robots) if self.rules.margins else robots.radii
        return np.maximum(smallest / 2.0 - np.asarray(radii), 0.0)


@dataclass(frozen=True)
class ControllerSettings:
    type: str = "double_integrator"
    kp: float = 1.0
    kd: float = 1.0
    k: float = 1.0
    dt: float = 0.1
    max_speed: float = 1.0
    max_accel: float | None = None
    max_turn_rate: float = 2.84


@dataclass(frozen=True)
class StopSettings:
    """When a run has converged (docs/method.md, Stop rule).

    ``rule="target"``: the mean distance to the pursued targets stays below
    ``tolerance`` for a few iterations while the cost has stopped falling.
    ``rule="paper"``: Algorithm 1's loop test, every robot's distance to its
    true centroid below ``tolerance`` while the cost has stopped falling.
    """

    tolerance: float = 1.0e-3
    max_iterations: int = 500
    rule: str = "target"


@dataclass(frozen=True)
class Scenario:
    """Everything needed to reproduce one coverage experiment."""

    name: str
    environment: Environment
    robots: Robots
    density: Density = field(default_factory=ConstantDensity)
    cells: CellSettings = field(default_factory=CellSettings)
    resolution: float = 0.005
    controller: ControllerSettings = field(default_factory=ControllerSettings)
    obstacle_strategy: str = "project"
    obstacle_step: float | None = None  # Algorithm 1's delta; None: 5 % of the region
    description: str = ""
    stop: StopSettings = field(default_factory=StopSettings)
    seed: int = 0
    source: str | None = None
    localization: LocalizationSettings = field(default_factory=LocalizationSettings)

    def __post_init__(self) -> None:
        # The cells carry the error model the robust kind needs: keep them in step.
        if self.cells.localization != self.localization:
            object.__setattr__(self, "cells", replace(self.cells, localization=self.localization))

    def replace(self, **changes: Any) -> Scenario:
        """A copy with some fields changed (see :func:`dataclasses.replace`)."""
        return replace(self, **changes)
