"""Shadows for the grid engine's visibility, row by row.

A point ``q`` is hidden from ``p`` when the segment ``p q`` properly crosses a
boundary edge of the free space or passes through a circle obstacle. Seen
from ``p``, the shadow of one edge is a convex set (the wedge spanned by the
edge, beyond the edge's line), and so is the shadow of a disc together with
the disc (the tangent cone beyond the chord of tangency). Each is three
half-planes, so it meets a grid row in one interval; the union of a row's
shadow intervals is taken by a sort-and-sweep. All functions are pure and
vectorised over robots, rows and blockers.
"""

from __future__ import annotations

import numpy as np

from buvc.world.geometry import point_segment_distance


def blocker_table(
    positions: np.ndarray,
    reach: np.ndarray,
    seg_a: np.ndarray,
    seg_b: np.ndarray,
    circle_c: np.ndarray,
    circle_r: np.ndarray,
) -> np.ndarray:
    """For each robot, the blockers within ``reach`` (its cell's radius) of it.

    Blockers are numbered segments first (``0 .. S-1``), then circles.
    Returns an ``(n, B)`` table, -1 padded (``B = 0`` when nothing is near).
    """
    p = np.asarray(positions, float).reshape(-1, 2)
    near = np.zeros((len(p), 0), dtype=bool)
    if len(seg_a):
        near = point_segment_distance(p, seg_a, seg_b) < reach[:, None]
    if len(circle_r):
        d = np.hypot(*(p[:, None, :] - circle_c[None]).transpose(2, 0, 1))
        near = np.concatenate([near, d < reach[:, None] + circle_r[None]], axis=1)
    count = near.sum(axis=1)
    width = int(count.max(initial=0))
    order = np.argsort(~near, axis=1, kind="stable")[:, :width]
    return np.where(np.arange(width)[None, :] < count[:, None], order, -1)


def _wedge(p, u, w):
    """Half-planes ``cross(u, q - p) >= 0`` and ``cross(q - p, w) >= 0`` as ``a . q <= b``."""
    h1 = np.stack([u[..., 1], -u[..., 0], u[..., 1] * p[..., 0] - u[..., 0] * p[..., 1]], -1)
    h2 = np.stack([-w[..., 1], w[..., 0], -w[..., 1] * p[..., 0] + w[..., 0] * p[..., 1]], -1)
    return h1, h2


def shadow_halfplanes(positions, table, seg_a, seg_b, circle_c, circle_r):
    """The three half-planes ``(a_x, a_y, b)`` of each robot's blockers' shadows.

    Returns ``planes (n, B, 3, 3)`` and ``valid (n, B)``.
    """
    p = np.asarray(positions, float)[:, None, :]
    n, width = table.shape
    s = len(seg_a)
    planes = np.zeros((n, width, 3, 3))
    valid = table >= 0
    if s:
        t = np.clip(table, 0, s - 1)
        a, b = seg_a[t], seg_b[t]
        u, w = a - p, b - p
        cr = u[..., 0] * w[..., 1] - u[..., 1] * w[..., 0]
        flip = (cr < 0)[..., None]
        u, w = np.where(flip, w, u), np.where(flip, u, w)
        h1, h2 = _wedge(p, u, w)
        d = b - a
        nrm = np.stack([d[..., 1], -d[..., 0]], -1)
        side = np.einsum("nbk,nbk->nb", nrm, p - a)
        nrm = np.where((side > 0)[..., None], -nrm, nrm)  # now pointing away from p
        h3 = np.concatenate([-nrm, -np.einsum("nbk,nbk->nb", nrm, a)[..., None]], -1)
        seg = (table >= 0) & (table < s)
        planes = np.where(seg[..., None, None], np.stack([h1, h2, h3], 2), planes)
        valid &= ~seg | (np.abs(cr) > 1e-14)
    if len(circle_r):
        t = np.clip(table - s, 0, len(circle_r) - 1)
        c, r = circle_c[t], circle_r[t]
        off = c - p
        d = np.hypot(off[..., 0], off[..., 1])
        ok = d > r
        dd = np.where(ok, d, 1.0)
        uh = off / dd[..., None]
        alpha = np.arcsin(np.clip(r / dd, 0, 1))
        cs, sn = np.cos(alpha), np.sin(alpha)
        ux, uy = uh[..., 0], uh[..., 1]
        ray_l = np.stack([ux * cs - uy * sn, ux * sn + uy * cs], -1)  # tangent rays
        ray_r = np.stack([ux * cs + uy * sn, -ux * sn + uy * cs], -1)
        h1, h2 = _wedge(p, ray_r, ray_l)
        chord = (dd * dd - r * r) / dd
        h3 = np.concatenate(
            [-uh, (-np.einsum("nbk,nbk->nb", uh, np.broadcast_to(p, uh.shape)) - chord)[..., None]],
            -1,
        )
        circ = table >= s
        planes = np.where(circ[..., None, None], np.stack([h1, h2, h3], 2), planes)
        valid &= ~circ | ok
    return planes, valid


