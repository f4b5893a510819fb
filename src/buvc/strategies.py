"""Targets in non-convex free space: what a robot drives to when its centroid
cannot be reached along a straight, safe path.

* ``project``: the point of the robot's convex cell closest to its centroid
  among the points it reaches by a straight segment inside its safe set
  ``F eroded by r_i`` (a star-shaped set seen from ``p_i``). Equal to the
  centroid whenever that is reachable.
* ``paper``: the virtual centroid of Algorithm 1 (:mod:`buvc.virtual_centroid`).
"""

from __future__ import annotations

import numpy as np

from .environment import Environment
from .motion import ray_cast
from .virtual_centroid import virtual_centroid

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


def paper_target(
    i: int,
    positions: np.ndarray,
    previous: np.ndarray,
    centroid: np.ndarray,
    radius: float,
    env: Environment,
    delta: float,
) -> np.ndarray:
    """Algorithm 1's target for robot ``i``: see :mod:`buvc.virtual_centroid`."""
    return virtual_centroid(i, positions, previous, centroid, radius, env, delta).target
