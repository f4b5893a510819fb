"""Safe motion: how far each robot may go along a straight step, for all robots at once.

Two limits, both exact:

* its own convex cell (half-planes of the current partition and the range
  disc), so that the paper's safety theorem holds along the whole path
  (docs/method.md, "Safety argument");
* its safe set F eroded by its radius: the first contact of the robot's disc
  with an obstacle or the region's edge, found by casting the step against
  each boundary edge's capsule and each circle obstacle grown by the radius.

Everything is vectorised over robots (and directions): ``(m, k, s)`` arrays for
``m`` robots, ``k`` directions each and ``s`` boundary elements, in blocks of
about :data:`buvc.world.boundary.BLOCK` numbers. The boundary's normals, tangents and
lengths depend only on the world and are computed once (:class:`buvc.world.boundary.Walls`,
cached on the environment as ``environment.walls``). Dot products are written out
per component, so a robot's result does not depend on how many robots are in the
call: an agent computing its own step gets the simulation's step bit for bit. The
ray casts run compiled when :func:`buvc.kernels.chosen` says so, else as
:func:`buvc.world.boundary.cast_numpy` (the same operations, element by element: the same
results).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from buvc import kernels
from buvc.world.boundary import HasBoundary, Walls, walls_of
from buvc.world.robots import per_robot

__all__ = ["cast", "cell_limits", "ray_cast", "safe_step", "safe_steps"]


def cast(p: ArrayLike, u: ArrayLike, radius: ArrayLike, walls: Walls) -> np.ndarray:
    """Distance each robot's disc travels along each of its unit directions before it
    touches the boundary of the free space (``inf`` if never).

    Parameters
    ----------
    p
        ``(m, 2)`` starts; assumed to have clearance ``>= radius`` (up to rounding).
    u
        ``(m, k, 2)`` unit directions.
    radius
        ``(m,)`` disc radii.

    Returns
    -------
    ``(m, k)`` distances.

    Examples
    --------
    >>> from buvc.world.environment import Environment, Polygon
    >>> walls = Walls.of(Environment(Polygon.rectangle(0, 0, 4, 2)))
    >>> cast(np.array([[1.0, 1.0]]), np.array([[[1.0, 0.0], [0.0, -1.0]]]),
    ...      np.array([0.5]), walls).tolist()
    [[2.5, 0.5]]
    """
    p = np.asarray(p, float).reshape(-1, 2)
    u = np.asarray(u, float)
    if not len(p):
        return np.zeros((0, u.shape[1] if u.ndim == 3 else 0))
    u = u.reshape(len(p), -1, 2)
    radius = per_robot(radius, len(p))
    if not (len(walls.a) or len(walls.radii)):
        return np.full(u.shape[:2], np.inf)
    return kernels.chosen().cast(p, u, radius, walls)


def cell_limits(
    p: ArrayLike,
    steps: ArrayLike,
    vertices: np.ndarray,
    counts: np.ndarray,
    ranges: ArrayLike | None = None,
    centres: ArrayLike | None = None,
) -> np.ndarray:
    """Largest fraction ``t`` in ``[0, 1]`` of each step that keeps ``p + t step`` in the
    robot's convex polygon and within its range of its centre.

    Parameters
    ----------
    p, steps
        ``(m, 2)``.
    vertices, counts
        ``(m, M, 2)`` padded CCW polygons and their vertex counts; a polygon of fewer
        than three vertices sets no limit.
    ranges, centres
        ``(m,)`` range radii (``inf``: none) about ``(m, 2)`` centres (default ``p``).
    """
    p = np.asarray(p, float).reshape(-1, 2)
    steps = np.asarray(steps, float).reshape(-1, 2)
    m = len(p)
    t = np.ones(m)
    width = vertices.shape[1]
    if width:
        idx = np.arange(width)[None, :]
        live = idx < counts[:, None]
        nxt = np.where(idx + 1 < counts[:, None], idx + 1, 0)
        vn = np.take_along_axis(vertices, nxt[..., None], axis=1)
        nx = vn[..., 1] - vertices[..., 1]  # outward normal of a CCW edge
        ny = vertices[..., 0] - vn[..., 0]
        slack = (vertices[..., 0] - p[:, 0, None]) * nx + (vertices[..., 1] - p[:, 1, None]) * ny
        rate = nx * steps[:, 0, None] + ny * steps[:, 1, None]
        with np.errstate(over="ignore", invalid="ignore"):
            lim = np.maximum(slack, 0.0) / np.where(rate > 0, rate, 1.0)
        lim = np.where((rate > 1e-15) & live, lim, 1.0)
        t = np.where(counts >= 3, np.minimum(t, lim.min(axis=1)), t)
    if ranges is not None:
        ranges = per_robot(ranges, m)
        fin = np.isfinite(ranges)
        if fin.any():
            c = p if centres is None else np.asarray(centres, float).reshape(-1, 2)
            wx, wy = p[:, 0] - c[:, 0], p[:, 1] - c[:, 1]
            aa = steps[:, 0] * steps[:, 0] + steps[:, 1] * steps[:, 1]
            bb = wx * steps[:, 0] + wy * steps[:, 1]
            cc = wx * wx + wy * wy - np.where(fin, ranges, 0.0) ** 2
            disc = bb * bb - aa * cc
            with np.errstate(divide="ignore", invalid="ignore"):
                root = np.maximum((-bb + np.sqrt(np.maximum(disc, 0.0))) / aa, 0.0)
            lim = np.where(disc > 0, root, 0.0)
            t = np.where(fin & (aa > 0), np.minimum(t, lim), t)
    return np.maximum(t, 0.0)


def safe_steps(
    p: ArrayLike,
    steps: ArrayLike,
    radii: ArrayLike,
    walls: Walls,
    vertices: np.ndarray | None = None,
    counts: np.ndarray | None = None,
    ranges: ArrayLike | None = None,
    centres: ArrayLike | None = None,
    margin: float = 1e-9,
) -> tuple[np.ndarray, np.ndarray]:
    """The part of each ``step`` from ``p`` that stays in the robot's cell and safe set.

    Each robot's disc stops ``margin`` short of any wall. Without ``vertices`` only
    the walls (and ``ranges``, if given) limit the steps. Returns the allowed steps
    and whether each was shortened.

    Examples
    --------
    >>> from buvc.world.environment import Environment, Polygon
    >>> walls = Walls.of(Environment(Polygon.rectangle(0, 0, 4, 2)))
    >>> out, cut = safe_steps(np.array([[1.0, 1.0], [2.0, 1.0]]),
    ...                       np.array([[0.0, -2.0], [0.1, 0.0]]), np.array([0.5, 0.5]),
    ...                       walls, margin=0.0)
    >>> out.tolist(), cut.tolist()
    ([[0.0, -0.5], [0.1, 0.0]], [True, False])
    """
    p = np.asarray(p, float).reshape(-1, 2)
    steps = np.asarray(steps, float).reshape(-1, 2)
    radii = per_robot(radii, len(p))
    length = np.hypot(steps[:, 0], steps[:, 1])
    go = np.flatnonzero(length > 0)
    t = np.ones(len(p))
    if len(go):
        rng = None if ranges is None else per_robot(ranges, len(p))[go]
        cen = None if centres is None else np.asarray(centres, float).reshape(-1, 2)[go]
        if vertices is not None:
            if counts is None:
                raise ValueError("safe_steps: vertices need their counts")
            t[go] = cell_limits(p[go], steps[go], vertices[go], counts[go], rng, cen)
        elif ranges is not None:
            t[go] = cell_limits(
                p[go], steps[go], np.zeros((len(go), 0, 2)), np.zeros(len(go), np.int64), rng, cen
            )
        unit = steps[go] / length[go, None]
        reach = cast(p[go], unit[:, None], radii[go] + margin, walls)[:, 0]
        t[go] = np.minimum(t[go], reach / length[go])
    cut = t < 1.0
    out = np.where(cut[:, None], steps * np.maximum(t, 0.0)[:, None], steps)
    return out, cut


# -- one robot ----------------------------------------------------------------------


def ray_cast(p: ArrayLike, directions: ArrayLike, radius: float, env: HasBoundary) -> np.ndarray:
    """:func:`cast` for one robot at ``p`` along ``(k, 2)`` unit ``directions``."""
    u = np.asarray(directions, float).reshape(1, -1, 2)
    return cast(np.asarray(p, float)[None], u, np.array([float(radius)]), walls_of(env))[0]


def safe_step(
    p: ArrayLike,
    step: ArrayLike,
    radius: float,
    env: HasBoundary,
    vertices: ArrayLike,
    cell_range: float = np.inf,
    margin: float = 1e-9,
) -> tuple[np.ndarray, bool]:
    """:func:`safe_steps` for one robot (its cell ``vertices`` CCW, range about ``p``)."""
    v = np.asarray(vertices, float).reshape(1, -1, 2)
    out, cut = safe_steps(
        np.asarray(p, float)[None],
        np.asarray(step, float)[None],
        np.array([float(radius)]),
        walls_of(env),
        v,
        np.array([v.shape[1]]),
        np.array([float(cell_range)]),
        margin=margin,
    )
    return out[0], bool(cut[0])
