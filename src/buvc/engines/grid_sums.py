"""The grid engine's sums along grid rows, in numpy: the reference of the compiled loops.

A :class:`~buvc.engines.grid.GridEngine` keeps, per grid row, running sums of ``1, rho,
rho x, rho y, rho |q|^2`` over free points (:func:`prefix_rows_numpy`, once per
world); a cell's sums are then two look-ups per row it spans, less the pieces of
those rows in its shadows (:func:`row_sums_numpy`, :func:`hidden_pieces`). These are
the numpy versions of two of :class:`buvc.kernels.Kernels`' loops: the compiled ones
give the same numbers, and the tests compare them. The engine is passed in (its
``rows``, ``prefix``, ``nx``, ``x0``, ``y0``, ``h``), so this module needs only numpy
and :mod:`buvc.engines.shadows`.

Examples
--------
>>> out = np.zeros((1, 4, 5))
>>> prefix_rows_numpy(np.ones((1, 3)), np.ones((1, 3)), np.zeros(3), np.zeros(1), out)
>>> out[0, :, 0].tolist()
[0.0, 1.0, 2.0, 3.0]
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from buvc.engines.shadows import shadow_pieces

if TYPE_CHECKING:
    from buvc.cells.convex import ConvexCells
    from buvc.engines.grid import GridEngine

__all__ = ["group_sum", "hidden_pieces", "prefix_rows_numpy", "row_sums_numpy"]


def prefix_rows_numpy(
    free: np.ndarray, rho: np.ndarray, dx: np.ndarray, dy: np.ndarray, out: np.ndarray
) -> None:
    """Running sums of ``free, rho, rho x, rho y, rho |q|^2`` along each grid row into
    ``out[:, 1:]`` (``out`` is ``(rows, nx + 1, 5)``; ``q = (dx[k], dy[j])`` from the
    grid's centre): the numpy prefix sums of :class:`buvc.kernels.Kernels`."""
    X, Y = dx[None, :], dy[:, None]
    block = out[:, 1:]
    for q, val in enumerate((free, rho, rho * X, rho * Y, rho * (X * X + Y * Y))):
        np.cumsum(val, axis=1, out=block[..., q])


def row_sums_numpy(
    engine: GridEngine,
    cc: ConvexCells,
    shadows: tuple[np.ndarray, np.ndarray] | None = None,
) -> np.ndarray:
    """The numpy row sums of :class:`buvc.kernels.Kernels`: each cell's rows
    (:meth:`buvc.engines.grid.GridEngine.rows`) from the prefix sums, less its shadows' pieces."""
    robot, row, k0, k1 = engine.rows(cc)
    base = row * (engine.nx + 1)
    vals = engine.prefix[base + k1] - engine.prefix[base + k0]
    sums = np.zeros((cc.n, 5))
    group_sum(sums, robot, vals)
    if shadows is not None:
        pair, s0, s1 = hidden_pieces(engine, robot, row, k0, k1, shadows)
        base = (row[pair] * (engine.nx + 1))[:, None]
        hidden = (engine.prefix[base + s1] - engine.prefix[base + s0]).sum(axis=1)
        group_sum(sums, robot[pair], -hidden)
    return sums


def hidden_pieces(
    engine: GridEngine,
    robot: np.ndarray,
    row: np.ndarray,
    k0: np.ndarray,
    k1: np.ndarray,
    shadows: tuple[np.ndarray, np.ndarray],
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The rows (indices into ``robot``) of robots with a blocker, and each row's
    disjoint shadowed column ranges (:func:`buvc.engines.shadows.shadow_pieces`)."""
    planes, valid = shadows
    pair = np.flatnonzero(np.any(valid, axis=1)[robot])
    r = robot[pair]
    y = engine.y0 + (row[pair] + 0.5) * engine.h
    s0, s1 = shadow_pieces(y, k0[pair], k1[pair], planes[r], valid[r], engine.x0, engine.h)
    return pair, s0, s1


def group_sum(out: np.ndarray, group: np.ndarray, vals: np.ndarray) -> None:
    """``out[g] += sum of vals over group == g`` for a sorted ``group``."""
    if not len(group):
        return
    starts = np.flatnonzero(np.r_[True, group[1:] != group[:-1]])
    out[group[starts]] += np.add.reduceat(vals, starts, axis=0)
