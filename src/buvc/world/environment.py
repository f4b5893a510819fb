"""The region Q, its obstacles O and the free space F = Q minus O.

Shapes are frozen dataclasses over numpy arrays. Circles stay exact circles for
the grid engine and for distances; they become fine polygons only where
shapely needs them (``quad_segs`` segments per quarter circle).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import numpy as np
import shapely
from numpy.typing import ArrayLike

from buvc.world.boundary import BoundaryPart, Walls, boundary_pieces
from buvc.world.geometry import point_segment_distance, polygon_edges

if TYPE_CHECKING:
    from shapely.geometry.base import BaseGeometry

__all__ = ["Circle", "Environment", "Polygon", "QUAD_SEGS", "Shape"]

QUAD_SEGS = 64


@dataclass(frozen=True)
class Circle:
    """A disc obstacle."""

    center: tuple[float, float]
    radius: float

    def to_shapely(self, quad_segs: int = QUAD_SEGS) -> BaseGeometry:
        return shapely.Point(self.center).buffer(self.radius, quad_segs=quad_segs)


@dataclass(frozen=True, eq=False)
class Polygon:
    """A simple polygon, optionally with holes (each ring ``(k, 2)``, not closed)."""

    exterior: np.ndarray
    holes: tuple[np.ndarray, ...] = ()

    def __post_init__(self) -> None:
        ext = _open_ring(self.exterior)
        holes = tuple(_open_ring(h) for h in self.holes)
        object.__setattr__(self, "exterior", ext)
        object.__setattr__(self, "holes", holes)

    @classmethod
    def rectangle(cls, xmin: float, ymin: float, xmax: float, ymax: float) -> Polygon:
        return cls(np.array([[xmin, ymin], [xmax, ymin], [xmax, ymax], [xmin, ymax]], float))

    def to_shapely(self, quad_segs: int = QUAD_SEGS) -> BaseGeometry:
        return shapely.Polygon(self.exterior, [h for h in self.holes])

    @property
    def rings(self) -> tuple[np.ndarray, ...]:
        return (self.exterior, *self.holes)

    @cached_property
    def is_rectangle(self) -> bool:
        e = self.exterior
        if self.holes or len(e) != 4:
            return False
        xs, ys = np.unique(e[:, 0]), np.unique(e[:, 1])
        return len(xs) == 2 and len(ys) == 2


Shape = Circle | Polygon


#: Up to this many circle obstacles a loop over them is fastest; beyond, a k-d tree
#: of the points finds each circle's few points (100,000 dust-sized circles: a
#: loop took minutes).
_LOOP_CIRCLES = 64


def _in_circles(x: ArrayLike, y: ArrayLike, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Whether each point lies strictly inside one of the circles (boundary: outside).

    >>> _in_circles(np.array([0.0, 1.0, 3.0]), np.zeros(3), np.array([[0.0, 0.0]]), np.ones(1))
    array([ True, False, False])
    """
    from scipy.spatial import cKDTree

    shape = np.shape(x)
    pts = np.column_stack([np.ravel(x), np.ravel(y)])
    hit = np.zeros(len(pts), dtype=bool)
    if len(pts) == 0:
        return hit.reshape(shape)
    near = cKDTree(pts).query_ball_point(centres, radii)
    sizes = np.fromiter((len(n) for n in near), int, len(near))
    if sizes.sum():
        idx = np.concatenate([np.asarray(n, int) for n in near if n])
        owner = np.repeat(np.arange(len(radii)), sizes)
        d2 = ((pts[idx] - centres[owner]) ** 2).sum(axis=1)
        hit[idx[d2 < radii[owner] ** 2]] = True  # strictly inside, as the loop's test
    return hit.reshape(shape)


def _open_ring(ring: ArrayLike) -> np.ndarray:
    r = np.array(ring, dtype=float).reshape(-1, 2)
    if len(r) > 1 and np.array_equal(r[0], r[-1]):
        r = r[:-1]
    r.setflags(write=False)
    return r


