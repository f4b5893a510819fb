"""The per-robot reference of the vectorised motion and strategies (test code only).

These are the loops ``buvc.motion.safe`` and ``buvc.motion.strategies`` had before they were
vectorised over robots, kept verbatim as an independent computation: the tests
compare the vectorised step, reachability and ``project`` targets with them.
"""

from __future__ import annotations

import numpy as np

DIRECTIONS = 256


def ray_cast(
    p: np.ndarray,
    directions: np.ndarray,
    radius: float,
    env,
) -> np.ndarray:
    """Distance a disc of ``radius`` at ``p`` travels along each unit direction
    before it touches the boundary of the free space (``inf`` if never).

    Parameters
    ----------
    p
        ``(2,)`` start; assumed to have clearance ``>= radius`` (up to rounding).
    directions
        ``(k, 2)`` unit vectors.
    """
    p = np.asarray(p, float)
    u = np.asarray(directions, float).reshape(-1, 2)
    best = np.full(len(u), np.inf)
    a, b = env.segments
    if len(a):
        best = np.minimum(best, hit_capsules(p, u, a, b, radius))
        best = np.minimum(best, hit_discs(p, u, a, radius))
    centres, radii = env.circles
    if len(radii):
        best = np.minimum(best, hit_discs(p, u, centres, radii + radius))
    return best


def hit_discs(p, u, centres, radii) -> np.ndarray:
    """First ``t >= 0`` at which ``p + t u`` enters each disc, minimised over discs."""
    radii = np.broadcast_to(np.asarray(radii, float), (len(centres),))
    w = p[None, :] - centres  # (s, 2)
    bq = u @ w.T  # (k, s)  u . (p - c)
    cq = np.einsum("ij,ij->i", w, w) - radii**2  # (s,)
    disc = bq * bq - cq[None, :]
    root = -bq - np.sqrt(np.maximum(disc, 0.0))
    # Only approaching hits count; a start on the rim moving outward is free.
    hit = (disc > 0) & (bq < 0) & (root >= -1e-12)
    inside = (cq[None, :] < 0) & (bq < 0)
    t = np.where(hit, np.maximum(root, 0.0), np.inf)
    t = np.where(inside, 0.0, t)
    return t.min(axis=1, initial=np.inf)


def hit_capsules(p, u, a, b, r) -> np.ndarray:
    """First contact with the flat sides of each segment's capsule."""
    ab = b - a
    length = np.hypot(ab[:, 0], ab[:, 1])
    ok = length > 0
    tang = ab / np.where(ok, length, 1.0)[:, None]
    normal = np.column_stack([-tang[:, 1], tang[:, 0]])
    dist0 = np.einsum("ij,ij->i", p[None, :] - a, normal)
    speed = u @ normal.T  # (k, s) rate of change of the signed distance
    side = np.sign(dist0)[None, :]
    # Move toward the segment's line: touch when |signed distance| = r.
    approaching = speed * side < 0
    # Already touching (within rounding) and approaching: no motion at all.
    with np.errstate(over="ignore"):
        t = (np.abs(dist0)[None, :] - r) / np.where(approaching, np.abs(speed), 1.0)
    t = np.maximum(t, 0.0)
    q = p[None, None, :] + t[..., None] * u[:, None, :]
    s = np.einsum("ksj,sj->ks", q - a[None], tang) / np.where(ok, length, 1.0)[None, :]
    valid = approaching & ok[None, :] & (s >= 0) & (s <= 1)
    return np.where(valid, t, np.inf).min(axis=1, initial=np.inf)


