"""Targets in non-convex free space: what a robot drives to when its centroid
cannot be reached along a straight, safe path.

* ``project``: the point of the robot's convex cell closest to its centroid
  among the points it reaches by a straight segment inside its safe set
  ``F eroded by r_i`` (a star-shaped set seen from ``p_i``). Equal to the
  centroid whenever that is reachable.
* ``paper``: the virtual centroid of Algorithm 1, lines 7-11: a step ``delta``
  along the projection of the previous motion on the obstacle boundary, or
  along the nearest robot's motion when the robot moved straight at the
  obstacle.
"""

from __future__ import annotations

import numpy as np

from .environment import Environment
from .geometry import point_segment_distance
from .motion import ray_cast

DIRECTIONS = 256


def reachable(p, c, radius: float, env: Environment) -> bool:
    """Whether the straight segment ``p -> c`` keeps the robot clear of the boundary."""
    d = np.asarray(c, float) - np.asarray(p, float)
    length = float(np.hypot(*d))
    if length < 1e-12:
        return True
    return bool(ray_cast(p, (d / length)[None], radius, env)[0] >= length)


def _cell_reach(p, u, vertices, cell_range) -> np.ndarray:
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


def project_target(p, c, radius, env: Environment, vertices, cell_range=np.inf) -> np.ndarray:
    """The closest point to ``c`` that ``p`` reaches straight and safely in its cell."""
    p = np.asarray(p, float)
    c = np.asarray(c, float)
    if reachable(p, c, radius, env):
        return c.copy()

    def best_on(angles):
        u = np.column_stack([np.cos(angles), np.sin(angles)])
        reach = np.minimum(_cell_reach(p, u, vertices, cell_range), ray_cast(p, u, radius, env))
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


def nearest_boundary(p, env: Environment) -> tuple[np.ndarray, float]:
    """The closest point of the free space's boundary to ``p`` and its distance."""
    p = np.asarray(p, float)
    best, point = np.inf, p.copy()
    a, b = env.segments
    if len(a):
        d = point_segment_distance(p[None], a, b)[0]
        k = int(np.argmin(d))
        ab = b[k] - a[k]
        t = np.clip((p - a[k]) @ ab / max(ab @ ab, 1e-300), 0, 1)
        best, point = float(d[k]), a[k] + t * ab
    centres, radii = env.circles
    for c, r in zip(centres, radii, strict=True):
        off = p - c
        dist = float(np.hypot(*off))
        if abs(dist - r) < best and dist > 0:
            best, point = abs(dist - r), c + off / dist * r
    return point, best


def paper_target(
    i: int,
    positions: np.ndarray,
    previous: np.ndarray,
    centroid: np.ndarray,
    radius: float,
    env: Environment,
    delta: float,
) -> np.ndarray:
    """Algorithm 1's virtual centroid for robot ``i`` (lines 7-11).

    Used only when the centroid is not reachable straight and safely. The
    robot steps ``delta`` along the obstacle's tangent, in the sense of its own
    previous motion; when that motion was perpendicular to the boundary (or
    zero), in the sense of the nearest robot's previous motion; and, if that
    too gives nothing, in the sense that brings it closer to the centroid.
    """
    p = positions[i]
    if reachable(p, centroid, radius, env):
        return np.asarray(centroid, float).copy()
    point, dist = nearest_boundary(p, env)
    normal = (p - point) / max(dist, 1e-12)
    tangent = np.array([-normal[1], normal[0]])

    def along(motion):
        m = float(np.hypot(*motion))
        if m < 1e-9:
            return None
        cos_t = float(motion @ tangent) / m
        # "Perpendicular to the boundary": less than ~5 degrees off the normal.
        return None if abs(cos_t) < 0.087 else np.sign(cos_t) * tangent

    direction = along(positions[i] - previous[i])
    if direction is None and len(positions) > 1:
        d = np.hypot(*(positions - p).T)
        d[i] = np.inf
        j = int(np.argmin(d))
        direction = along(positions[j] - previous[j])
    if direction is None:
        s = np.sign(float((centroid - p) @ tangent)) or 1.0
        direction = s * tangent
    return p + delta * direction
