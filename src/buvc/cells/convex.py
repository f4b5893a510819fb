"""The convex pre-obstacle cells of a team, for many robots at once.

Robot ``i``'s cell before obstacles is the intersection of its BUVC half-planes
(:mod:`buvc.cells.halfplanes`; docs/method.md, "Cells, weights and buffers") with the
region's bounding box (and, with a cell range, a disc). Everything here is
vectorised over robots: the polygons are padded ``(n, M, 2)`` vertex arrays,
clipped by :func:`clip_cells` (compiled or numpy, as :func:`buvc.kernels.chosen`
decides).

Neighbours come from a Delaunay triangulation (or a KD-tree). A robot only needs
the neighbours whose half-plane can reach its cell: because ``t_ij >= (1 +
(lambda_i - lambda_max)/2) (D - r_i - r_max) / 2``, a robot farther than ``D``
cannot cut a cell of radius ``R_i`` once that bound reaches ``R_i``; the cut
certificate (:mod:`buvc.cells.certificate`) finds the robots still cutting a cell and
they are clipped by in turn.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, overload

import numpy as np
from numpy.typing import ArrayLike

from buvc import kernels
from buvc.cells.certificate import kd_tree, spatial
from buvc.cells.halfplanes import BOX, box_cells
from buvc.world.robots import per_robot

if TYPE_CHECKING:
    from scipy.spatial import cKDTree

__all__ = ["CellPolygons", "ConvexCells", "clip_cells", "convex_cells", "padded"]


@dataclass(frozen=True, eq=False)
class ConvexCells:
    """Convex pre-obstacle cells of a team (before the range disc).

    Attributes
    ----------
    vertices
        ``(n, M, 2)`` CCW vertices, padded; ``counts[i]`` are valid (0 = empty).
    sources
        ``(n, M)`` for the edge starting at each vertex: the neighbour whose
        half-plane made it, or ``BOX``.
    ranges
        ``(n,)`` cell-range radius, ``inf`` when unlimited.
    delaunay
        The Delaunay neighbour table (nearest first, -1 padded) the cells started
        from, when every robot's cell was built without a communication range; other
        cells of the same positions can reuse it (``convex_cells(delaunay=...)``).
    """

    positions: np.ndarray
    vertices: np.ndarray
    counts: np.ndarray
    sources: np.ndarray
    ranges: np.ndarray
    delaunay: np.ndarray | None = None

    @property
    def n(self) -> int:
        return len(self.counts)

    def polygon(self, i: int) -> np.ndarray:
        """Robot ``i``'s convex cell as a ``(k, 2)`` CCW vertex array."""
        return self.vertices[i, : self.counts[i]]

    def neighbors(self, i: int) -> tuple[int, ...]:
        """Robots whose half-plane forms an edge of cell ``i`` inside its range disc."""
        k = self.counts[i]
        if k == 0:
            return ()
        src = self.sources[i, :k]
        a = self.vertices[i, :k]
        b = np.roll(a, -1, axis=0)
        keep = src >= 0
        if np.isfinite(self.ranges[i]):
            keep &= _segment_point_distance(a, b, self.positions[i]) < self.ranges[i]
        return tuple(sorted({int(j) for j in src[keep]}))

    def radius(self) -> np.ndarray:
        """Per robot, the largest distance from ``p_i`` to its cell (range-capped)."""
        d = np.hypot(*(self.vertices - self.positions[:, None, :]).transpose(2, 0, 1))
        valid = np.arange(self.vertices.shape[1])[None, :] < self.counts[:, None]
        r = np.where(valid, d, 0.0).max(axis=1)
        return np.minimum(r, self.ranges)

    def y_extent(self) -> tuple[np.ndarray, np.ndarray]:
        """Per robot, ``(ymin, ymax)`` of the cell including the range disc."""
        valid = np.arange(self.vertices.shape[1])[None, :] < self.counts[:, None]
        y = self.vertices[..., 1]
        lo = np.where(valid, y, np.inf).min(axis=1)
        hi = np.where(valid, y, -np.inf).max(axis=1)
        lo = np.maximum(lo, self.positions[:, 1] - self.ranges)
        hi = np.minimum(hi, self.positions[:, 1] + self.ranges)
        return lo, hi


