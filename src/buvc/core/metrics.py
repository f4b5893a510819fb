"""Safety and coverage metrics of a team configuration."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from buvc.world.environment import Environment

if TYPE_CHECKING:
    from buvc.config.scenario import CellSettings
    from buvc.engines.partition import Partition
    from buvc.engines.protocol import Engine
    from buvc.world.robots import Robots

__all__ = ["clearances", "coverage_cost", "min_pair_gap"]


def min_pair_gap(positions: np.ndarray, radii: np.ndarray) -> float:
    """Smallest ``|p_i - p_j| - r_i - r_j`` over all pairs (``inf`` for one robot).

    Examples
    --------
    >>> round(min_pair_gap(np.array([[0, 0], [1, 0], [3, 0]]), np.array([0.2, 0.2, 0.2])), 9)
    0.6
    """
    p = np.asarray(positions, float)
    r = np.asarray(radii, float)
    n = len(p)
    if n < 2:
        return float("inf")
    if n <= 64:
        d = np.hypot(*(p[:, None] - p[None]).transpose(2, 0, 1)) - r[:, None] - r[None]
        return float(d[np.triu_indices(n, 1)].min())
    from scipy.spatial import cKDTree  # only for large teams: a slow import

    tree = cKDTree(p)
    dist, idx = tree.query(p, k=2)
    first = float((dist[:, 1] - r - r[idx[:, 1]]).min())
    # Any pair with a smaller gap is closer than first + 2 r_max.
    pairs = tree.query_pairs(first + 2 * float(r.max()) + 1e-12, output_type="ndarray")
    if not len(pairs):
        return first
    i, j = pairs.T
    return float(min(first, (np.hypot(*(p[i] - p[j]).T) - r[i] - r[j]).min()))


def clearances(positions: np.ndarray, radii: np.ndarray, env: Environment) -> np.ndarray:
    """Each robot's distance to the nearest obstacle or region edge, minus its radius."""
    return env.clearance(positions) - np.asarray(radii, float)


def coverage_cost(
    engine: Engine, robots: Robots, cells: CellSettings, partition: Partition | None = None
) -> float:
    """The team's locational cost over the *whole* free space, with either engine.

    Every free point is charged to its nearest robot, at ``|q - p_i|^2`` capped
    at ``rho_i^2`` when cells have a range ``rho_i`` (the limited-range cost of
    Cortes, Martinez and Bullo 2005); without a range it is the plain Voronoi
    cost. Unlike the cost summed over BUVC cells (which leave out buffers and
    points beyond every range), it cannot fall by covering less
    (docs/method.md, "Cells, weights and buffers"). Each engine integrates it
    its own way (:meth:`buvc.engines.protocol.Engine.coverage_cost`); ``partition``, the
    engine's own partition at ``robots``' positions, lets it reuse work.
    """
    return float(engine.coverage_cost(robots, cells, partition))