@dataclass(frozen=True, eq=False)
class Environment:
    """A coverage region with static obstacles.

    It is immutable, so what depends only on the world (bounds, boundary edges and
    circles, the ray-cast walls, the boundary's pieces) is computed on first use and
    kept: a run never recomputes it per iteration.

    Examples
    --------
    >>> env = Environment(Polygon.rectangle(0, 0, 5, 5), (Circle((2.5, 3.0), 0.6),))
    >>> bool(env.contains(np.array([1.0]), np.array([1.0]))[0])
    True
    >>> round(env.free_area, 3)
    23.869
    """

    region: Polygon
    obstacles: tuple[Shape, ...] = field(default=())

    @cached_property
    def bounds(self) -> tuple[float, float, float, float]:
        e = self.region.exterior
        return (
            float(e[:, 0].min()),
            float(e[:, 1].min()),
            float(e[:, 0].max()),
            float(e[:, 1].max()),
        )

    @cached_property
    def size(self) -> float:
        """The larger side of the bounding box: the region's length scale."""
        xmin, ymin, xmax, ymax = self.bounds
        return max(xmax - xmin, ymax - ymin)

    @cached_property
    def free_geometry(self) -> BaseGeometry:
        """F = Q minus O as a shapely geometry (circles as fine polygons)."""
        geom = self.region.to_shapely()
        if self.obstacles:
            geom = geom.difference(shapely.union_all([o.to_shapely() for o in self.obstacles]))
        return geom

    @cached_property
    def free_area(self) -> float:
        """Area of F with circles exact (polygon obstacles assumed disjoint)."""
        area = self.region.to_shapely().area
        polys = [o.to_shapely() for o in self.obstacles if isinstance(o, Polygon)]
        if polys:
            area -= shapely.union_all(polys).intersection(self.region.to_shapely()).area
        for c in self.circles_list:
            area -= np.pi * c.radius**2
        return float(area)

    @cached_property
    def circles_list(self) -> tuple[Circle, ...]:
        return tuple(o for o in self.obstacles if isinstance(o, Circle))

    @cached_property
    def circles(self) -> tuple[np.ndarray, np.ndarray]:
        """Circle obstacles as ``(centres (c, 2), radii (c,))``."""
        cs = self.circles_list
        return (
            np.array([c.center for c in cs], float).reshape(-1, 2),
            np.array([c.radius for c in cs], float),
        )

    @cached_property
    def rings(self) -> tuple[np.ndarray, ...]:
        """Every ring of F's boundary: the region's, then each polygon obstacle's."""
        rings = list(self.region.rings)
        for o in self.obstacles:
            if isinstance(o, Polygon):
                rings.extend(o.rings)
        return tuple(rings)

    @cached_property
    def segments(self) -> tuple[np.ndarray, np.ndarray]:
        """Every straight boundary edge of F: the region's rings and polygon obstacles.

        Returns ``(a, b)``, each ``(s, 2)``.
        """
        starts, ends = zip(*(polygon_edges(r) for r in self.rings), strict=True)
        return np.concatenate(starts), np.concatenate(ends)

    @cached_property
    def walls(self) -> Walls:
        """The boundary prepared for ray casts (:class:`buvc.world.boundary.Walls`), built once."""
        return Walls.of(self)

    @cached_property
    def boundary_parts(self) -> tuple[BoundaryPart, ...]:
        """The connected pieces of the boundary (:func:`buvc.world.boundary.boundary_pieces`):
        rings, then circles, built once."""
        return boundary_pieces(self.rings, self.circles)

    @cached_property
    def _region_prepared(self) -> BaseGeometry:
        g = self.region.to_shapely()
        shapely.prepare(g)
        return g

    @cached_property
    def _polygon_obstacles_prepared(self) -> BaseGeometry | None:
        polys = [o.to_shapely() for o in self.obstacles if isinstance(o, Polygon)]
        if not polys:
            return None
        g = shapely.union_all(polys)
        shapely.prepare(g)
        return g

    def contains(self, x: ArrayLike, y: ArrayLike) -> np.ndarray:
        """Whether points are in the free space F (boundary counts as inside Q, outside O)."""
        x = np.asarray(x, float)
        y = np.asarray(y, float)
        if self.region.is_rectangle:
            xmin, ymin, xmax, ymax = self.bounds
            inside = (x >= xmin) & (x <= xmax) & (y >= ymin) & (y <= ymax)
        else:
            inside = shapely.intersects_xy(self._region_prepared, x, y)
        centres, radii = self.circles
        if len(radii) <= _LOOP_CIRCLES:
            for c, r in zip(centres, radii, strict=True):
                inside &= (x - c[0]) ** 2 + (y - c[1]) ** 2 >= r * r
        else:
            inside &= ~_in_circles(x, y, centres, radii)
        obst = self._polygon_obstacles_prepared
        if obst is not None:
            inside &= ~shapely.contains_xy(obst, x, y)
        return inside

    def clearance(self, points: ArrayLike) -> np.ndarray:
        """Signed distance from points to the boundary of F: positive inside F.

        A robot of radius ``r`` centred at ``p`` is clear of every obstacle and of
        the region's edge iff ``clearance(p) >= r``.
        """
        pts = np.asarray(points, float).reshape(-1, 2)
        a, b = self.segments
        d = point_segment_distance(pts, a, b).min(axis=1) if len(a) else np.full(len(pts), np.inf)
        centres, radii = self.circles
        if len(radii):
            dc = np.hypot(*(pts[:, None, :] - centres[None]).transpose(2, 0, 1)) - radii[None]
            d = np.minimum(d, np.abs(dc).min(axis=1))
        sign = np.where(self.contains(pts[:, 0], pts[:, 1]), 1.0, -1.0)
        return sign * d