def cell_limit(p, step, vertices, cell_range: float, centre) -> float:
    """Largest fraction ``t`` in ``[0, 1]`` of ``step`` that keeps ``p + t step``
    in the convex polygon ``vertices`` (CCW) and within ``cell_range`` of ``centre``.
    """
    p = np.asarray(p, float)
    step = np.asarray(step, float)
    t = 1.0
    k = len(vertices)
    if k >= 3:
        a = vertices
        d = np.roll(vertices, -1, axis=0) - a
        normal = np.column_stack([d[:, 1], -d[:, 0]])  # outward for CCW
        slack = np.einsum("ij,ij->i", a - p[None], normal)  # >= 0 inside
        rate = normal @ step
        with np.errstate(over="ignore"):
            lim = np.maximum(slack, 0.0) / np.where(rate > 0, rate, 1.0)
        lim = np.where(rate > 1e-15, lim, 1.0)
        t = min(t, float(lim.min()))
    if np.isfinite(cell_range):
        w = p - np.asarray(centre, float)
        aa = float(step @ step)
        if aa > 0:
            bb = float(w @ step)
            cc = float(w @ w) - cell_range**2
            disc = bb * bb - aa * cc
            if disc > 0:
                t = min(t, max((-bb + np.sqrt(disc)) / aa, 0.0))
            else:
                t = 0.0
    return max(t, 0.0)


def safe_step(
    p: np.ndarray,
    step: np.ndarray,
    radius: float,
    env,
    vertices: np.ndarray,
    cell_range: float = np.inf,
    margin: float = 1e-9,
) -> tuple[np.ndarray, bool]:
    """The part of ``step`` from ``p`` that stays in the cell and the safe set.

    The robot's disc stops ``margin`` short of any wall. Returns the allowed
    step and whether it was shortened.
    """
    step = np.asarray(step, float)
    length = float(np.hypot(*step))
    if length == 0.0:
        return step, False
    t = cell_limit(p, step, vertices, cell_range, p)
    reach = float(ray_cast(p, (step / length)[None], radius + margin, env)[0])
    t = min(t, reach / length)
    if t >= 1.0:
        return step, False
    return step * max(t, 0.0), True


def reachable(p, c, radius: float, env) -> bool:
    """Whether the straight segment ``p -> c`` keeps the robot clear of the boundary."""
    d = np.asarray(c, float) - np.asarray(p, float)
    length = float(np.hypot(*d))
    if length < 1e-12:
        return True
    return bool(ray_cast(p, (d / length)[None], radius, env)[0] >= length)


def cell_reach(p, u, vertices, cell_range) -> np.ndarray:
    """Distance from ``p`` to the convex cell's boundary along unit directions ``u``."""
    out = np.full(len(u), cell_range if np.isfinite(cell_range) else np.inf)
    if len(vertices) >= 3:
        d = np.roll(vertices, -1, axis=0) - vertices
        normal = np.column_stack([d[:, 1], -d[:, 0]])
        slack = np.maximum(np.einsum("ij,ij->i", vertices - p[None], normal), 0.0)
        rate = u @ normal.T
        t = np.where(rate > 1e-15, slack[None] / np.where(rate > 0, rate, 1.0), np.inf)
        out = np.minimum(out, t.min(axis=1))
    return out


def project_target(p, c, radius, env, vertices, cell_range=np.inf) -> np.ndarray:
    """The closest point to ``c`` that ``p`` reaches straight and safely in its cell."""
    p = np.asarray(p, float)
    c = np.asarray(c, float)
    if reachable(p, c, radius, env):
        return c.copy()

    def best_on(angles):
        u = np.column_stack([np.cos(angles), np.sin(angles)])
        reach = np.minimum(cell_reach(p, u, vertices, cell_range), ray_cast(p, u, radius, env))
        t = np.clip(u @ (c - p), 0.0, reach)
        q = p[None] + t[:, None] * u
        k = int(np.argmin(np.hypot(*(q - c[None]).T)))
        return angles[k], q[k]

    toward = np.arctan2(c[1] - p[1], c[0] - p[0])
    angles = toward + np.linspace(-np.pi, np.pi, DIRECTIONS, endpoint=False)
    theta, q = best_on(angles)
    width = 2 * np.pi / DIRECTIONS
    for _ in range(3):  # refine around the best direction
        theta, q = best_on(theta + np.linspace(-width, width, 33))
        width /= 16
    return q
