"""Exact visibility: the invisible set S_i as a union of shadow polygons.

A point ``q`` is invisible from ``p`` when the segment ``p q`` leaves the free
space F. Leaving F means crossing its boundary from the free side, so only the
*front-facing* straight edges of F (``p`` strictly on their free side) and the
circle obstacles cast shadows; a point beyond a reflex corner of the region is
either outside the region or behind the edge through which ``p q`` leaves it.
When ``p`` lies on an edge (or a circle), the open half-plane on the edge's
non-free side (beyond the tangent) is invisible too.

Every shadow is a star-shaped polygon from ``p``: the caster's near side and a
fan of far points at distance ``far`` along rays from ``p`` (at most 30 degrees
apart, so the far side lies beyond ``0.96 far`` from ``p``).

Degenerate input never reaches an overlay (issue 22: a cell meeting F along a
line made GEOS raise "Overlay input is mixed-dimension"): the cell is reduced to
its polygons first, shadows of (near) zero width -- an edge seen end-on, a
tangent cone of a disc seen from its rim -- are dropped, as they hide no area,
and every overlay's result is reduced to its polygons again.
"""

from __future__ import annotations

import numpy as np
import shapely

from buvc.engines.polygon_integrals import polygonal
from buvc.world.environment import Environment, Polygon
from buvc.world.geometry import point_segment_distance

FAN = 7  # far points per shadow; the widest fan (just under pi) gets steps < pi / 6


def _ring_oriented(ring: np.ndarray, ccw: bool) -> np.ndarray:
    x, y = ring[:, 0], ring[:, 1]
    signed = float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    return ring if (signed > 0) == ccw else ring[::-1]


def boundary_segments(environment: Environment) -> tuple[np.ndarray, np.ndarray]:
    """Straight boundary edges of F oriented with the free side on their left.

    Returns
    -------
    ``(a, b)``, each ``(s, 2)``: edge ``k`` runs from ``a[k]`` to ``b[k]``.
    """
    rings = [_ring_oriented(environment.region.exterior, True)]
    rings += [_ring_oriented(h, False) for h in environment.region.holes]
    for o in environment.obstacles:
        if isinstance(o, Polygon):
            rings.append(_ring_oriented(o.exterior, False))
            rings += [_ring_oriented(h, True) for h in o.holes]
    a = np.concatenate([r for r in rings]).reshape(-1, 2)
    b = np.concatenate([np.roll(r, -1, axis=0) for r in rings]).reshape(-1, 2)
    keep = np.hypot(*(b - a).T) > 0
    return a[keep], b[keep]


def _fan(p: np.ndarray, theta0: np.ndarray, sweep: np.ndarray, far: float) -> np.ndarray:
    """``(s, FAN, 2)`` far points from angle ``theta0`` to ``theta0 + sweep``."""
    t = theta0[:, None] + sweep[:, None] * np.linspace(0.0, 1.0, FAN)[None]
    return p + far * np.stack([np.cos(t), np.sin(t)], axis=-1)


def segment_shadows(p, a: np.ndarray, b: np.ndarray, far: float) -> np.ndarray:
    """Shadow polygons of segments ``a b`` seen from ``p`` (``p`` off their lines).

    Each is ``a, b`` then the fan of far points from ``b``'s ray back to ``a``'s.
    """
    p = np.asarray(p, float)
    a = np.asarray(a, float).reshape(-1, 2)
    b = np.asarray(b, float).reshape(-1, 2)
    u, v = a - p, b - p
    ta = np.arctan2(u[:, 1], u[:, 0])
    sweep = np.arctan2(u[:, 0] * v[:, 1] - u[:, 1] * v[:, 0], np.einsum("ij,ij->i", u, v))
    fan = _fan(p, ta + sweep, -sweep, far)
    coords = np.concatenate([a[:, None], b[:, None], fan], axis=1)
    return shapely.polygons(coords)


def circle_shadows(p, centers: np.ndarray, radii: np.ndarray, far: float) -> np.ndarray:
    """Tangent-cone shadow polygons of discs seen from ``p`` (``p`` outside them).

    Each is the two tangent points and the fan between the tangent rays; the
    part of the cone in front of the chord of tangency lies inside the disc.
    """
    p = np.asarray(p, float)
    c = np.asarray(centers, float).reshape(-1, 2)
    r = np.asarray(radii, float).reshape(-1)
    d = np.hypot(*(c - p).T)
    alpha = np.arcsin(np.clip(r / d, 0.0, 1.0))
    tc = np.arctan2(c[:, 1] - p[1], c[:, 0] - p[0])
    lt = np.sqrt(np.maximum(d * d - r * r, 0.0))
    t1, t2 = tc - alpha, tc + alpha
    p1 = p + lt[:, None] * np.stack([np.cos(t1), np.sin(t1)], axis=-1)
    p2 = p + lt[:, None] * np.stack([np.cos(t2), np.sin(t2)], axis=-1)
    fan = _fan(p, t2, t1 - t2, far)
    coords = np.concatenate([p1[:, None], p2[:, None], fan], axis=1)
    return shapely.polygons(coords)


