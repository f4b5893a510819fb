"""The exact engine: every cell as a shapely polygon, integrals by quadrature.

An independent computation of the cells of docs/method.md used to cross-check the grid
engine. A cell is built straight from the formula: the region's bounding box
clipped by one half-plane per neighbour (exact arithmetic on the vertices,
tracking which robot made each edge), intersected with the free space F and
the cell-range disk, minus the invisible set (:mod:`buvc.visibility_exact`).

Circles (obstacles and the range disk) become regular ``4 quad_segs``-gons
whose circumradius is enlarged so that their area equals the circle's; the
remaining error is that of the chord slivers cut by a cell boundary,
``~ r^2 (pi / 2 quad_segs)^3`` per cut.

Integrals are exact to rounding for polynomial densities (constant, linear
where it is not clipped, linear clipped at its zero line, which is a polygon
cut; bilinear pieces of an :class:`~buvc.density.ArrayDensity`) and adaptive
(:func:`buvc.quadrature.integrate_adaptive`) for the others.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely

from .density import ArrayDensity, LinearDensity
from .environment import Circle, Environment
from .geometry import point_segment_distance
from .partition import Partition
from .quadrature import (
    integrate_adaptive,
    integrate_triangles,
    refine_to_edge,
    triangle_areas,
    triangle_rule,
)
from .robots import Robots
from .scenario import CellSettings
from .visibility_exact import boundary_segments, visible_part

BOX = -1  # label of an edge of the bounding box


# --------------------------------------------------------------------------- half-planes


def pair_halfplanes(
    positions: np.ndarray, radii: np.ndarray, uncertainties: np.ndarray, i: int, js: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Robot ``i``'s constraints from robots ``js`` as ``n . (q - p_i) <= t``.

    ``2 (p_j - p_i) . q <= |p_j|^2 - |p_i|^2 - w_ij`` divided by ``2 D`` and
    shifted to ``p_i``: ``n = (p_j - p_i) / D``, ``t = (D^2 - w_ij) / (2 D)``,
    which is ``t_ij = (1 + Delta/2)(D - r_i - r_j) / 2``. Coincident robots
    (``D = 0``, where the constraint reads ``0 <= 0``) must not be passed.

    Returns
    -------
    ``(normals (m, 2), offsets (m,))``.
    """
    js = np.asarray(js, int)
    d = positions[js] - positions[i]
    dist = np.hypot(d[:, 0], d[:, 1])
    delta = uncertainties[i] - uncertainties[js]
    w = (1.0 + delta / 2.0) * (radii[i] + radii[js]) * dist - (delta / 2.0) * dist**2
    return d / dist[:, None], (dist**2 - w) / (2.0 * dist)


def clip_convex(
    vertices: np.ndarray, labels: np.ndarray, normal, offset: float, label: int
) -> tuple[np.ndarray, np.ndarray]:
    """Clip a convex polygon by the half-plane ``normal . q <= offset``.

    ``labels[k]`` names the constraint of the edge from vertex ``k`` to
    ``k + 1``; the new edge along the clipping line gets ``label``.
    """
    s = vertices @ np.asarray(normal, float) - offset
    if np.all(s <= 0.0):
        return vertices, labels
    if np.all(s > 0.0):
        return np.empty((0, 2)), np.empty(0, int)
    out_v, out_l = [], []
    k = len(vertices)
    for a in range(k):
        b = (a + 1) % k
        if s[a] <= 0.0:
            out_v.append(vertices[a])
            if s[b] <= 0.0:
                out_l.append(labels[a])
            elif s[a] == 0.0:  # the edge leaves from a vertex on the line
                out_l.append(label)
            else:
                out_l.append(labels[a])
                t = s[a] / (s[a] - s[b])
                out_v.append(vertices[a] + t * (vertices[b] - vertices[a]))
                out_l.append(label)
        elif s[b] < 0.0:  # (an entry exactly at b is b itself, added next)
            t = s[a] / (s[a] - s[b])
            out_v.append(vertices[a] + t * (vertices[b] - vertices[a]))
            out_l.append(labels[a])
    return np.array(out_v), np.array(out_l, int)


