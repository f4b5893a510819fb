"""The exact engine: every cell as a shapely polygon, integrals by quadrature.

An independent computation of the cells of docs/method.md used to cross-check the grid
engine. A cell is built straight from the formula: the region's bounding box
clipped by one half-plane per neighbour (tracking which robot made each edge),
clipped by the cell-range disc, intersected with the free space F, minus the
invisible set (:mod:`buvc.engines.visibility_exact`).

Robustness (docs/method.md, "Cells, weights and buffers"): neighbouring cells
share edges that agree only to the last bits, on which GEOS's overlay is known
to fail. Convex cells are therefore clipped by half-planes with the project's
own clipping routine (no overlay), and every overlay that remains (with F, with
the shadows) snap-rounds to ``grid_size``: ``GRID_SCALE * L`` (``L`` the
region's size) rounded down to a power of ten. Every partition passes
:func:`buvc.engines.partition_check.check_cells`. Overlay inputs are reduced to
their polygons (a cell that meets F along a line, a shadow of zero width, are
dropped, :mod:`buvc.engines.visibility_exact`); should an overlay still fail, or
the self-check find cells that do not tile F, the partition is computed once more
on the coarser grid ``FALLBACK_SCALE * L`` before a
:class:`~buvc.errors.PartitionError` is raised.

Circles (obstacles and the range disk) become regular ``4 quad_segs``-gons
whose circumradius is enlarged so that their area equals the circle's; the
remaining error is that of the chord slivers cut by a cell boundary,
``~ r^2 (pi / 2 quad_segs)^3`` per cut. Integrals: :mod:`buvc.engines.polygon_integrals`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import shapely

from buvc.cells.halfplanes import clip_polygons
from buvc.config.scenario import CellSettings
from buvc.engines.partition import Partition
from buvc.engines.partition_check import check_cells, separated_pairs
from buvc.engines.polygon_integrals import cell_integrals, polygonal, triangulate
from buvc.engines.visibility_exact import boundary_segments, visible_part
from buvc.errors import PartitionError
from buvc.world.density import Density
from buvc.world.environment import Circle, Environment
from buvc.world.geometry import point_segment_distance
from buvc.world.robots import Robots

__all__ = [
    "ExactEngine",
    "clip_by_polygon",
    "clip_convex",
    "convex_cell",
    "pair_halfplanes",
    "round_polygon",
    "triangulate",
    "GRID_SCALE",
]

GRID_SCALE = 1e-12  # snap-rounding grid of the overlays, relative to the region's size
FALLBACK_SCALE = 1e-9  # the coarser snap grid of the one retry (see the module's docstring)
CHECK_SCALE = 1e-7  # self-check tolerance on areas, relative to the region's size squared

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
    ``k + 1``; the new edge along the clipping line gets ``label``. One polygon
    through the project's clipping routine (:func:`buvc.cells.convex.clip_polygons`): no
    polygon overlay, so nearly coincident edges cannot confuse it.
    """
    v = np.asarray(vertices, float)
    if len(v) < 3:
        return np.empty((0, 2)), np.empty(0, int)
    out, count, src = clip_polygons(
        v[None],
        np.array([len(v)]),
        np.asarray(labels, np.int64)[None],
        np.asarray(normal, float)[None],
        np.array([float(offset)]),
        np.array([True]),
        np.array([label], np.int64),
    )
    v, lab = out[0, : count[0]], src[0, : count[0]]
    # A vertex on the line comes out twice: drop the zero-length edge between the copies.
    keep = np.any(np.roll(v, -1, axis=0) != v, axis=1)
    if keep.sum() < 3:
        return np.empty((0, 2)), np.empty(0, int)
    return v[keep], lab[keep]


def clip_by_polygon(subject: np.ndarray, convex: np.ndarray) -> np.ndarray:
    """``subject ∩ convex`` for two convex CCW vertex arrays, by half-plane clipping.

    Examples
    --------
    >>> square = np.array([[0, 0], [2, 0], [2, 2], [0, 2]], float)
    >>> float(shapely.Polygon(clip_by_polygon(square, square + 1)).area)
    1.0
    """
    v = np.asarray(subject, float)
    c = np.asarray(convex, float)
    if len(v) < 3 or len(c) < 3:
        return np.empty((0, 2))
    edge = np.roll(c, -1, axis=0) - c
    normal = np.column_stack([edge[:, 1], -edge[:, 0]])  # outward for CCW
    offset = np.einsum("ij,ij->i", normal, c)
    # A half-plane that every vertex already satisfies holds the whole (convex) subject.
    cuts = np.flatnonzero((v @ normal.T - offset[None]).max(axis=0) > 0.0)
    labels = np.full(len(v), BOX)
    for k in cuts:
        v, labels = clip_convex(v, labels, normal[k], offset[k], BOX)
        if len(v) == 0:
            break
    return v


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


# --------------------------------------------------------------------------- engine