def shadow_pieces(y, k0, k1, planes, valid, x0: float, h: float):
    """Disjoint column ranges of each row interval that lie in some shadow.

    Parameters
    ----------
    y
        ``(P,)`` row ordinates; ``k0, k1`` the row's ``[first, end)`` columns.
    planes, valid
        ``(P, B, 3, 3)`` and ``(P, B)``: each pair's blockers' half-planes.

    Returns
    -------
    ``(starts, ends)``, each ``(P, B)``: half-open column ranges, disjoint,
    inside ``[k0, k1)``, whose union is the shadowed part of the interval.
    """
    ax, ay, b = planes[..., 0], planes[..., 1], planes[..., 2]
    rhs = b - ay * y[:, None, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        bound = rhs / ax
    hi = np.where(ax > 0, bound, np.inf).min(axis=2)
    lo = np.where(ax < 0, bound, -np.inf).max(axis=2)
    # A horizontal plane (a_x = 0) holds for the whole row or for none of it.
    none = ((ax == 0) & (rhs < 0)).any(axis=2) | ~valid
    c0 = np.ceil((lo - x0) / h - 0.5)
    c1 = np.ceil((hi - x0) / h - 0.5)
    kk0, kk1 = k0[:, None].astype(float), k1[:, None].astype(float)
    c0 = np.clip(np.nan_to_num(c0, nan=kk0, posinf=kk1, neginf=kk0), kk0, kk1)
    c1 = np.clip(np.nan_to_num(c1, nan=kk0, posinf=kk1, neginf=kk0), kk0, kk1)
    empty = none | (c1 <= c0)
    c0 = np.where(empty, kk0, c0).astype(np.int64)
    c1 = np.where(empty, kk0, c1).astype(np.int64)
    order = np.argsort(c0, axis=1, kind="stable")
    c0 = np.take_along_axis(c0, order, 1)
    c1 = np.take_along_axis(c1, order, 1)
    covered = np.maximum.accumulate(c1, axis=1)
    prev = np.concatenate([k0[:, None], covered[:, :-1]], axis=1)
    return np.maximum(c0, prev), np.maximum(c1, prev)


def visible_from(p, x, y, seg_a, seg_b, circle_c, circle_r) -> np.ndarray:
    """Whether the segment from ``p`` to each point ``(x, y)`` avoids every blocker.

    The point-by-point definition, kept as the reference the row-by-row
    shadows are tested against.

    A segment is blocked when it properly crosses a boundary edge or passes
    through the interior of a circle obstacle.
    """
    px, py = float(p[0]), float(p[1])
    vis = np.ones(len(x), dtype=bool)
    for (ax_, ay_), (bx_, by_) in zip(seg_a, seg_b, strict=True):
        o1 = (bx_ - ax_) * (py - ay_) - (by_ - ay_) * (px - ax_)
        o2 = (bx_ - ax_) * (y - ay_) - (by_ - ay_) * (x - ax_)
        o3 = (x - px) * (ay_ - py) - (y - py) * (ax_ - px)
        o4 = (x - px) * (by_ - py) - (y - py) * (bx_ - px)
        vis &= ~((o1 * o2 < 0) & (o3 * o4 < 0))
    for (cx, cy), r in zip(circle_c, circle_r, strict=True):
        dx, dy = x - px, y - py
        ll = dx * dx + dy * dy
        t = np.clip(((cx - px) * dx + (cy - py) * dy) / np.where(ll > 0, ll, 1.0), 0.0, 1.0)
        vis &= (px + t * dx - cx) ** 2 + (py + t * dy - cy) ** 2 >= r * r
    return vis