def convex_cell(
    box: tuple[float, float, float, float],
    origin: np.ndarray,
    normals: np.ndarray,
    offsets: np.ndarray,
    labels: np.ndarray,
    eps: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """The box ``(xmin, ymin, xmax, ymax)`` cut by ``normals . (q - origin) <= offsets``.

    Returns the CCW vertices ``(k, 2)`` (empty when infeasible) and the label of
    each edge ``k -> k + 1`` (``BOX`` for the box); edges not longer than ``eps``
    are dropped.
    """
    xmin, ymin, xmax, ymax = box
    v = np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax]], float)
    lab = np.full(4, BOX)
    origin = np.asarray(origin, float)
    for k in np.argsort(offsets, kind="stable"):
        v, lab = clip_convex(v, lab, normals[k], offsets[k] + normals[k] @ origin, labels[k])
        if len(v) == 0:
            break
    if len(v):
        length = np.hypot(*(np.roll(v, -1, axis=0) - v).T)
        keep = length > eps
        v, lab = v[keep], lab[keep]
    if len(v) < 3:
        return np.empty((0, 2)), np.empty(0, int)
    return v, lab


def round_polygon(center, radius: float, quad_segs: int):
    """A regular ``4 quad_segs``-gon with the area of the disc (empty if ``radius <= 0``)."""
    if radius <= 0.0:
        return shapely.Polygon()
    theta = 2.0 * np.pi / (4 * quad_segs)
    scale = np.sqrt(theta / np.sin(theta))
    return Circle(tuple(center), radius * scale).to_shapely(quad_segs)


# --------------------------------------------------------------------------- integrals


def triangulate(geometry) -> np.ndarray:
    """The polygons of a geometry as ``(t, 3, 2)`` triangles (constrained Delaunay)."""
    parts = shapely.get_parts(np.atleast_1d(geometry))
    polys = []
    while len(parts):
        tid = shapely.get_type_id(parts)
        polys.append(parts[tid == 3])
        parts = shapely.get_parts(parts[(tid == 6) | (tid == 7)])
    polys = np.concatenate(polys) if polys else np.empty(0, object)
    polys = polys[~shapely.is_empty(polys)]
    if len(polys) == 0:
        return np.empty((0, 3, 2))
    tris = shapely.get_parts(shapely.constrained_delaunay_triangles(polys))
    return shapely.get_coordinates(tris).reshape(-1, 4, 2)[:, :3].copy()


def polygonal(geometry):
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


def _halfplane_polygon(bounds, normal, offset: float):
    """The box ``bounds`` (slightly enlarged) cut by ``normal . q <= offset``."""
    xmin, ymin, xmax, ymax = bounds
    pad = 1e-6 * max(xmax - xmin, ymax - ymin, 1.0)
    box = (xmin - pad, ymin - pad, xmax + pad, ymax + pad)
    v, _ = convex_cell(box, np.zeros(2), np.asarray(normal, float)[None], np.array([offset]),
                       np.array([0]))
    return shapely.Polygon(v) if len(v) else shapely.Polygon()


def _grid_pieces(geometry, density: ArrayDensity) -> np.ndarray:
    """Triangles of ``geometry`` cut along the sample lines of an array density.

    Between the lines through consecutive sample centres the bilinear
    interpolant is a polynomial of degree 2 (outside them, constant along one
    axis), so each piece is integrated exactly.
    """
    ny, nx = density.values.shape
    xmin, ymin, xmax, ymax = density.bounds
    gx0, gy0, gx1, gy1 = geometry.bounds

    def edges(lo, hi, n, a, b):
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
    cut = triangulate(shapely.intersection(rest, geometry)) if len(rest) else np.empty((0, 3, 2))
    return np.concatenate([full, cut])


