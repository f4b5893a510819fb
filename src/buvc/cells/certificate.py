"""The cut certificate's numpy search: which robots still cut a convex cell.

:func:`buvc.cells.convex.convex_cells` clips each cell by a first neighbour table, then asks
this search (or its compiled twin, :func:`buvc.kernels.cut_candidates`, as
:func:`buvc.kernels.chosen` decides) for the robots whose half-plane still cuts the
cell, until none is left; the argument is in :func:`intruders`.
"""

from __future__ import annotations

from types import ModuleType
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike

from buvc.cells.halfplanes import boundary_offset

if TYPE_CHECKING:
    from scipy.spatial import cKDTree

    from buvc.cells.convex import ConvexCells

__all__ = ["intruders", "kd_tree", "spatial"]


def intruders(
    cc: ConvexCells,
    rows: np.ndarray,
    positions: np.ndarray,
    radii: np.ndarray,
    lambdas: np.ndarray,
    who: np.ndarray,
    used: np.ndarray,
    sigma: np.ndarray,
    r_max: float,
    rc: float,
    tree: cKDTree,
    batch: int = 8,
) -> np.ndarray:
    """For each cell in ``rows``, up to ``batch`` unused robots that cut it.

    Robot ``j`` at offset ``x = p_j - p_i`` cuts vertex ``v`` (``v' = v - p_i``)
    iff ``v' . x > |x| t_ij``, which needs ``v' . x > sigma |x| (|x| - r_i - r_max) / 2``
    with ``sigma = 1 + (lambda_i - lambda_max) / 2``. All such ``x`` lie in
    the ball of centre ``v' / sigma`` and radius ``|v'| / sigma + r_i + r_max``
    (for Voronoi cells, the empty circle of the vertex). A KD-tree finds the
    robots in those balls, the exact test keeps those that really cut, and the
    caller clips by the nearest of them and asks again until none is left.

    ``tree`` is a KD-tree over ``positions`` (:func:`kd_tree`). Returns an
    ``(len(rows), batch)`` table of robot indices, -1 padded. This is the numpy
    cut certificate; :func:`buvc.kernels.chosen` may run the compiled one instead.
    """
    n = len(positions)
    m = len(rows)
    v = cc.vertices[rows]
    nv = v.shape[1]
    live = np.arange(nv)[None, :] < cc.counts[rows, None]
    p = cc.positions[rows]
    rel = v - p[:, None, :]
    centre = p[:, None, :] + rel / sigma[rows, None, None]
    radius = np.hypot(rel[..., 0], rel[..., 1]) / sigma[rows, None] + radii[who[rows], None] + r_max
    radius = np.where(live, radius * (1 + 1e-9) + 1e-12, -1.0)
    kq = min(12, tree.n)
    dist, hit = tree.query(centre.reshape(-1, 2), k=kq)
    inside = dist.reshape(m, nv, kq) <= radius[..., None]
    owner = np.broadcast_to(np.arange(m)[:, None, None], inside.shape)
    codes = owner[inside] * n + hit.reshape(m, nv, kq)[inside]
    # A ball with kq robots inside may hold more: list those balls whole.
    full = np.flatnonzero(inside[..., -1].reshape(-1))
    if len(full):
        extra = tree.query_ball_point(centre.reshape(-1, 2)[full], radius.reshape(-1)[full])
        more = [
            np.asarray(e, dtype=np.int64) + (f // nv) * n for f, e in zip(full, extra, strict=True)
        ]
        codes = np.concatenate([codes, *more])
    u = np.unique(codes)
    u = u[~np.isin(u, (np.arange(m)[:, None] * n + used)[used >= 0])]
    row_u, j_u = u // n, u % n
    x = positions[j_u] - p[row_u]
    d = np.hypot(x[:, 0], x[:, 1])
    me = who[rows][row_u]
    t = boundary_offset(d, radii[me], radii[j_u], lambdas[me], lambdas[j_u])
    dot = np.einsum("pvk,pk->pv", rel[row_u], x)
    cut = ((dot > (d * t)[:, None] + 1e-12) & live[row_u]).any(axis=1) & (d <= rc)
    row_u, j_u, d = row_u[cut], j_u[cut], d[cut]
    order = np.lexsort((d, row_u))
    row_u, j_u = row_u[order], j_u[order]
    first = np.searchsorted(row_u, row_u, side="left")
    rank = np.arange(len(row_u)) - first
    keep = rank < batch
    table = np.full((m, batch), -1, dtype=np.int64)
    table[row_u[keep], rank[keep]] = j_u[keep]
    return table


def kd_tree(positions: ArrayLike, tree: cKDTree | None = None) -> cKDTree:
    """``tree``, or a KD-tree over ``positions`` (the numpy certificate's index).

    Examples
    --------
    >>> kd_tree(np.zeros((3, 2))).n
    3
    """
    return spatial().cKDTree(positions) if tree is None else tree


def spatial() -> ModuleType:
    """``scipy.spatial``, imported when first needed: it is most of buvc's import time,
    and small teams with the compiled loops never need it."""
    import scipy.spatial

    return scipy.spatial
