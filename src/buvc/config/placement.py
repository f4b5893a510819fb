"""Where a scenario's robots start, checked: every disc in the free space, no two overlapping.

:func:`check_placement` is one of :mod:`buvc.config.load`'s checks (its errors name the
file, key and line through the :class:`~buvc.config.checks.Ctx`). The overlap
search keeps memory O(n) for any placement: a large team, or a pile of robots on
one point, is checked without listing the n^2 pairs.

Examples
--------
>>> first_overlap(np.array([[0.0, 0.0], [1.0, 0.0], [1.5, 0.0]]), np.full(3, 0.3))
(1, 2, 0.5)
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import shapely

from buvc.config.checks import Ctx
from buvc.world.environment import Circle, Environment
from buvc.world.robots import Robots

__all__ = ["TOL", "check_placement", "first_overlap"]

TOL = 1e-9  # a distance this small is a touch, not a gap


def check_placement(ctx: Ctx, env: Environment, robots: Robots, keys: Sequence[str]) -> None:
    """Each robot's disc lies in the free space, and no two robots overlap."""
    pts = robots.positions
    xs, ys = pts[:, 0], pts[:, 1]
    region = env.region.to_shapely()
    inside = shapely.intersects_xy(region, xs, ys)
    problems: list[list[str]] = [[] for _ in pts]
    for i in np.flatnonzero(~inside).tolist():
        problems[i].append("is outside the region")
    edge = shapely.distance(region.boundary, shapely.points(pts))
    for i in np.flatnonzero(inside & (edge < robots.radii - TOL)).tolist():
        problems[i].append(
            f"overlaps the region's boundary (clearance {edge[i]:.4g} < radius {robots.radii[i]:g})"
        )
    for k, obst in enumerate(env.obstacles):
        if isinstance(obst, Circle):
            gap = np.hypot(xs - obst.center[0], ys - obst.center[1]) - obst.radius
            within = gap < 0
        else:
            geom = obst.to_shapely()
            within = shapely.contains_xy(geom, xs, ys)
            gap = shapely.distance(geom.boundary, shapely.points(pts))
        for i in np.flatnonzero(within).tolist():
            problems[i].append(f"is inside obstacles[{k}]")
        for i in np.flatnonzero(~within & (gap < robots.radii - TOL)).tolist():
            problems[i].append(
                f"overlaps obstacles[{k}] (clearance {gap[i]:.4g} < radius {robots.radii[i]:g})"
            )
    for i, found in enumerate(problems):
        if found:
            raise ctx.error(keys[i], f"robot {i} at {_where(pts[i])} {found[0]}")
    pair = first_overlap(pts, robots.radii)
    if pair is not None:
        i, j, dist = pair
        if dist <= TOL:
            msg = f"robots {i} and {j} are both at {_where(pts[i])}"
        else:
            msg = (
                f"robots {i} and {j} overlap: distance {dist:.4g} < r_{i} + r_{j} = "
                f"{robots.radii[i] + robots.radii[j]:.4g}"
            )
        raise ctx.error(keys[i], f"{msg} (see {keys[j]})", related=(keys[j],))


def first_overlap(pts: np.ndarray, radii: np.ndarray) -> tuple[int, int, float] | None:
    """The first pair ``(i, j, distance)``, ``i < j``, closer than ``r_i + r_j`` or coincident.

    Memory stays O(n) for any placement: big teams are searched with a k-d
    tree, nearest neighbours first (which finds coincident robots without
    listing the n^2 pairs of a pile), then in chunks of bounded size.
    """
    n = len(pts)
    if n <= 2000:
        ii, jj = np.triu_indices(n, 1)
        return _overlapping(pts, radii, ii, jj)
    from scipy.spatial import cKDTree

    # Exact duplicates first: a k-d tree cannot split a pile of equal points.
    _, first, inverse = np.unique(pts, axis=0, return_index=True, return_inverse=True)
    twin = np.flatnonzero(first[inverse.ravel()] != np.arange(n))
    if len(twin):
        j = int(twin[0])
        i = int(first[inverse.ravel()[j]])
        return i, j, 0.0
    tree = cKDTree(pts)
    dist, idx = tree.query(pts, k=2)
    found = _overlapping(pts, radii, np.arange(n), idx[:, 1])
    if found is not None or radii.max() <= 0:
        return found
    reach = radii + radii.max()
    counts = tree.query_ball_point(pts, reach, return_length=True)
    start = 0
    while start < n:  # chunks of about a million candidate pairs
        stop = start + max(1, int(np.searchsorted(np.cumsum(counts[start:]), 10**6)))
        lists = tree.query_ball_point(pts[start:stop], reach[start:stop])
        ii = np.repeat(np.arange(start, stop), [len(c) for c in lists])
        jj = np.fromiter((j for c in lists for j in c), int, len(ii))
        found = _overlapping(pts, radii, ii, jj)
        if found is not None:
            return found
        start = stop
    return None


def _overlapping(
    pts: np.ndarray, radii: np.ndarray, ii: np.ndarray, jj: np.ndarray
) -> tuple[int, int, float] | None:
    """The first candidate pair (ordered ``i < j``) that overlaps or coincides."""
    keep = ii != jj
    ii, jj = np.minimum(ii, jj)[keep], np.maximum(ii, jj)[keep]
    if not len(ii):
        return None
    d = np.hypot(*(pts[ii] - pts[jj]).T)
    bad = np.flatnonzero((d < radii[ii] + radii[jj] - TOL) | (d <= TOL))
    if not len(bad):
        return None
    k = bad[np.lexsort((jj[bad], ii[bad]))[0]]
    return int(ii[k]), int(jj[k]), float(d[k])


def _where(p: Sequence[float] | np.ndarray) -> str:
    return f"({p[0]:g}, {p[1]:g})"
