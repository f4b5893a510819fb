"""Safety and coverage metrics of a team configuration."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from .environment import Environment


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


def coverage_cost(engine, robots, cells, partition=None) -> float:
    """The team's locational cost over the *whole* free space.

    Every free point is charged to its nearest robot, at ``|q - p_i|^2`` capped
    at ``rho_i^2`` when cells have a range ``rho_i`` (the limited-range cost of
    Cortes, Martinez and Bullo 2005); without a range it is the plain Voronoi
    cost. Unlike the cost summed over BUVC cells (which leave out buffers and
    points beyond every range), it cannot fall by covering less.

    It costs one Voronoi partition (grid prefix sums over each cell's rows, no
    pass over the whole grid); the range-capped part reuses the same cells. When
    ``partition`` (the grid engine's, at ``robots``' positions) already is that
    Voronoi partition -- plain Voronoi cells, all-to-all, no range, no visibility --
    its cost is the answer and nothing is recomputed.
    """
    from dataclasses import replace

    from .cells import CellPolygons, convex_cells
    from .grid import cell_integrals

    ranges = cells.ranges(robots)
    p = robots.positions
    if (partition is not None and getattr(partition, "engine", None) == "grid"
            and cells.kind == "voronoi" and cells.communication_range is None
            and ranges is None and not cells.visibility
            and np.array_equal(partition.positions, p)):
        return partition.cost
    # The partition's Delaunay triangulation, when it has one of these positions.
    table = None
    if partition is not None and isinstance(partition.polygons, CellPolygons) \
            and np.array_equal(partition.positions, p):
        table = partition.polygons.cells.delaunay
    voronoi = convex_cells(p, 0.0, 0.0, engine.environment.bounds, delaunay=table)
    whole, _ = engine.integrate(voronoi, False, False)
    _, mass, _, cost = cell_integrals(whole, p, engine.h, engine.origin)
    if ranges is None:
        return float(cost.sum())
    # The same Voronoi polygons: a cell range only limits the integration.
    near, _ = engine.integrate(replace(voronoi, ranges=np.asarray(ranges, float)), False, False)
    _, near_mass, _, near_cost = cell_integrals(near, p, engine.h, engine.origin)
    return float((near_cost + ranges**2 * (mass - near_mass)).sum())
