"""BUVC half-planes and the numpy clipping of padded convex polygons by them.

Robot ``i``'s cell before obstacles is the intersection of one half-plane per
neighbour ``j`` (docs/method.md, "Cells, weights and buffers")::

    (q - p_i) . u_ij <= t_ij,   u_ij = (p_j - p_i) / D,
    t_ij = (1 + (lambda_i - lambda_j) / 2) (D - r_i - r_j) / 2

with the region's bounding box (:func:`box_cells`). Polygons are padded
``(m, M, 2)`` CCW vertex arrays, clipped by Sutherland-Hodgman one constraint
slot at a time (:func:`clip_polygons`), vectorised over robots.
:func:`clip_columns` is the numpy reference of the compiled clipping loop
(:func:`buvc.kernels.chosen` picks one); :mod:`buvc.cells.convex` builds whole cells on
top of this module, and the exact engine clips with :func:`clip_polygons` too.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "BOX",
    "boundary_offset",
    "box_cells",
    "clip_columns",
    "clip_polygons",
    "halfplanes",
    "pair_weight",
]

BOX = -1  # edge source: the region's bounding box


def pair_weight(
    pi: ArrayLike, pj: ArrayLike, ri: ArrayLike, rj: ArrayLike, li: ArrayLike, lj: ArrayLike
) -> np.ndarray:
    """The BUVC weight ``w_ij`` (paper Eq. 6).

    Examples
    --------
    >>> float(pair_weight([0, 0], [2, 0], 0.2, 0.2, 0.5, 0.5))  # Eq. 5: (r_i + r_j) D
    0.8
    """
    d = np.hypot(*(np.asarray(pj, float) - np.asarray(pi, float)).T)
    delta = np.asarray(li, float) - np.asarray(lj, float)
    return (1 + delta / 2) * (np.asarray(ri) + np.asarray(rj)) * d - delta / 2 * d * d


def boundary_offset(
    d: ArrayLike, ri: ArrayLike, rj: ArrayLike, li: ArrayLike, lj: ArrayLike
) -> np.ndarray:
    """Distance ``t_ij`` from ``p_i`` to its side of the buffer toward ``p_j``.

    Examples
    --------
    >>> float(boundary_offset(2.0, 0.0, 0.0, 0.0, 0.0))  # plain Voronoi: the bisector
    1.0
    """
    return (
        (1 + (np.asarray(li) - np.asarray(lj)) / 2)
        * (np.asarray(d) - np.asarray(ri) - np.asarray(rj))
        / 2
    )


def halfplanes(
    positions: np.ndarray,
    radii: np.ndarray,
    lambdas: np.ndarray,
    rows: np.ndarray,
    cols: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Half-planes ``a . q <= b`` of robots ``rows`` from neighbours ``cols``.

    ``rows`` and ``cols`` are ``(m, k)`` index arrays (``cols = -1`` pads).
    Returns ``a (m, k, 2)``, ``b (m, k)`` and a validity mask; coincident
    robots give no constraint.
    """
    valid = cols >= 0
    c = np.where(valid, cols, rows)
    d = positions[c] - positions[rows]
    dist = np.hypot(d[..., 0], d[..., 1])
    valid &= dist > 0
    u = d / np.where(valid, dist, 1.0)[..., None]
    t = boundary_offset(dist, radii[rows], radii[c], lambdas[rows], lambdas[c])
    b = np.einsum("mkj,mkj->mk", u, positions[rows]) + t
    return u, b, valid


def clip_polygons(
    vertices: np.ndarray,
    counts: np.ndarray,
    sources: np.ndarray,
    a: np.ndarray,
    b: np.ndarray,
    valid: np.ndarray,
    source: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Clip padded convex polygons by one half-plane each (vectorised).

    Parameters
    ----------
    vertices, counts, sources
        Padded CCW polygons ``(m, M, 2)``, ``(m,)``, ``(m, M)``.
    a, b, valid
        Half-plane ``a . q <= b`` per polygon (``(m, 2)``, ``(m,)``, ``(m,)``);
        invalid ones leave the polygon as it is.
    source
        ``(m,)`` label recorded for the new edge.
    """
    m, cap = counts.shape[0], vertices.shape[1]
    idx = np.arange(cap)[None, :]
    live = idx < counts[:, None]
    s = np.einsum("mvk,mk->mv", vertices, a) - b[:, None]
    s = np.where(valid[:, None], s, -1.0)
    nxt = np.where(idx + 1 < counts[:, None], idx + 1, 0)
    rows = np.arange(m)[:, None]
    vn = vertices[rows, nxt]
    sn = s[rows, nxt]
    ins = (s <= 0) & live
    insn = (sn <= 0) & live
    cross = live & (ins != insn)
    denom = np.where(cross, s - sn, 1.0)
    x = vertices + (s / denom)[..., None] * (vn - vertices)
    emit = ins.astype(np.int64) + cross
    offset = np.cumsum(emit, axis=1) - emit
    new_counts = emit.sum(axis=1)
    new_cap = cap + 1
    out_v = np.zeros((m, new_cap, 2))
    out_s = np.full((m, new_cap), BOX, dtype=np.int64)
    r1, c1 = np.nonzero(emit > 0)
    pos = offset[r1, c1]
    first = np.where(ins[r1, c1][:, None], vertices[r1, c1], x[r1, c1])
    out_v[r1, pos] = first
    out_s[r1, pos] = sources[r1, c1]
    r2, c2 = np.nonzero(emit == 2)
    out_v[r2, offset[r2, c2] + 1] = x[r2, c2]
    out_s[r2, offset[r2, c2] + 1] = source[r2]
    new_counts = np.where(new_counts >= 3, new_counts, 0)
    # Trim the padding to the widest polygon so later steps stay small.
    width = max(int(new_counts.max(initial=0)), 1)
    return out_v[:, :width], new_counts, out_s[:, :width]


def clip_columns(
    positions: np.ndarray,
    radii: np.ndarray,
    lambdas: np.ndarray,
    who: np.ndarray,
    table: np.ndarray,
    vertices: np.ndarray,
    counts: np.ndarray,
    sources: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The numpy :func:`buvc.cells.convex.clip_cells`: :func:`clip_polygons` one column of
    ``table`` at a time (``who`` and ``table`` int64, ``table`` ``(len(who), k)``)."""
    a, b, valid = halfplanes(
        positions, radii, lambdas, np.repeat(who[:, None], table.shape[1], 1), table
    )
    v, cnt, src = vertices, counts, sources
    for k in range(table.shape[1]):
        v, cnt, src = clip_polygons(v, cnt, src, a[:, k], b[:, k], valid[:, k], table[:, k])
    return v, cnt, src


def box_cells(
    bounds: tuple[float, float, float, float], m: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``m`` copies of the region's bounding box as padded polygons ``(v, counts, sources)``."""
    xmin, ymin, xmax, ymax = bounds
    box = np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax]], float)
    return (
        np.tile(box, (m, 1, 1)),
        np.full(m, 4, dtype=np.int64),
        np.full((m, 4), BOX, dtype=np.int64),
    )
