"""Targets in non-convex free space: what a robot drives to when its centroid
cannot be reached along a straight, safe path.

* ``project``: the point of the robot's convex cell closest to its centroid
  among the points it reaches by a straight segment inside its safe set
  ``F eroded by r_i`` (a star-shaped set seen from ``p_i``). Equal to the
  centroid whenever that is reachable.
* ``paper``: the virtual centroid of Algorithm 1 (:mod:`buvc.motion.virtual_centroid`),
  as the paper's listing gives it: only for a robot within ``r_i + delta`` of an
  obstacle or hole whose centroid is hidden behind one (or inside one);
* ``paper-body``: Algorithm 1 with the hidden test made for the robot's disc (this
  project's variant, not the paper's; :mod:`buvc.motion.virtual_centroid`).
"""

from __future__ import annotations

import numpy as np

from buvc.motion.safe import cast
from buvc.motion.virtual_centroid import virtual_centroid
from buvc.world.boundary import walls_of
from buvc.world.environment import Environment
from buvc.world.robots import per_robot

DIRECTIONS = 256


def reachable_all(p, c, radii, env: Environment) -> np.ndarray:
    """Whether each straight segment ``p_i -> c_i`` keeps robot ``i`` clear of the boundary.

    ``p`` and ``c`` are ``(m, 2)``, ``radii`` ``(m,)``; one ray cast for all robots.
    """
    p = np.asarray(p, float).reshape(-1, 2)
    d = np.asarray(c, float).reshape(-1, 2) - p
    length = np.hypot(d[:, 0], d[:, 1])
    far = length >= 1e-12
    out = np.ones(len(p), dtype=bool)
    if far.any():
        u = d[far] / length[far, None]
        reach = cast(p[far], u[:, None], per_robot(radii, len(p))[far], walls_of(env))
        out[far] = reach[:, 0] >= length[far]
    return out


def reachable(p, c, radius: float, env: Environment) -> bool:
    """Whether the straight segment ``p -> c`` keeps the robot clear of the boundary."""
    return bool(
        reachable_all(
            np.asarray(p, float)[None], np.asarray(c, float)[None], np.array([float(radius)]), env
        )[0]
    )


def _cell_reach(p, u, vertices, counts, ranges) -> np.ndarray:
    """Distance from each ``p_i`` to its convex cell's boundary along unit directions
    ``u`` ``(m, k, 2)`` (the range disc about ``p_i`` included)."""
    out = np.broadcast_to(
        np.where(np.isfinite(ranges), ranges, np.inf)[:, None], u.shape[:2]
    ).copy()
    width = vertices.shape[1]
    if width:
        idx = np.arange(width)[None, :]
        live = (idx < counts[:, None]) & (counts[:, None] >= 3)
        nxt = np.where(idx + 1 < counts[:, None], idx + 1, 0)
        vn = np.take_along_axis(vertices, nxt[..., None], axis=1)
        nx = vn[..., 1] - vertices[..., 1]
        ny = vertices[..., 0] - vn[..., 0]
        slack = (vertices[..., 0] - p[:, 0, None]) * nx + (vertices[..., 1] - p[:, 1, None]) * ny
        slack = np.maximum(slack, 0.0)[:, None]  # (m, 1, M)
        rate = u[..., 0, None] * nx[:, None] + u[..., 1, None] * ny[:, None]  # (m, k, M)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = np.where(
                (rate > 1e-15) & live[:, None], slack / np.where(rate > 0, rate, 1.0), np.inf
            )
        out = np.minimum(out, t.min(axis=2))
    return out