def cell_integrals(geometry, p, density, rtol: float = 1e-9, length_scale: float = 1.0):
    """Area, mass, centroid and cost of one cell.

    Parameters
    ----------
    geometry
        The cell (shapely).
    p
        The robot's position (the cost is ``int rho |q - p|^2``).
    density
        A :mod:`buvc.density` value (or any ``rho(x, y)`` callable).
    rtol
        Relative tolerance of the adaptive quadrature (non-polynomial densities).
    length_scale
        Pre-refinement edge length when the density has no ``length_scale``.

    Returns
    -------
    ``(area, mass, centroid (2,), cost)``; the centroid is ``p`` when the mass is 0.
    """
    p = np.asarray(p, float)
    tri = triangulate(geometry)
    area = float(triangle_areas(tri).sum())
    if len(tri) == 0:
        return 0.0, 0.0, p.copy(), 0.0

    def f(x, y):
        rho = density(x, y)
        dx, dy = x - p[0], y - p[1]
        return np.stack([rho, dx * rho, dy * rho, (dx * dx + dy * dy) * rho])

    degree = getattr(density, "polynomial_degree", None)
    if isinstance(density, LinearDensity) and not density.is_positive_on(geometry.bounds):
        g = -np.asarray(density.gradient, float)
        if np.any(g != 0.0):
            keep = _halfplane_polygon(geometry.bounds, g, float(density.offset))
            tri = triangulate(shapely.intersection(geometry, keep))
        elif density.offset <= 0.0:
            tri = tri[:0]
    if isinstance(density, ArrayDensity):
        tri, degree = _grid_pieces(geometry, density), 2
    if degree is not None:
        vals = integrate_triangles(tri, f, triangle_rule(degree + 2)).sum(axis=1)
    else:
        h = float(getattr(density, "length_scale", length_scale))
        vals = integrate_adaptive(refine_to_edge(tri, h), f, rtol=rtol)
    mass = float(vals[0])
    centroid = p + vals[1:3] / mass if mass > 0.0 else p.copy()
    return area, mass, centroid, float(vals[3])


# --------------------------------------------------------------------------- engine


@dataclass(frozen=True)
class ExactCell:
    """One robot's exact cell and its integrals."""

    index: int
    geometry: object
    polygon: np.ndarray
    neighbors: tuple[int, ...]
    area: float
    mass: float
    centroid: np.ndarray
    cost: float