def _half_plane(p: np.ndarray, direction: np.ndarray, far: float):
    """The half-plane ``(q - p) . direction >= 0`` clipped to a disc of radius ``far``."""
    t = np.arctan2(direction[1], direction[0])
    fan = _fan(p, np.array([t - np.pi / 2]), np.array([np.pi]), far)[0]
    return shapely.Polygon(fan)


def visible_part(
    geometry,
    p,
    segments: tuple[np.ndarray, np.ndarray],
    circles: tuple[np.ndarray, np.ndarray],
    rel_tol: float = 1e-12,
    grid_size: float | None = None,
):
    """``geometry`` minus the points invisible from ``p``.

    Parameters
    ----------
    geometry
        A shapely geometry; its convex hull together with ``p`` bounds the
        segments ``p q`` that matter, so casters outside it are skipped.
    p
        The viewpoint, assumed to lie in F.
    segments
        Oriented straight edges of F from :func:`boundary_segments`.
    circles
        ``(centres (c, 2), radii (c,))`` disc obstacles.
    rel_tol
        Relative tolerance for "``p`` lies on an edge's line or a circle".
    grid_size
        Snap-rounding grid of the union and difference (``None``: GEOS's floating
        overlay, which nearly coincident edges can break).
    """
    geometry = polygonal(geometry)
    if geometry.is_empty:
        return geometry
    p = np.asarray(p, float)
    hull = shapely.convex_hull(shapely.union(geometry, shapely.Point(p)))
    shapely.prepare(hull)
    xmin, ymin, xmax, ymax = hull.bounds
    corners = np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax]])
    far = 2.0 * float(np.hypot(*(corners - p).T).max()) + 1.0
    shadows = []

    a, b = segments
    if len(a):
        ab = b - a
        length = np.hypot(*ab.T)
        tol = rel_tol * (np.hypot(*(p - a).T) + length)
        cross = ab[:, 0] * (p[1] - a[:, 1]) - ab[:, 1] * (p[0] - a[:, 0])
        front = cross > tol * length
        # From a point on an edge, every direction into its non-free side leaves F.
        on = point_segment_distance(p, a, b)[0] <= tol
        for k in np.flatnonzero(on):
            shadows.append(_half_plane(p, np.array([ab[k, 1], -ab[k, 0]]), far))
        if front.any():
            lines = shapely.linestrings(np.stack([a[front], b[front]], axis=1))
            hit = shapely.intersects(hull, lines)
            if hit.any():
                far_s = max(far, 2.0 * float(np.hypot(*(a[front][hit] - p).T).max()) + 1.0)
                far_s = max(far_s, 2.0 * float(np.hypot(*(b[front][hit] - p).T).max()) + 1.0)
                shadows.extend(segment_shadows(p, a[front][hit], b[front][hit], far_s))

    centers, radii = circles
    if len(radii):
        d = np.hypot(*(np.asarray(centers) - p).T)
        near = shapely.distance(hull, shapely.points(centers)) < radii
        if np.any(near & (d < radii * (1.0 - rel_tol))):
            return shapely.Polygon()
        touching = near & (d <= radii * (1.0 + rel_tol))
        for k in np.flatnonzero(touching):
            shadows.append(_half_plane(p, centers[k] - p, far))
        cast = near & ~touching
        if cast.any():
            far_c = max(far, 2.0 * float((d[cast] + radii[cast]).max()) + 1.0)
            shadows.extend(circle_shadows(p, centers[cast], radii[cast], far_c))

    shadows = proper_shadows(shadows, rel_tol * far * far)
    if not shadows:
        return geometry
    hidden = polygonal(shapely.union_all(shadows, grid_size=grid_size))
    return polygonal(shapely.difference(geometry, hidden, grid_size=grid_size))


def proper_shadows(shadows, min_area: float) -> list:
    """The shadows that are valid polygons of area above ``min_area``.

    A shadow of (near) zero width hides no area; an invalid one (a bow-tie from a
    fan of almost coincident rays) is repaired to its polygons.

    Examples
    --------
    >>> flat = shapely.Polygon([(0, 0), (1, 0), (2, 0)])
    >>> square = shapely.box(0, 0, 1, 1)
    >>> [g.area for g in proper_shadows([flat, square], 1e-12)]
    [1.0]
    """
    out = []
    for g in shadows:
        if not g.is_valid:
            g = polygonal(shapely.make_valid(g))
        if not g.is_empty and g.area > min_area:
            out.append(g)
    return out