def project_targets(p, c, radii, env: Environment, vertices, counts, ranges) -> np.ndarray:
    """For each robot, the closest point to ``c_i`` that ``p_i`` reaches straight and
    safely in its convex cell (``vertices``/``counts`` padded, ``ranges`` about ``p_i``).

    A search over :data:`DIRECTIONS` directions round ``p_i``, refined three times
    around the best one, for all robots at once. Call it for robots whose centroid is
    not reachable (:func:`reachable_all`); it does not test that itself.
    """
    p = np.asarray(p, float).reshape(-1, 2)
    c = np.asarray(c, float).reshape(-1, 2)
    m = len(p)
    if not m:
        return np.zeros((0, 2))
    radii = per_robot(radii, m)
    ranges = per_robot(ranges, m)
    rows = np.arange(m)[:, None]
    cx, cy = c[:, 0, None], c[:, 1, None]

    def best_on(angles):
        u = np.stack([np.cos(angles), np.sin(angles)], axis=-1)  # (m, k, 2)
        reach = np.minimum(
            _cell_reach(p, u, vertices, counts, ranges), cast(p, u, radii, walls_of(env))
        )
        t = np.clip(u[..., 0] * (cx - p[:, 0, None]) + u[..., 1] * (cy - p[:, 1, None]), 0.0, reach)
        qx = p[:, 0, None] + t * u[..., 0]
        qy = p[:, 1, None] + t * u[..., 1]
        k = np.argmin(np.hypot(qx - cx, qy - cy), axis=1)[:, None]
        return angles[rows, k][:, 0], np.column_stack([qx[rows, k][:, 0], qy[rows, k][:, 0]])

    toward = np.arctan2(c[:, 1] - p[:, 1], c[:, 0] - p[:, 0])
    angles = toward[:, None] + np.linspace(-np.pi, np.pi, DIRECTIONS, endpoint=False)[None]
    theta, q = best_on(angles)
    width = 2 * np.pi / DIRECTIONS
    for _ in range(3):  # refine around the best direction
        theta, q = best_on(theta[:, None] + np.linspace(-width, width, 33)[None])
        width /= 16
    return q


def project_target(p, c, radius, env: Environment, vertices, cell_range=np.inf) -> np.ndarray:
    """The closest point to ``c`` that ``p`` reaches straight and safely in its cell."""
    p = np.asarray(p, float)
    c = np.asarray(c, float)
    if reachable(p, c, radius, env):
        return c.copy()
    v = np.asarray(vertices, float).reshape(1, -1, 2)
    return project_targets(
        p[None],
        c[None],
        np.array([float(radius)]),
        env,
        v,
        np.array([v.shape[1]]),
        np.array([float(cell_range)]),
    )[0]


def obstacle_targets(
    strategy: str,
    rows: np.ndarray,
    positions: np.ndarray,
    previous: np.ndarray,
    centroids: np.ndarray,
    radii: np.ndarray,
    env: Environment,
    cells: tuple[np.ndarray, np.ndarray, np.ndarray],
    delta: float,
) -> np.ndarray:
    """The obstacle strategy's targets for the robots ``rows``, whose centroids are not
    reachable: ``(len(rows), 2)``.

    ``project`` runs for all of them at once; ``paper`` (Algorithm 1) robot by robot.
    ``cells`` is ``(vertices, counts, ranges)`` of the rows' convex cells (padded, rows
    in the order of ``rows``); ``centroids`` and ``radii`` are indexed like ``positions``.
    """
    rows = np.asarray(rows, dtype=np.int64)
    if not len(rows):
        return np.zeros((0, 2))
    if strategy in ("paper", "paper-body"):
        body = strategy == "paper-body"
        return np.array(
            [
                paper_target(int(i), positions, previous, centroids[i], radii[i], env, delta, body)
                for i in rows
            ],
            float,
        ).reshape(-1, 2)
    vertices, counts, ranges = cells
    return project_targets(
        positions[rows], centroids[rows], radii[rows], env, vertices, counts, ranges
    )


def paper_target(
    i: int,
    positions: np.ndarray,
    previous: np.ndarray,
    centroid: np.ndarray,
    radius: float,
    env: Environment,
    delta: float,
    body: bool = False,
) -> np.ndarray:
    """Algorithm 1's target for robot ``i``: see :mod:`buvc.motion.virtual_centroid`."""
    return virtual_centroid(i, positions, previous, centroid, radius, env, delta, body=body).target
