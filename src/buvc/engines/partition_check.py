"""The self-check of an exact partition: the cells tile the free space with their buffers.

For cells ``v_i`` of a free space ``F`` the buffers are ``B = F \\ (v_1 ∪ ... ∪ v_n)``
(the strips between neighbours, the points beyond every range, the shadows). Cells
are disjoint and lie in ``F`` exactly when

    sum_i |v_i| + |B| = |F|   and   |v_i ∩ v_j| = 0 for i != j,

The safety theorem makes two cells disjoint only for robots that do not overlap
and either are in communication range or have range discs that do not meet
(:func:`separated_pairs`); :func:`check_cells` tests the overlap of those pairs and,
when every pair is such, the sum. Both within a tolerance, with snap-rounded overlays
(docs/method.md, "Cells, weights and buffers"). A failure is a
:class:`~buvc.errors.PartitionError` naming the robots, never a wrong answer passed on.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
import shapely

from buvc.config.scenario import CellSettings
from buvc.errors import PartitionError
from buvc.world.robots import Robots

if TYPE_CHECKING:
    from shapely.geometry.base import BaseGeometry

__all__ = ["check_cells", "separated_pairs"]


def separated_pairs(robots: Robots, cells: CellSettings) -> np.ndarray:
    """``(n, n)``: whether the cells of robots ``i`` and ``j`` must be disjoint.

    They must when the robots are apart (``|p_i - p_j| >= r_i + r_j``, and not at the
    same point) and either hear each other (within both communication ranges) or have
    range discs that do not meet (``rho_i + rho_j <= |p_i - p_j|``); see
    docs/method.md, "Safety argument".
    """
    p = robots.positions
    d = np.hypot(*(p[:, None] - p[None]).transpose(2, 0, 1))
    r = np.asarray(cells.effective_radii(robots), float)
    apart = (d >= r[:, None] + r[None]) & (d > 0)
    link = cells.link_ranges(robots)  # neighbours hear each other: d <= min(r_c,i, r_c,j)
    rc = np.broadcast_to(np.inf if link is None else np.asarray(link, float), (robots.n,))
    ranges = cells.ranges(robots)
    rho = np.full(robots.n, np.inf) if ranges is None else np.asarray(ranges, float)
    out = apart & ((d <= np.minimum(rc[:, None], rc[None])) | (rho[:, None] + rho[None] <= d))
    np.fill_diagonal(out, False)
    return out


def check_cells(
    geometries: Sequence[BaseGeometry],
    areas: np.ndarray,
    free: BaseGeometry,
    tol: float,
    grid_size: float | None,
    separated: np.ndarray | None = None,
) -> None:
    """Raise :class:`~buvc.errors.PartitionError` unless the cells tile ``free`` with buffers.

    Parameters
    ----------
    geometries
        Each robot's cell (shapely).
    areas
        ``(n,)`` the areas the engine reports for them.
    free
        The free space ``F`` (shapely).
    tol
        Area tolerance of both tests.
    grid_size
        Snap-rounding grid of the overlays.
    separated
        ``(n, n)`` pairs whose cells must be disjoint (:func:`separated_pairs`;
        default: every pair).

    Examples
    --------
    >>> box = shapely.box(0, 0, 2, 1)
    >>> left, right = shapely.box(0, 0, 1, 1), shapely.box(1, 0, 2, 1)
    >>> check_cells([left, right], np.array([1.0, 1.0]), box, 1e-9, 1e-12)
    >>> check_cells([left, box], np.array([1.0, 2.0]), box, 1e-9, 1e-12)
    Traceback (most recent call last):
    ...
    buvc.errors.PartitionError: cells of robots 0 and 1 overlap by 1 (tolerance 1e-09)
    """
    geoms = np.asarray(list(geometries), dtype=object)
    areas = np.asarray(areas, float)
    n = len(geoms)
    if n == 0:
        return
    if separated is None:
        separated = ~np.eye(n, dtype=bool)
    for i in range(n):
        if abs(areas[i] - geoms[i].area) > tol:
            raise PartitionError(
                f"robot {i}'s cell has area {geoms[i].area:.12g} but "
                f"{areas[i]:.12g} was integrated (tolerance {tol:g})",
                (i,),
            )
    tree = shapely.STRtree(geoms)
    left, right = tree.query(geoms, predicate="intersects")
    keep = (left < right) & separated[left, right]
    for i, j in zip(left[keep].tolist(), right[keep].tolist(), strict=True):
        both = shapely.intersection(geoms[i], geoms[j], grid_size=grid_size).area
        if both > tol:
            raise PartitionError(
                f"cells of robots {i} and {j} overlap by {both:.6g} (tolerance {tol:g})", (i, j)
            )
    if not separated[~np.eye(n, dtype=bool)].all():
        return  # cells that may overlap do not add up
    covered = shapely.union_all(geoms, grid_size=grid_size)
    buffers = shapely.difference(free, covered, grid_size=grid_size).area
    total = float(areas.sum()) + buffers
    if abs(total - free.area) > tol:
        outside = [
            i
            for i in range(n)
            if shapely.difference(geoms[i], free, grid_size=grid_size).area > tol
        ]
        raise PartitionError(
            f"cells ({areas.sum():.12g}) and buffers ({buffers:.12g}) do not add up to the "
            f"free area {free.area:.12g} (tolerance {tol:g}); cells outside the free space: "
            f"{outside or 'none found'}",
            tuple(outside) or tuple(range(n)),
        )