@dataclass(frozen=True)
class _Cell:
    """One robot's exact cell and its integrals (a row of a partition)."""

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
    >>> from buvc.world.environment import Polygon
    >>> from buvc.world.density import ConstantDensity
    >>> eng = ExactEngine(Environment(Polygon.rectangle(0, 0, 2, 1)), ConstantDensity())
    >>> part = eng.partition(Robots.make([[0.5, 0.5], [1.5, 0.5]]), CellSettings("voronoi"))
    >>> [float(a) for a in part.areas], part.neighbors
    ([1.0, 1.0], ((1,), (0,)))
    """

    environment: Environment
    density: Density
    quad_segs: int = 128
    rtol: float = 1e-9
    _free: object = field(init=False, repr=False)
    _box_is_free: bool = field(init=False, repr=False)
    _segments: tuple = field(init=False, repr=False)
    _eps: float = field(init=False, repr=False)

    def __post_init__(self) -> None:
        from buvc.preflight import check_exact_world

        check_exact_world(self.environment, self.density)  # before any quadrature
        env = self.environment
        free = env.region.to_shapely()
        obst = [
            round_polygon(o.center, o.radius, self.quad_segs)
            if isinstance(o, Circle)
            else o.to_shapely()
            for o in env.obstacles
        ]
        if obst:
            free = shapely.difference(
                free, shapely.union_all(obst, grid_size=self.grid_size), grid_size=self.grid_size
            )
        shapely.prepare(free)
        object.__setattr__(self, "_free", free)
        object.__setattr__(self, "_box_is_free", env.region.is_rectangle and not obst)
        object.__setattr__(self, "_segments", boundary_segments(env))
        object.__setattr__(self, "_eps", 1e-12 * max(env.size, 1.0))

    @property
    def free_geometry(self):
        """F with circles as area-preserving polygons."""
        return self._free

    @property
    def grid_size(self) -> float:
        """The snap-rounding grid of every polygon overlay.

        ``GRID_SCALE`` times the region's size, rounded down to a power of ten so that
        coordinates written with a few decimals (the region, the obstacles) stay put.
        """
        return float(10.0 ** np.floor(np.log10(GRID_SCALE * self.environment.size)))

    @property
    def tolerance(self) -> float:
        """Area tolerance of the self-check: ``CHECK_SCALE`` times the size squared."""
        return CHECK_SCALE * self.environment.size**2

    def _candidates(self, robots: Robots, i: int, cells: CellSettings) -> np.ndarray:
        d = np.hypot(*(robots.positions - robots.positions[i]).T)
        ok = d > 0.0
        link = cells.link_ranges(robots)
        if link is not None:  # neighbours hear each other: |p_i - p_j| <= min(r_c,i, r_c,j)
            rc = np.broadcast_to(np.asarray(link, float), d.shape)
            ok &= d <= np.minimum(rc, rc[i])
        return np.flatnonzero(ok)

    @property
    def fallback_grid_size(self) -> float:
        """The coarser snap grid of the one retry: ``FALLBACK_SCALE`` times the size."""
        return float(10.0 ** np.floor(np.log10(FALLBACK_SCALE * self.environment.size)))

    def _in_free(self, verts: np.ndarray, grid: float | None = None):
        """The convex polygon ``verts`` intersected with F (its polygons only)."""
        geom = shapely.Polygon(verts) if len(verts) >= 3 else shapely.Polygon()
        if self._box_is_free or geom.is_empty:
            return geom  # inside the bounding box, which is F: no overlay
        grid = self.grid_size if grid is None else grid
        # The intersection may hold lines (a cell touching an obstacle along an edge).
        return polygonal(shapely.intersection(geom, self._free, grid_size=grid))

    def _integrals(
        self, geom, p, grid: float | None = None
    ) -> tuple[float, float, np.ndarray, float]:
        grid = self.grid_size if grid is None else grid
        return cell_integrals(
            geom, p, self.density, self.rtol, self.environment.size / 4.0, grid_size=grid
        )

    def _cell(
        self, robots: Robots, i: int, cells: CellSettings, ranges, grid: float | None = None
    ) -> _Cell:
        p = robots.positions[i]
        js = self._candidates(robots, i, cells)
        radii = cells.effective_radii(robots)
        lams = cells.effective_uncertainties(robots)
        normals, offsets = pair_halfplanes(robots.positions, radii, lams, i, js)
        verts, labels = convex_cell(self.environment.bounds, p, normals, offsets, js, self._eps)
        made = labels != BOX
        ranged = verts
        if ranges is not None and len(verts):
            # An edge of the cell only if it reaches into the range disc.
            made &= point_segment_distance(p, verts, np.roll(verts, -1, axis=0))[0] < ranges[i]
            disc = _ccw_vertices(round_polygon(p, float(ranges[i]), self.quad_segs))
            ranged = clip_by_polygon(disc, verts)
        neighbors = tuple(sorted({int(j) for j in labels[made]}))
        grid = self.grid_size if grid is None else grid
        geom = self._in_free(ranged, grid)
        if cells.visibility and not geom.is_empty:
            if self.environment.contains(p[:1], p[1:])[0]:
                env = self.environment
                geom = visible_part(geom, p, self._segments, env.circles, grid_size=grid)
            else:
                geom = shapely.Polygon()
        geom = polygonal(geom)
        area, mass, centroid, cost = self._integrals(geom, p, grid)
        return _Cell(geom, verts, neighbors, area, mass, centroid, cost)

    def cell(self, robots: Robots, i: int, cells: CellSettings) -> Partition:
        """Robot ``i``'s cell only, as a one-row :class:`~buvc.engines.partition.Partition`.

        ``neighbors`` are the robots whose half-plane makes an edge of the convex
        cell (bounding box and half-planes) that reaches into the range disc when
        there is one; ``polygons`` holds that convex cell (without the disc).
        """
        ranges = cells.ranges(robots)
        try:
            one = self._cell(robots, i, cells, ranges)
        except shapely.errors.GEOSException:
            one = self._cell(robots, i, cells, ranges, self.fallback_grid_size)
        return self._partition(robots, [one], [i], ranges)

    def partition(self, robots: Robots, cells: CellSettings, labels: bool = False) -> Partition:
        """Every robot's cell (``engine="exact"``), self-checked (:mod:`~.partition_check`).

        ``labels`` is accepted for the :class:`~buvc.engines.protocol.Engine` protocol; this
        engine draws no raster (the partition's ``labels`` stay ``None``).

        Raises
        ------
        buvc.errors.PartitionError
            If, on the finer and then on the coarser snap grid, an overlay fails or two
            cells overlap, or the cells and the buffers do not add up to the free area,
            by more than :attr:`tolerance`.
        """
        try:
            return self._checked(robots, cells, self.grid_size)
        except (PartitionError, shapely.errors.GEOSException) as first:
            try:
                return self._checked(robots, cells, self.fallback_grid_size)
            except shapely.errors.GEOSException as again:
                raise PartitionError(
                    f"exact engine: a polygon overlay failed ({again}; before: {first})",
                    tuple(range(robots.n)),
                ) from None

    def _checked(self, robots: Robots, cells: CellSettings, grid: float) -> Partition:
        """:meth:`partition` on snap grid ``grid``, self-checked."""
        ranges = cells.ranges(robots)
        out = [self._cell(robots, i, cells, ranges, grid) for i in range(robots.n)]
        part = self._partition(robots, out, list(range(robots.n)), ranges)
        check_cells(
            part.geometries or (),
            part.areas,
            self._free,
            self.tolerance,
            grid,
            separated_pairs(robots, cells),
        )
        return part

    def _partition(self, robots: Robots, out: list[_Cell], rows: list[int], ranges) -> Partition:
        rng = np.full(robots.n, np.inf) if ranges is None else np.asarray(ranges, float)
        return Partition(
            engine="exact",
            positions=np.array(robots.positions[rows], float).reshape(-1, 2),
            areas=np.array([c.area for c in out], float),
            masses=np.array([c.mass for c in out], float),
            centroids=np.array([c.centroid for c in out], float).reshape(-1, 2),
            costs=np.array([c.cost for c in out], float),
            neighbors=tuple(c.neighbors for c in out),
            polygons=tuple(c.polygon for c in out),
            geometries=tuple(c.geometry for c in out),
            ranges=rng[rows],
        )

    def coverage_cost(
        self, robots: Robots, cells: CellSettings, partition: Partition | None = None
    ) -> float:
        """The whole-space coverage cost (:func:`buvc.core.metrics.coverage_cost`) by quadrature.

        Each robot's plain Voronoi cell in F charges ``|q - p_i|^2``; with cell ranges,
        its part beyond ``rho_i`` (outside the disc polygon) is charged ``rho_i^2``.
        ``partition`` is accepted for the :class:`~buvc.engines.protocol.Engine` protocol (unused).
        """
        ranges = cells.ranges(robots)
        p = robots.positions
        zero = np.zeros(robots.n)
        total = 0.0
        for i in range(robots.n):
            js = np.flatnonzero(np.hypot(*(p - p[i]).T) > 0.0)
            normals, offsets = pair_halfplanes(p, zero, zero, i, js)
            verts, _ = convex_cell(self.environment.bounds, p[i], normals, offsets, js, self._eps)
            _, mass, _, cost = self._integrals(self._in_free(verts), p[i])
            if ranges is None:
                total += cost
                continue
            disc = _ccw_vertices(round_polygon(p[i], float(ranges[i]), self.quad_segs))
            near = self._in_free(clip_by_polygon(disc, verts))
            _, near_mass, _, near_cost = self._integrals(near, p[i])
            total += near_cost + float(ranges[i]) ** 2 * (mass - near_mass)
        return float(total)


def _ccw_vertices(geom) -> np.ndarray:
    """CCW exterior vertices (not closed) of a convex polygon, ``(0, 2)`` if empty."""
    if geom.is_empty or geom.geom_type != "Polygon":
        return np.empty((0, 2))
    ring = np.asarray(geom.exterior.coords)[:-1]
    x, y = ring[:, 0], ring[:, 1]
    if np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)) < 0:
        ring = ring[::-1]
    return ring.copy()
