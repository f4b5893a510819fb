"""The result of partitioning the free space among the robots."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

__all__ = ["Partition"]


@dataclass(frozen=True, eq=False)
class Partition:
    """Every robot's cell with its integrals.

    Both engines (:class:`buvc.engines.protocol.Engine`) fill every field with the same
    meaning, except the three marked as one engine's extra.

    Attributes
    ----------
    engine
        ``"grid"`` or ``"exact"``: which engine made it.
    positions
        ``(n, 2)`` the generators.
    areas, masses, costs
        ``(n,)``: ``|v_i|``, ``m_i = int rho``, ``f_i = int rho |q - p_i|^2``.
    centroids
        ``(n, 2)``: ``c_i`` (``p_i`` where ``m_i = 0``).
    neighbors
        For each robot, the robots whose pairwise constraint forms an edge of its
        convex (pre-obstacle) cell that reaches into its range disc, sorted.
    polygons
        For each robot, the convex pre-obstacle cell as a counter-clockwise
        ``(k, 2)`` vertex array: the half-planes cut from the region's
        bounding box. The range disc (``ranges``) is not part of it.
    ranges
        ``(n,)`` cell-range radius ``rho_i`` of each robot (``inf``: unlimited);
        ``None`` only in a partition built by hand.
    geometries
        Exact engine's extra: each cell as a shapely geometry (after obstacles,
        range disc and visibility).
    labels
        Grid engine's extra, on request: ``(ny, nx)`` int raster, robot index or -1.
    extent
        Grid engine's extra: ``(xmin, xmax, ymin, ymax)`` of ``labels``.
    """

    engine: str
    positions: np.ndarray
    areas: np.ndarray
    masses: np.ndarray
    centroids: np.ndarray
    costs: np.ndarray
    neighbors: Sequence[tuple[int, ...]]
    polygons: Sequence[np.ndarray] = ()
    geometries: tuple | None = None
    labels: np.ndarray | None = None
    extent: tuple[float, float, float, float] | None = field(default=None)
    ranges: np.ndarray | None = None

    @property
    def n(self) -> int:
        return len(self.positions)

    @property
    def cost(self) -> float:
        """The coverage cost F(P) = sum of the cells' costs (paper Eq. 2)."""
        return float(np.sum(self.costs))

    @property
    def position_errors(self) -> np.ndarray:
        """``e_i = |p_i - c_i|``."""
        return np.hypot(*(self.positions - self.centroids).T)

    def to_dict(self) -> dict:
        """The JSON form of ``buvc cells --json`` (docs/scenarios.md)."""
        return {
            "engine": self.engine,
            "cost": self.cost,
            "robots": [
                {
                    "id": i,
                    "position": [float(v) for v in self.positions[i]],
                    "area": float(self.areas[i]),
                    "mass": float(self.masses[i]),
                    "centroid": [float(v) for v in self.centroids[i]],
                    "cost": float(self.costs[i]),
                    "neighbors": [int(j) for j in self.neighbors[i]],
                }
                for i in range(self.n)
            ],
        }
