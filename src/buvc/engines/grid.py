"""The grid engine: cells as sets of grid points, integrated with row prefix sums.

Set-up (once per world, obstacles are static): the grid of pixel centres over
the region's bounding box, the free mask, the density, and per-row prefix sums
of ``1, rho, x rho, y rho, rho |q|^2`` over free points. Per partition, each
robot's convex cell meets each grid row in one interval, so its area, mass,
moments and cost cost O(rows it spans): the work does not grow with the number
of grid points per cell, nor with n^2.

With visibility on, only robots whose convex cell meets an element that can
cast a shadow (an obstacle, a hole, or an edge of a non-convex region) test
their own cell's points against those elements.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from functools import cached_property
from typing import TypeVar, overload

import numpy as np
from numpy.typing import ArrayLike

from buvc import kernels
from buvc.cells.convex import CellPolygons, ConvexCells, convex_cells
from buvc.config.scenario import CellSettings
from buvc.engines.grid_sums import hidden_pieces
from buvc.engines.partition import Partition
from buvc.engines.shadows import blocker_table, shadow_halfplanes
from buvc.world.density import Density
from buvc.world.environment import Environment
from buvc.world.robots import Robots

__all__ = ["GridEngine", "cell_integrals"]


@dataclass(frozen=True, eq=False)
class GridEngine:
    """Grid partitions of one world (build with :meth:`build`).

    Examples
    --------
    >>> from buvc.world.environment import Polygon
    >>> from buvc.world.density import ConstantDensity
    >>> eng = GridEngine.build(Environment(Polygon.rectangle(0, 0, 2, 1)), ConstantDensity(), 0.01)
    >>> part = eng.partition(Robots.make([[0.5, 0.5], [1.5, 0.5]]), CellSettings(kind="voronoi"))
    >>> part.areas.round(6).tolist()
    [1.0, 1.0]
    """

    environment: Environment
    h: float
    x0: float
    y0: float
    nx: int
    ny: int
    free: np.ndarray
    rho: np.ndarray
    prefix: np.ndarray  # (ny * (nx + 1), 5)
    seg_a: np.ndarray
    seg_b: np.ndarray
    circle_c: np.ndarray
    circle_r: np.ndarray

    @classmethod
    def build(cls, environment: Environment, density: Density, resolution: float) -> GridEngine:
        """One-time set-up: grid, free mask, density and prefix sums."""
        xmin, ymin, xmax, ymax = environment.bounds
        h = float(resolution)
        nx = max(int(np.ceil((xmax - xmin) / h - 1e-9)), 1)
        ny = max(int(np.ceil((ymax - ymin) / h - 1e-9)), 1)
        xs = xmin + (np.arange(nx) + 0.5) * h
        ys = ymin + (np.arange(ny) + 0.5) * h
        # Moments about the grid's centre: |q|^2 about a far origin (UTM, 1e6 m)
        # would cancel catastrophically in the cost (docs/method.md).
        ox, oy = xmin + nx * h / 2, ymin + ny * h / 2
        free = np.empty((ny, nx), dtype=bool)
        rho = np.empty((ny, nx), dtype=np.float32)  # for plots; sums use the prefix
        prefix = np.zeros((ny, nx + 1, 5))
        # Row blocks keep the set-up's temporaries small on big grids.
        loops = kernels.chosen()
        for r0 in range(0, ny, 128):
            X, Y = np.meshgrid(xs, ys[r0 : r0 + 128])
            f = environment.contains(X, Y)
            w = np.where(f, density(X, Y), 0.0)
            free[r0 : r0 + 128] = f
            rho[r0 : r0 + 128] = w
            loops.prefix_rows(
                f.astype(float), w, xs - ox, ys[r0 : r0 + 128] - oy, prefix[r0 : r0 + 128]
            )
        a, b = environment.segments
        shade = _can_shadow(environment, a, b)
        centres, radii = environment.circles
        free.setflags(write=False)
        rho.setflags(write=False)
        return cls(
            environment,
            h,
            xmin,
            ymin,
            nx,
            ny,
            free,
            rho,
            prefix.reshape(-1, 5),
            a[shade],
            b[shade],
            centres,
            radii,
        )

    @cached_property
    def origin(self) -> np.ndarray:
        """The grid's centre: ``prefix`` holds moments of ``q - origin`` (read-only)."""
        o = np.array([self.x0 + self.nx * self.h / 2, self.y0 + self.ny * self.h / 2])
        o.setflags(write=False)
        return o

    @cached_property
    def extent(self) -> tuple[float, float, float, float]:
        """``(xmin, xmax, ymin, ymax)`` of the raster, for ``imshow``."""
        return (self.x0, self.x0 + self.nx * self.h, self.y0, self.y0 + self.ny * self.h)

    def convex(
        self, robots: Robots, cells: CellSettings, who: np.ndarray | None = None
    ) -> ConvexCells:
        """The robots' convex pre-obstacle cells under ``cells`` settings."""
        return convex_cells(
            robots.positions,
            cells.effective_radii(robots),
            cells.effective_uncertainties(robots),
            self.environment.bounds,
            cells.link_ranges(robots),
            cells.ranges(robots),
            who=who,
        )

    def partition(self, robots: Robots, cells: CellSettings, labels: bool = False) -> Partition:
        """Every robot's cell, mass, centroid and cost."""
        cc = self.convex(robots, cells)
        sums, lab = self.integrate(cc, cells.visibility, labels)
        return self._result(cc, sums, lab)

    def cell(self, robots: Robots, i: int, cells: CellSettings) -> Partition:
        """Robot ``i``'s cell only, in time proportional to that cell.

        ``robots`` holds what robot ``i`` knows: itself and its neighbours.
        The result is a one-robot :class:`Partition`.
        """
        cc = self.convex(robots, cells, who=np.array([i]))
        sums, _ = self.integrate(cc, cells.visibility, False)
        return self._result(cc, sums, None)

    def _result(self, cc: ConvexCells, sums: np.ndarray, lab: np.ndarray | None) -> Partition:
        areas, masses, centroids, costs = cell_integrals(sums, cc.positions, self.h, self.origin)
        return Partition(
            engine="grid",
            positions=cc.positions,
            areas=areas,
            masses=masses,
            centroids=centroids,
            costs=costs,
            neighbors=_Lazy(cc.n, cc.neighbors),
            polygons=CellPolygons(cc),
            labels=lab,
            extent=self.extent,
            ranges=cc.ranges,
        )

    def coverage_cost(
        self, robots: Robots, cells: CellSettings, partition: Partition | None = None
    ) -> float:
        """The whole-space coverage cost (:func:`buvc.core.metrics.coverage_cost`) on the grid.

        It costs one Voronoi partition (grid prefix sums over each cell's rows, no
        pass over the whole grid); the range-capped part reuses the same cells. When
        ``partition`` (this engine's, at ``robots``' positions) already is that
        Voronoi partition -- plain Voronoi cells, all-to-all, no range, no visibility --
        its cost is the answer and nothing is recomputed.
        """
        ranges = cells.ranges(robots)
        p = robots.positions
        if (
            partition is not None
            and getattr(partition, "engine", None) == "grid"
            and cells.rules.plain
            and cells.communication_range is None
            and ranges is None
            and not cells.visibility
            and np.array_equal(partition.positions, p)
        ):
            return partition.cost
        # The partition's Delaunay triangulation, when it has one of these positions.
        table = None
        if (
            partition is not None
            and isinstance(partition.polygons, CellPolygons)
            and np.array_equal(partition.positions, p)
        ):
            table = partition.polygons.cells.delaunay
        voronoi = convex_cells(p, 0.0, 0.0, self.environment.bounds, delaunay=table)
        whole, _ = self.integrate(voronoi, False, False)
        _, mass, _, cost = cell_integrals(whole, p, self.h, self.origin)
        if ranges is None:
            return float(cost.sum())
        # The same Voronoi polygons: a cell range only limits the integration.
        near, _ = self.integrate(replace(voronoi, ranges=np.asarray(ranges, float)), False, False)
        _, near_mass, _, near_cost = cell_integrals(near, p, self.h, self.origin)
        return float((near_cost + ranges**2 * (mass - near_mass)).sum())

    # -- integration -----------------------------------------------------

    def rows(self, cc: ConvexCells) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The ``(robot, row, first column, end column)`` intervals of every cell.

        Rows and columns are half-open: a grid point on a boundary shared by
        two cells belongs to exactly one of them.
        """
        h, m = self.h, cc.n
        lo, hi = cc.y_extent()
        j0 = np.clip(np.ceil((lo - self.y0) / h - 0.5), 0, self.ny).astype(np.int64)
        j1 = np.clip(np.ceil((hi - self.y0) / h - 0.5), 0, self.ny).astype(np.int64)
        nrows = np.where(cc.counts > 0, np.maximum(j1 - j0, 0), 0)
        starts = np.cumsum(nrows) - nrows
        total = int(nrows.sum())
        robot = np.repeat(np.arange(m), nrows)
        row = np.arange(total) - np.repeat(starts - j0, nrows)
        xl, xr = self._chains(cc, j0, j1, starts, total)
        if np.isfinite(cc.ranges).any():
            rng = cc.ranges[robot]
            y = self.y0 + (row + 0.5) * h
            half = np.sqrt(np.maximum(rng * rng - (y - cc.positions[robot, 1]) ** 2, 0.0))
            px = cc.positions[robot, 0]
            xl = np.maximum(xl, px - half)
            xr = np.minimum(xr, px + half)
        k0 = np.clip(np.ceil((xl - self.x0) / h - 0.5), 0, self.nx).astype(np.int64)
        k1 = np.clip(np.ceil((xr - self.x0) / h - 0.5), 0, self.nx).astype(np.int64)
        return robot, row, k0, np.maximum(k1, k0)

    def _chains(
        self, cc: ConvexCells, j0: np.ndarray, j1: np.ndarray, starts: np.ndarray, total: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """Left and right x of every (robot, row) pair, edge by edge.

        In a CCW convex polygon each row is crossed by exactly one rising edge
        (the right side) and one falling edge (the left side), so every pair is
        written once per side: O(rows) work, not O(rows x edges). Along an
        edge, x is an arithmetic sequence over the rows.
        """
        h = self.h
        v = cc.vertices
        er, ec = np.nonzero(np.arange(v.shape[1])[None, :] < cc.counts[:, None])
        nxt = np.where(ec + 1 < cc.counts[er], ec + 1, 0)
        a, b = v[er, ec], v[er, nxt]
        xl = np.full(total, np.inf)
        xr = np.full(total, -np.inf)
        for out, sel, lo, hi in (
            (xr, b[:, 1] > a[:, 1], a, b),  # rising edges: the right side
            (xl, b[:, 1] < a[:, 1], b, a),  # falling edges: the left side
        ):
            r, lo, hi = er[sel], lo[sel], hi[sel]
            r0 = np.maximum(np.ceil((lo[:, 1] - self.y0) / h - 0.5).astype(np.int64), j0[r])
            r1 = np.minimum(np.ceil((hi[:, 1] - self.y0) / h - 0.5).astype(np.int64), j1[r])
            cnt = np.maximum(r1 - r0, 0)
            slope = (hi[:, 0] - lo[:, 0]) / (hi[:, 1] - lo[:, 1])
            x_first = lo[:, 0] + (self.y0 + (r0 + 0.5) * h - lo[:, 1]) * slope
            local = np.arange(int(cnt.sum())) - np.repeat(np.cumsum(cnt) - cnt, cnt)
            slot = np.repeat(starts[r] + r0 - j0[r], cnt) + local
            out[slot] = np.repeat(x_first, cnt) + np.repeat(slope * h, cnt) * local
        return xl, xr

    def integrate(
        self, cc: ConvexCells, visibility: bool, labels: bool
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Per robot ``(count, sum rho, sum x rho, sum y rho, sum rho |q|^2)``, and the
        ``labels`` raster when asked (``None`` otherwise).

        The sums come from :func:`buvc.kernels.chosen` (compiled or
        :func:`buvc.engines.grid_sums.row_sums_numpy`); the raster, for plots, from the numpy rows.
        """
        shadows = self.shadows(cc) if visibility else None
        sums = kernels.chosen().row_sums(self, cc, shadows)
        return sums, (self.labels(cc, shadows) if labels else None)

    def shadows(self, cc: ConvexCells) -> tuple[np.ndarray, np.ndarray] | None:
        """``(planes, valid)`` of the blockers within each cell's reach
        (:func:`buvc.engines.shadows.shadow_halfplanes`), or ``None`` when none can hide a point."""
        if not (len(self.seg_a) or len(self.circle_r)):
            return None
        table = blocker_table(
            cc.positions, cc.radius(), self.seg_a, self.seg_b, self.circle_c, self.circle_r
        )
        if table.shape[1] == 0:
            return None
        planes, valid = shadow_halfplanes(
            cc.positions, table, self.seg_a, self.seg_b, self.circle_c, self.circle_r
        )
        return planes, valid & (cc.counts > 0)[:, None]

    def labels(
        self, cc: ConvexCells, shadows: tuple[np.ndarray, np.ndarray] | None = None
    ) -> np.ndarray:
        """The ``(ny, nx)`` raster of each free grid point's robot (-1: none or hidden)."""
        robot, row, k0, k1 = self.rows(cc)
        lab = np.full((self.ny, self.nx), -1, dtype=np.int32)
        _fill_labels(lab, robot, row, k0, k1, self.free)
        if shadows is not None:
            pair, s0, s1 = hidden_pieces(self, robot, row, k0, k1, shadows)
            keep = s1 > s0
            pr = np.broadcast_to(row[pair][:, None], s0.shape)[keep]
            _clear_labels(lab, pr, s0[keep], s1[keep])
        return lab


