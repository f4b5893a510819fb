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
about :data:`BLOCK` numbers. The boundary's normals, tangents and lengths depend
only on the world and are computed once (:class:`Walls`, cached on the
environment as ``environment.walls``). Dot products are written out per
component, so a robot's result does not depend on how many robots are in the
call: an agent computing its own step gets the simulation's step bit for bit. The
ray casts run compiled when :func:`buvc.kernels.chosen` says so (the same operations,
element by element: the same results).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import kernels
from .robots import per_robot

BLOCK = 1 << 20  # numbers per temporary array in the ray casts


@dataclass(frozen=True, eq=False)
class Walls:
    """The boundary of the free space, prepared for ray casts (one per world).

    Attributes
    ----------
    a, b
        ``(s, 2)`` straight boundary edges (region rings and polygon obstacles).
    tangent, normal, length, ok
        Per edge: unit tangent, unit normal, length, and whether it has one.
    centres, radii
        ``(c, 2)`` and ``(c,)`` circle obstacles.
    """

    a: np.ndarray
    b: np.ndarray
    tangent: np.ndarray
    normal: np.ndarray
    length: np.ndarray
    ok: np.ndarray
    centres: np.ndarray
    radii: np.ndarray

    @classmethod
    def of(cls, env) -> Walls:
        """The walls of an :class:`~buvc.environment.Environment`."""
        a, b = env.segments
        centres, radii = env.circles
        ab = b - a
        length = np.hypot(ab[:, 0], ab[:, 1])
        ok = length > 0
        tang = ab / np.where(ok, length, 1.0)[:, None]
        normal = np.column_stack([-tang[:, 1], tang[:, 0]])
        return cls(a, b, tang, normal, length, ok, centres, radii)


def walls_of(env) -> Walls:
    """The :class:`Walls` of ``env``: its cached ones, or built from anything with the
    ``segments`` and ``circles`` of an :class:`~buvc.environment.Environment`."""
    walls = getattr(env, "walls", None)
    return walls if isinstance(walls, Walls) else Walls.of(env)


def cast(p: np.ndarray, u: np.ndarray, radius: np.ndarray, walls: Walls) -> np.ndarray:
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
    >>> from buvc.environment import Environment, Polygon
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


def cast_numpy(p: np.ndarray, u: np.ndarray, radius: np.ndarray, walls: Walls) -> np.ndarray:
    """The numpy :func:`cast` (``p (m, 2)``, ``u (m, k, 2)``, ``radius (m,)``), in blocks."""
    m, k = u.shape[:2]
    best = np.full((m, k), np.inf)
    s = len(walls.a) * 2 + len(walls.radii)
    if s == 0 or m == 0:
        return best
    rows = max(1, BLOCK // max(k * s, 1))
    for lo in range(0, m, rows):
        sl = slice(lo, lo + rows)
        pp, uu, rr = p[sl], u[sl], radius[sl]
        out = best[sl]
        if len(walls.a):
            np.minimum(out, _hit_capsules(pp, uu, rr, walls), out=out)
            np.minimum(out, _hit_discs(pp, uu, walls.a, rr[:, None]), out=out)
        if len(walls.radii):
            np.minimum(
                out, _hit_discs(pp, uu, walls.centres, walls.radii[None] + rr[:, None]), out=out
            )
    return best


def _hit_discs(p, u, centres, radii) -> np.ndarray:
    """First ``t >= 0`` at which ``p + t u`` enters each disc, minimised over discs.

    ``radii`` is ``(m, s)``: per robot and disc.
    """
    wx = p[:, 0, None] - centres[None, :, 0]  # (m, s)
    wy = p[:, 1, None] - centres[None, :, 1]
    bq = u[..., 0, None] * wx[:, None] + u[..., 1, None] * wy[:, None]  # (m, k, s)
    cq = (wx * wx + wy * wy - radii * radii)[:, None]
    disc = bq * bq - cq
    root = -bq - np.sqrt(np.maximum(disc, 0.0))
    # Only approaching hits count; a start on the rim moving outward is free.
    hit = (disc > 0) & (bq < 0) & (root >= -1e-12)
    t = np.where(hit, np.maximum(root, 0.0), np.inf)
    t = np.where((cq < 0) & (bq < 0), 0.0, t)
    return t.min(axis=2, initial=np.inf)


def _hit_capsules(p, u, r, walls: Walls) -> np.ndarray:
    """First contact with the flat sides of each segment's capsule."""
    a, n, tang = walls.a, walls.normal, walls.tangent
    dx = p[:, 0, None] - a[None, :, 0]  # (m, s)
    dy = p[:, 1, None] - a[None, :, 1]
    dist0 = dx * n[None, :, 0] + dy * n[None, :, 1]
    speed = u[..., 0, None] * n[None, None, :, 0] + u[..., 1, None] * n[None, None, :, 1]
    # Move toward the segment's line: touch when |signed distance| = r.
    approaching = speed * np.sign(dist0)[:, None] < 0
    with np.errstate(over="ignore", invalid="ignore"):
        t = (np.abs(dist0) - r[:, None])[:, None] / np.where(approaching, np.abs(speed), 1.0)
    t = np.maximum(t, 0.0)
    qx = dx[:, None] + t * u[..., 0, None]  # q - a
    qy = dy[:, None] + t * u[..., 1, None]
    along = (qx * tang[None, None, :, 0] + qy * tang[None, None, :, 1]) / np.where(
        walls.ok, walls.length, 1.0
    )
    valid = approaching & walls.ok & (along >= 0) & (along <= 1)
    return np.where(valid, t, np.inf).min(axis=2, initial=np.inf)


def cell_limits(p, steps, vertices, counts, ranges=None, centres=None) -> np.ndarray:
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
    p,
    steps,
    radii,
    walls: Walls,
    vertices=None,
    counts=None,
    ranges=None,
    centres=None,
    margin: float = 1e-9,
) -> tuple[np.ndarray, np.ndarray]:
    """The part of each ``step`` from ``p`` that stays in the robot's cell and safe set.

    Each robot's disc stops ``margin`` short of any wall. Without ``vertices`` only
    the walls (and ``ranges``, if given) limit the steps. Returns the allowed steps
    and whether each was shortened.

    Examples
    --------
    >>> from buvc.environment import Environment, Polygon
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


def ray_cast(p, directions, radius: float, env) -> np.ndarray:
    """:func:`cast` for one robot at ``p`` along ``(k, 2)`` unit ``directions``."""
    u = np.asarray(directions, float).reshape(1, -1, 2)
    return cast(np.asarray(p, float)[None], u, np.array([float(radius)]), walls_of(env))[0]


def safe_step(
    p, step, radius: float, env, vertices, cell_range: float = np.inf, margin: float = 1e-9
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