def _segment_point_distance(a: np.ndarray, b: np.ndarray, p: np.ndarray) -> np.ndarray:
    ab = b - a
    ll = np.einsum("ij,ij->i", ab, ab)
    t = np.clip(np.einsum("ij,ij->i", p - a, ab) / np.where(ll > 0, ll, 1.0), 0, 1)
    return np.hypot(*(a + t[:, None] * ab - p).T)


def clip_cells(
    positions: np.ndarray,
    radii: np.ndarray,
    lambdas: np.ndarray,
    who: ArrayLike,
    table: ArrayLike,
    vertices: np.ndarray,
    counts: np.ndarray,
    sources: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Clip the padded polygons of robots ``who`` by their neighbours' half-planes.

    The one clipping routine (:func:`buvc.kernels.chosen` runs it compiled or as
    :func:`buvc.cells.halfplanes.clip_columns`): polygon ``r`` is cut by the half-plane of
    robot ``who[r]`` from each neighbour ``table[r, k]`` (-1: none), in column order, with
    the half-planes of :func:`buvc.cells.halfplanes.halfplanes` for these ``radii`` and
    ``lambdas``.

    Returns new ``(vertices, counts, sources)``, trimmed to the widest polygon.
    """
    who = np.asarray(who, dtype=np.int64)
    table = np.asarray(table, dtype=np.int64).reshape(len(who), -1)
    if not table.shape[1]:
        return vertices, counts, sources
    return kernels.chosen().clip_cells(
        positions, radii, lambdas, who, table, vertices, counts, sources
    )


class CellPolygons(Sequence[np.ndarray]):
    """The cells of a :class:`ConvexCells` as a read-only sequence of ``(k, 2)`` CCW
    vertex arrays (a partition's ``polygons``), keeping the padded arrays for
    vectorised use (:func:`padded`)."""

    def __init__(self, cells: ConvexCells) -> None:
        self.cells = cells

    def __len__(self) -> int:
        return self.cells.n

    @overload
    def __getitem__(self, i: int) -> np.ndarray: ...

    @overload
    def __getitem__(self, i: slice) -> list[np.ndarray]: ...

    def __getitem__(self, i: int | slice) -> np.ndarray | list[np.ndarray]:
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        if i < 0:
            i += len(self)
        if not 0 <= i < len(self):
            raise IndexError(i)
        return self.cells.polygon(i)


def padded(polygons: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """``(vertices (n, M, 2), counts (n,))`` of a sequence of convex polygons.

    Examples
    --------
    >>> v, c = padded([np.zeros((3, 2)), np.ones((4, 2))])
    >>> v.shape, c.tolist()
    ((2, 4, 2), [3, 4])
    """
    if isinstance(polygons, CellPolygons):
        return polygons.cells.vertices, polygons.cells.counts
    counts = np.array([len(q) for q in polygons], dtype=np.int64)
    v = np.zeros((len(counts), int(counts.max(initial=0)), 2))
    for i, q in enumerate(polygons):
        v[i, : counts[i]] = q
    return v, counts


def convex_cells(
    positions: ArrayLike,
    radii: ArrayLike,
    lambdas: ArrayLike,
    bounds: tuple[float, float, float, float],
    communication_range: float | np.ndarray | None = None,
    ranges: np.ndarray | None = None,
    who: np.ndarray | None = None,
    tree: cKDTree | None = None,
    delaunay: np.ndarray | None = None,
) -> ConvexCells:
    """Every (or every selected) robot's convex pre-obstacle cell.

    Parameters
    ----------
    positions, radii, lambdas
        ``(n, 2)``, ``(n,)``, ``(n,)``: the effective cell parameters.
    bounds
        ``(xmin, ymin, xmax, ymax)`` of the region.
    communication_range
        Neighbours are the robots within this distance (``None``: all); per robot
        ``(n,)``, the robots within ``min(r_c,i, r_c,j)``.
    ranges
        Per-robot cell range radius (``None``: unlimited).
    who
        Indices of the robots to build (default all); the result's rows follow it.
    tree
        A KD-tree over ``positions`` to reuse.
    delaunay
        The Delaunay neighbour table of these positions to reuse (a
        :attr:`ConvexCells.delaunay`; only without a communication range and for all
        robots: otherwise it is ignored).

    Examples
    --------
    >>> cc = convex_cells([[1, 1], [3, 1]], [0, 0], [0, 0], (0, 0, 4, 2))
    >>> cc.polygon(0).max(axis=0).tolist()
    [2.0, 2.0]
    """
    positions = np.asarray(positions, float).reshape(-1, 2)
    n = len(positions)
    radii = per_robot(radii, n)
    lambdas = per_robot(lambdas, n)
    who = np.arange(n) if who is None else np.asarray(who, dtype=np.int64)
    rng = np.full(n, np.inf) if ranges is None else np.asarray(ranges, float)
    r_max = float(radii.max(initial=0.0))
    l_max = float(lambdas.max(initial=0.0))
    # Per-robot ranges r_c,i: neighbours are the pairs within min(r_c,i, r_c,j);
    # the searches below use the largest range and _heard drops the rest.
    link = None if communication_range is None else per_robot(communication_range, n)
    # uneven: the per-robot ranges when they differ (None: one range for all).
    uneven = link if link is not None and np.ptp(link) > 0 else None
    rc = np.inf if link is None else float(link.max())
    every = len(who) == n and bool(np.all(who == np.arange(n)))
    if delaunay is not None and every and link is None:
        nb, exhaustive, from_delaunay = np.asarray(delaunay, dtype=np.int64), False, True
    else:
        nb, exhaustive, from_delaunay = _initial_neighbours(
            positions, who, tree, rc if uneven is None else uneven, kernels.chosen().all_pairs
        )
    table = nb if from_delaunay and every and link is None else None
    # Equal radii and uncertainties, all-to-all: every half-plane is its Voronoi
    # bisector moved in by the same r, and erosion commutes with intersection,
    # so the Delaunay neighbours are exactly the ones that matter.
    uniform = np.ptp(radii) == 0 and np.ptp(lambdas) == 0
    exhaustive |= uniform and from_delaunay and not np.isfinite(rc) and uneven is None
    loops = kernels.chosen()
    first = loops.first_neighbours
    if not exhaustive and first is not None and nb.shape[1] > first:
        # The nearest few cut most; the certificate below brings in the rest.
        nb = nb[:, :first]
    v, c, s = clip_cells(positions, radii, lambdas, who, nb, *box_cells(bounds, len(who)))
    cc = ConvexCells(positions[who], v, c, s, rng[who], table)
    if exhaustive:
        return cc
    l_i = lambdas[who]
    sigma = 1 + (l_i - l_max) / 2
    todo = np.flatnonzero(c > 0)
    used = np.concatenate([who[todo, None], nb[todo]], axis=1)
    index = loops.neighbour_index(positions, tree) if len(todo) else None
    while len(todo):
        table = loops.cut_candidates(
            cc, todo, positions, radii, lambdas, who, used, sigma, r_max, rc, index
        )
        keep = table[:, 0] >= 0
        todo, table, used = todo[keep], table[keep], used[keep]
        if not len(todo):
            break
        used = np.concatenate([used, table], axis=1)
        if uneven is not None:
            table = _heard(table, positions, who[todo], uneven)
        cc = _reclip(cc, todo, positions, radii, lambdas, who, table)
    return cc


def _heard(
    table: np.ndarray, positions: np.ndarray, rows: np.ndarray, link: np.ndarray
) -> np.ndarray:
    """``table`` (robot indices, -1 padded) less the robots out of mutual range of
    ``rows``: ``|p_i - p_j| > min(r_c,i, r_c,j)``."""
    j = np.maximum(table, 0)
    d = np.hypot(*(positions[j] - positions[rows][:, None]).transpose(2, 0, 1))
    return np.where((table >= 0) & (d <= np.minimum(link[rows][:, None], link[j])), table, -1)


def _initial_neighbours(
    positions: np.ndarray,
    who: np.ndarray,
    tree: cKDTree | None,
    rc: float | np.ndarray,
    all_pairs: int = 0,
) -> tuple[np.ndarray, bool, bool]:
    """A first neighbour table for robots ``who``: their Delaunay neighbours.

    For plain Voronoi cells these are exactly the robots that bound a cell;
    for buffered and uncertain cells they are a good start that the cut
    certificate completes. Falls back to nearest neighbours when the
    triangulation is degenerate (fewer than three robots, all collinear).
    A team of at most ``all_pairs`` robots takes every other robot instead:
    exact, and cheaper than a triangulation and a certificate when clipping
    is compiled. Returns the table (-1 padded, nearest first, robots beyond
    ``rc`` left out), whether it holds every other robot (then no certificate
    is needed), and whether it came from the triangulation.
    """
    n, m = len(positions), len(who)
    exhaustive, delaunay = False, True
    if n <= all_pairs:
        col = np.arange(n)
        return (
            _nearest_first(
                positions, who, np.where(col[None, :] == who[:, None], -1, col[None, :]), rc
            ),
            True,
            False,
        )
    scipy_spatial = spatial()
    try:
        if n < 4:
            raise scipy_spatial.QhullError("too few points")
        indptr, indices = scipy_spatial.Delaunay(positions).vertex_neighbor_vertices
        deg = np.diff(indptr)[who]
        width = max(int(deg.max(initial=0)), 1)
        col = np.arange(width)[None, :]
        ok = col < deg[:, None]
        flat = indptr[who][:, None] + np.minimum(col, np.maximum(deg[:, None] - 1, 0))
        nb = np.where(ok, indices[flat], -1)
    except scipy_spatial.QhullError:
        delaunay = False
        k = min(n - 1, 10)
        exhaustive = k == n - 1
        if n == 1:
            return np.zeros((m, 0), dtype=np.int64), True, False
        _, nb = kd_tree(positions, tree).query(positions[who], k=k + 1)
        nb = nb.reshape(m, -1)
        nb = np.where((nb == who[:, None]) | (nb >= n), -1, nb)
    return _nearest_first(positions, who, nb, rc), exhaustive, delaunay


def _nearest_first(
    positions: np.ndarray, who: np.ndarray, nb: np.ndarray, rc: float | np.ndarray
) -> np.ndarray:
    """The neighbour table ``nb`` sorted nearest first, robots beyond ``rc`` (a number,
    or per robot the pair's smaller range) replaced by -1 at the end."""
    dist = np.hypot(*(positions[np.maximum(nb, 0)] - positions[who][:, None]).transpose(2, 0, 1))
    if isinstance(rc, np.ndarray) and rc.ndim:  # per-robot ranges: the pair's smaller one
        rc = np.minimum(rc[who][:, None], rc[np.maximum(nb, 0)])
    bad = (nb < 0) | (dist > rc)
    dist = np.where(bad, np.inf, dist)
    order = np.argsort(dist, axis=1, kind="stable")
    return np.take_along_axis(np.where(bad, -1, nb), order, 1)


def _reclip(
    cc: ConvexCells,
    rows: np.ndarray,
    positions: np.ndarray,
    radii: np.ndarray,
    lambdas: np.ndarray,
    who: np.ndarray,
    table: np.ndarray,
) -> ConvexCells:
    """Clip the cells ``rows`` further by the neighbours in ``table``."""
    v, c, s = clip_cells(
        positions,
        radii,
        lambdas,
        who[rows],
        table,
        cc.vertices[rows],
        cc.counts[rows],
        cc.sources[rows],
    )
    return _merge(cc, rows, v, c, s)


def _merge(
    cc: ConvexCells, rows: np.ndarray, v: np.ndarray, c: np.ndarray, s: np.ndarray
) -> ConvexCells:
    """``cc`` with the cells ``rows`` replaced by ``(v, c, s)``."""
    width = max(cc.vertices.shape[1], v.shape[1])
    verts = np.zeros((cc.n, width, 2))
    srcs = np.full((cc.n, width), BOX, dtype=np.int64)
    verts[:, : cc.vertices.shape[1]] = cc.vertices
    srcs[:, : cc.sources.shape[1]] = cc.sources
    verts[rows] = 0.0
    srcs[rows] = BOX
    verts[rows, : v.shape[1]] = v
    srcs[rows, : s.shape[1]] = s
    counts = cc.counts.copy()
    counts[rows] = c
    return ConvexCells(cc.positions, verts, counts, srcs, cc.ranges, cc.delaunay)