def cell_integrals(
    sums: np.ndarray,
    positions: np.ndarray,
    h: float,
    origin: ArrayLike = (0.0, 0.0),
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Areas, masses, centroids and costs from per-cell grid sums.

    ``sums`` rows are ``(count, sum rho, sum x rho, sum y rho, sum rho |q|^2)``
    with ``q`` measured from ``origin``; the cost about ``p_i`` is
    ``sum rho |q|^2 - 2 p_i . sum q rho + |p_i|^2 sum rho`` (``p_i`` from
    ``origin`` too). A cell without mass has its generator as centroid.
    """
    h2 = h * h
    m, s2 = sums[:, 1], sums[:, 4]
    o = np.asarray(origin, float)
    p = positions - o
    safe = m > 0
    c = np.where(safe[:, None], sums[:, 2:4] / np.where(safe, m, 1.0)[:, None], p)
    px, py = p[:, 0], p[:, 1]
    cost = h2 * (s2 - 2 * (px * sums[:, 2] + py * sums[:, 3]) + (px * px + py * py) * m)
    return sums[:, 0] * h2, m * h2, c + o, np.maximum(cost, 0.0)


def _can_shadow(env: Environment, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Edges that can hide part of the region: not supporting lines of a convex region."""
    ext = env.region.exterior
    n_ext = len(ext)
    shade = np.ones(len(a), dtype=bool)
    for k in range(n_ext):
        d = b[k] - a[k]
        side = d[0] * (ext[:, 1] - a[k, 1]) - d[1] * (ext[:, 0] - a[k, 0])
        # Every vertex of the outer ring on one side: the edge's line supports Q.
        shade[k] = not (np.all(side >= -1e-12) or np.all(side <= 1e-12))
    return shade


def _clear_labels(lab: np.ndarray, row: np.ndarray, k0: np.ndarray, k1: np.ndarray) -> None:
    lengths = k1 - k0
    pair = np.repeat(np.arange(len(row)), lengths)
    col = k0[pair] + np.arange(int(lengths.sum())) - (np.cumsum(lengths) - lengths)[pair]
    lab[row[pair], col] = -1


def _fill_labels(
    lab: np.ndarray,
    robot: np.ndarray,
    row: np.ndarray,
    k0: np.ndarray,
    k1: np.ndarray,
    free: np.ndarray,
) -> None:
    lengths = k1 - k0
    total = int(lengths.sum())
    pair = np.repeat(np.arange(len(row)), lengths)
    col = k0[pair] + np.arange(total) - (np.cumsum(lengths) - lengths)[pair]
    r = row[pair]
    ok = free[r, col]
    lab[r[ok], col[ok]] = robot[pair][ok]


_T = TypeVar("_T")


class _Lazy(Sequence[_T]):
    """A read-only sequence whose items are computed on access (and cached)."""

    def __init__(self, n: int, item: Callable[[int], _T]) -> None:
        self._n = n
        self._item = item
        self._cache: dict[int, _T] = {}

    def __len__(self) -> int:
        return self._n

    @overload
    def __getitem__(self, i: int) -> _T: ...

    @overload
    def __getitem__(self, i: slice) -> list[_T]: ...

    def __getitem__(self, i: int | slice) -> _T | list[_T]:
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(self._n))]
        if i < 0:
            i += self._n
        if not 0 <= i < self._n:
            raise IndexError(i)
        if i not in self._cache:
            self._cache[i] = self._item(i)
        return self._cache[i]
