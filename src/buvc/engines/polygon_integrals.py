"""Integrals over polygons: area, mass, centroid and cost of one exact cell.

Integrals are exact to rounding for polynomial densities (constant, linear
where it is not clipped, linear clipped at its zero line, which is a polygon
cut; bilinear pieces of an :class:`~buvc.world.density.ArrayDensity`) and adaptive
(:func:`buvc.engines.quadrature.integrate_adaptive`) for the others. The few polygon
overlays here (a cell cut by a density's zero line or by sample lines) take the
caller's snap-rounding ``grid_size`` (docs/method.md, "Cells, weights and buffers").
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np
import shapely
from numpy.typing import ArrayLike

from buvc.cells.halfplanes import BOX, clip_polygons
from buvc.engines.quadrature import (
    integrate_adaptive,
    integrate_triangles,
    refine_to_edge,
    triangle_areas,
    triangle_rule,
)
from buvc.world.density import ArrayDensity, LinearDensity

if TYPE_CHECKING:
    from shapely.geometry.base import BaseGeometry

__all__ = ["cell_integrals", "polygonal", "triangulate"]


def triangulate(geometry: BaseGeometry | np.ndarray) -> np.ndarray:
    """The polygons of a geometry as ``(t, 3, 2)`` triangles (constrained Delaunay)."""
    parts = shapely.get_parts(np.atleast_1d(geometry))
    found = []
    while len(parts):
        tid = shapely.get_type_id(parts)
        found.append(parts[tid == 3])
        parts = shapely.get_parts(parts[(tid == 6) | (tid == 7)])
    polys = np.concatenate(found) if found else np.empty(0, object)
    polys = polys[~shapely.is_empty(polys)]
    if len(polys) == 0:
        return np.empty((0, 3, 2))
    tris = shapely.get_parts(shapely.constrained_delaunay_triangles(polys))
    return shapely.get_coordinates(tris).reshape(-1, 4, 2)[:, :3].copy()


def polygonal(geometry: BaseGeometry) -> BaseGeometry:
    """The polygons of a geometry as one Polygon or MultiPolygon (lines and points dropped)."""
    if geometry.geom_type in ("Polygon", "MultiPolygon"):
        return geometry
    parts = shapely.get_parts(geometry)
    polys = []
    for g in parts:
        if g.geom_type == "Polygon" and not g.is_empty:
            polys.append(g)
        elif g.geom_type in ("MultiPolygon", "GeometryCollection"):
            polys.extend(shapely.get_parts(polygonal(g)))
    if not polys:
        return shapely.Polygon()
    return polys[0] if len(polys) == 1 else shapely.MultiPolygon(polys)


def _halfplane_polygon(
    bounds: tuple[float, float, float, float], normal: ArrayLike, offset: float
) -> BaseGeometry:
    """The box ``bounds`` (slightly enlarged) cut by ``normal . q <= offset``."""
    xmin, ymin, xmax, ymax = bounds
    pad = 1e-6 * max(xmax - xmin, ymax - ymin, 1.0)
    box = np.array(
        [
            [xmin - pad, ymin - pad],
            [xmax + pad, ymin - pad],
            [xmax + pad, ymax + pad],
            [xmin - pad, ymax + pad],
        ]
    )
    v, count, _ = clip_polygons(
        box[None],
        np.array([4]),
        np.full((1, 4), BOX),
        np.asarray(normal, float)[None],
        np.array([float(offset)]),
        np.array([True]),
        np.array([BOX]),
    )
    return shapely.Polygon(v[0, : count[0]]) if count[0] else shapely.Polygon()


def _grid_pieces(
    geometry: BaseGeometry, density: ArrayDensity, grid_size: float | None = None
) -> np.ndarray:
    """Triangles of ``geometry`` cut along the sample lines of an array density.

    Between the lines through consecutive sample centres the bilinear
    interpolant is a polynomial of degree 2 (outside them, constant along one
    axis), so each piece is integrated exactly.
    """
    ny, nx = density.values.shape
    xmin, ymin, xmax, ymax = density.bounds
    gx0, gy0, gx1, gy1 = geometry.bounds

    def edges(lo: float, hi: float, n: int, a: float, b: float) -> np.ndarray:
        c = lo + (np.arange(n) + 0.5) * (hi - lo) / n
        return np.concatenate([[a], c[(c > a) & (c < b)], [b]])

    xe = edges(xmin, xmax, nx, gx0, gx1)
    ye = edges(ymin, ymax, ny, gy0, gy1)
    x0, y0 = (g.ravel() for g in np.meshgrid(xe[:-1], ye[:-1]))
    x1, y1 = (g.ravel() for g in np.meshgrid(xe[1:], ye[1:]))
    boxes = shapely.box(x0, y0, x1, y1)
    shapely.prepare(geometry)
    inside = shapely.contains_properly(geometry, boxes)
    lo = np.stack([x0, y0], axis=1)[inside]
    hi = np.stack([x1, y1], axis=1)[inside]
    lohi = np.stack([hi[:, 0], lo[:, 1]], axis=1)
    hilo = np.stack([lo[:, 0], hi[:, 1]], axis=1)
    full = np.concatenate([np.stack([lo, lohi, hi], 1), np.stack([lo, hi, hilo], 1)])
    rest = boxes[~inside]
    rest = rest[shapely.intersects(geometry, rest)]
    shapely.destroy_prepared(geometry)
    if not len(rest):
        return full
    cut = triangulate(shapely.intersection(rest, geometry, grid_size=grid_size))
    return np.concatenate([full, cut])


def cell_integrals(
    geometry: BaseGeometry,
    p: ArrayLike,
    density: Callable[[np.ndarray, np.ndarray], np.ndarray],
    rtol: float = 1e-9,
    length_scale: float = 1.0,
    grid_size: float | None = None,
) -> tuple[float, float, np.ndarray, float]:
    """Area, mass, centroid and cost of one cell.

    Parameters
    ----------
    geometry
        The cell (shapely).
    p
        The robot's position (the cost is ``int rho |q - p|^2``).
    density
        A :mod:`buvc.world.density` value (or any ``rho(x, y)`` callable).
    rtol
        Relative tolerance of the adaptive quadrature (non-polynomial densities).
    length_scale
        Pre-refinement edge length when the density has no ``length_scale``.
    grid_size
        Snap-rounding grid of the overlays that cut the cell (``None``: none).

    Returns
    -------
    ``(area, mass, centroid (2,), cost)``; the centroid is ``p`` when the mass is 0.
    """
    p = np.asarray(p, float)
    tri = triangulate(geometry)
    area = float(triangle_areas(tri).sum())
    if len(tri) == 0:
        return 0.0, 0.0, p.copy(), 0.0

    def f(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        rho = density(x, y)
        dx, dy = x - p[0], y - p[1]
        return np.stack([rho, dx * rho, dy * rho, (dx * dx + dy * dy) * rho])

    degree = getattr(density, "polynomial_degree", None)
    if isinstance(density, LinearDensity) and not density.is_positive_on(geometry.bounds):
        g = -np.asarray(density.gradient, float)
        if np.any(g != 0.0):
            keep = _halfplane_polygon(geometry.bounds, g, float(density.offset))
            tri = triangulate(shapely.intersection(geometry, keep, grid_size=grid_size))
        elif density.offset <= 0.0:
            tri = tri[:0]
    if isinstance(density, ArrayDensity):
        tri, degree = _grid_pieces(geometry, density, grid_size), 2
    if degree is not None:
        vals = integrate_triangles(tri, f, triangle_rule(degree + 2)).sum(axis=1)
    else:
        h = float(getattr(density, "length_scale", length_scale))
        vals = integrate_adaptive(refine_to_edge(tri, h), f, rtol=rtol)
    mass = float(vals[0])
    centroid = p + vals[1:3] / mass if mass > 0.0 else p.copy()
    return area, mass, centroid, float(vals[3])