@dataclass(frozen=True, eq=False)
class ExactEngine:
    """Cells as shapely polygons (docs/method.md) with accurate integrals.

    Parameters
    ----------
    environment
        Region and obstacles.
    density
        The density rho.
    quad_segs
        Segments per quarter circle for circle obstacles and range disks.
    rtol
        Relative tolerance of the adaptive quadrature.

    Examples
    --------
    >>> from buvc.environment import Polygon
    >>> from buvc.density import ConstantDensity
    >>> eng = ExactEngine(Environment(Polygon.rectangle(0, 0, 2, 1)), ConstantDensity())
    >>> part = eng.partition(Robots.make([[0.5, 0.5], [1.5, 0.5]]), CellSettings("voronoi"))
    >>> [float(a) for a in part.areas], part.neighbors
    ([1.0, 1.0], ((1,), (0,)))
    """

    environment: Environment
    density: object
    quad_segs: int = 128
    rtol: float = 1e-9
    _free: object = field(init=False, repr=False)
    _segments: tuple = field(init=False, repr=False)
    _eps: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        env = self.environment
        free = env.region.to_shapely()
        obst = [
            round_polygon(o.center, o.radius, self.quad_segs) if isinstance(o, Circle)
            else o.to_shapely()
            for o in env.obstacles
        ]
        if obst:
            free = shapely.difference(free, shapely.union_all(obst))
        shapely.prepare(free)
        object.__setattr__(self, "_free", free)
        object.__setattr__(self, "_segments", boundary_segments(env))
        object.__setattr__(self, "_eps", 1e-12 * max(env.size, 1.0))

    @property
    def free_geometry(self):
        """F with circles as area-preserving polygons."""
        return self._free

    def _candidates(self, robots: Robots, i: int, cells: CellSettings) -> np.ndarray:
        d = np.hypot(*(robots.positions - robots.positions[i]).T)
        ok = d > 0.0
        link = cells.link_ranges(robots)
        if link is not None:  # neighbours hear each other: |p_i - p_j| <= min(r_c,i, r_c,j)
            rc = np.broadcast_to(np.asarray(link, float), d.shape)
            ok &= d <= np.minimum(rc, rc[i])
        return np.flatnonzero(ok)

    def cell(self, robots: Robots, i: int, cells: CellSettings) -> ExactCell:
        """Robot ``i``'s cell with its integrals.

        ``neighbors`` are the robots whose half-plane makes an edge of the
        convex cell (bounding box and half-planes) that reaches into the range
        disc when there is one; ``polygon`` is that convex cell cut by the
        range disc's polygon.
        """
        p = robots.positions[i]
        js = self._candidates(robots, i, cells)
        radii = cells.effective_radii(robots)
        lams = cells.effective_uncertainties(robots)
        normals, offsets = pair_halfplanes(robots.positions, radii, lams, i, js)
        verts, labels = convex_cell(self.environment.bounds, p, normals, offsets, js, self._eps)
        ranges = cells.ranges(robots)
        made = labels != BOX
        if ranges is not None and len(verts):
            # An edge of the cell only if it reaches into the range disc.
            made &= point_segment_distance(p, verts, np.roll(verts, -1, axis=0))[0] < ranges[i]
        neighbors = tuple(sorted({int(j) for j in labels[made]}))
        geom = shapely.Polygon(verts) if len(verts) else shapely.Polygon()
        if ranges is not None and not geom.is_empty:
            geom = shapely.intersection(geom, round_polygon(p, float(ranges[i]), self.quad_segs))
            polygon = _ccw_vertices(geom)
        else:
            polygon = verts
        if not geom.is_empty:
            geom = shapely.intersection(geom, self._free)
        if cells.visibility and not geom.is_empty:
            if self.environment.contains(p[:1], p[1:])[0]:
                env = self.environment
                geom = visible_part(geom, p, self._segments, env.circles)
            else:
                geom = shapely.Polygon()
        geom = polygonal(geom)
        area, mass, centroid, cost = cell_integrals(
            geom, p, self.density, self.rtol, self.environment.size / 4.0
        )
        return ExactCell(i, geom, polygon, neighbors, area, mass, centroid, cost)

    def partition(self, robots: Robots, cells: CellSettings) -> Partition:
        """Every robot's cell (:class:`~buvc.partition.Partition` with ``engine="exact"``)."""
        out = [self.cell(robots, i, cells) for i in range(robots.n)]
        return Partition(
            engine="exact",
            positions=np.array(robots.positions, float),
            areas=np.array([c.area for c in out], float),
            masses=np.array([c.mass for c in out], float),
            centroids=np.array([c.centroid for c in out], float).reshape(-1, 2),
            costs=np.array([c.cost for c in out], float),
            neighbors=tuple(c.neighbors for c in out),
            polygons=tuple(c.polygon for c in out),
            geometries=tuple(c.geometry for c in out),
        )


def _ccw_vertices(geom) -> np.ndarray:
    """CCW exterior vertices (not closed) of a convex polygon, ``(0, 2)`` if empty."""
    if geom.is_empty or geom.geom_type != "Polygon":
        return np.empty((0, 2))
    ring = np.asarray(geom.exterior.coords)[:-1]
    x, y = ring[:, 0], ring[:, 1]
    if np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)) < 0:
        ring = ring[::-1]
    return ring.copy()
