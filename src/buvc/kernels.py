"""The grid engine's inner loops, compiled or numpy: the one place that chooses.

Three loops carry a partition's work: clipping each convex cell by its
neighbours' half-planes, summing each cell's grid rows (less the shadows, with
visibility), and the cut certificate that finds the robots still cutting a cell; a
fourth, the ray casts of every robot's disc against the boundary, the safe step's;
a fifth, the engine's one-time prefix sums. Each exists twice with the same
contract:

* in C (``buvc._kernels``, a small file built at install time by ``setup.py``,
  ``optional=True``: without a compiler buvc still installs), whose entry points
  take numpy arrays through the buffer protocol;
* in numpy, in modules below this one that need nothing above them
  (:func:`buvc.cells.halfplanes.clip_columns`, :func:`buvc.engines.grid_sums.row_sums_numpy`,
  :func:`buvc.cells.certificate.intruders`, :func:`buvc.world.boundary.cast_numpy`,
  :func:`buvc.engines.grid_sums.prefix_rows_numpy`): the reference the tests compare the C
  with. The modules that call the loops (cells, grid, motion) import this one, and
  this one imports only downward.

:func:`chosen` picks one :class:`Kernels` once per process: the compiled loops when
they are built (from these sources: a stale in-place build, whose ``ABI`` differs, is
ignored; rebuild it with ``pip install -e .`` or ``python setup.py build_ext
--inplace``) and
``BUVC_NO_KERNELS`` is not set, else :func:`numpy_kernels`. Every caller goes through
it; nothing else asks whether C is there.

Examples
--------
>>> chosen().name in ("c", "numpy")
True
>>> numpy_kernels().name, numpy_kernels().first_neighbours
('numpy', 6)
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from buvc.cells.certificate import intruders, kd_tree
from buvc.cells.halfplanes import clip_columns
from buvc.engines.grid_sums import prefix_rows_numpy, row_sums_numpy
from buvc.world.boundary import cast_numpy

ALL_PAIRS = 24  # compiled: teams up to this size clip by every robot (Kernels.all_pairs)
FIRST = 6  # neighbours the numpy loops clip by before the certificate asks for more
ABI = 5  # the C functions' signatures (_kernels.c's ABI): a build of other ones is not used


@dataclass(frozen=True)
class Kernels:
    """One implementation of the inner loops (all functions have one contract).

    Attributes
    ----------
    name
        ``"c"`` or ``"numpy"``.
    clip_cells
        ``(positions, radii, lambdas, who, table, vertices, counts, sources) ->
        (vertices, counts, sources)``: :func:`buvc.cells.convex.clip_cells`.
    row_sums
        ``(engine, cells, shadows) -> (m, 5)`` per cell ``(count, sum rho, sum x rho,
        sum y rho, sum rho |q|^2)`` over its grid rows; ``shadows`` is ``None`` or the
        ``(planes, valid)`` of :func:`buvc.engines.shadows.shadow_halfplanes`, whose points
        are left out.
    neighbour_index
        ``(positions, tree) -> index``: what ``cut_candidates`` searches.
    cut_candidates
        ``(cells, rows, positions, radii, lambdas, who, used, sigma, r_max, rc,
        index) -> (len(rows), batch)``: :func:`buvc.cells.certificate.intruders`.
    cast
        ``(p, u, radius, walls) -> (m, k)``: the safe step's ray casts
        (:func:`buvc.world.boundary.cast_numpy`).
    prefix_rows
        ``(free, rho, dx, dy, out)``: the grid engine's prefix sums of a block of rows
        (:func:`buvc.engines.grid_sums.prefix_rows_numpy`).
    first_neighbours
        How many of a robot's nearest Delaunay neighbours to clip by before the
        certificate asks for more (``None``: all of them; cheap in C).
    all_pairs
        Teams of at most this many robots clip every cell by every other robot
        (exact, no triangulation nor certificate: cheaper in C for small teams).
    """

    name: str
    clip_cells: Callable[..., tuple[np.ndarray, np.ndarray, np.ndarray]]
    row_sums: Callable[..., np.ndarray]
    neighbour_index: Callable[..., Any]
    cut_candidates: Callable[..., np.ndarray]
    cast: Callable[..., np.ndarray]
    prefix_rows: Callable[..., None]
    first_neighbours: int | None
    all_pairs: int = 0


@lru_cache(maxsize=1)
def _library():
    try:
        from . import _kernels
    except ImportError:
        return None
    # A build from older sources (in place, not rebuilt) has other signatures.
    return _kernels if getattr(_kernels, "ABI", None) == ABI else None


@lru_cache(maxsize=1)
def numpy_kernels() -> Kernels:
    """The numpy loops (always there)."""
    return Kernels(
        "numpy",
        clip_columns,
        row_sums_numpy,
        kd_tree,
        intruders,
        cast_numpy,
        prefix_rows_numpy,
        FIRST,
    )


@lru_cache(maxsize=1)
def compiled_kernels() -> Kernels | None:
    """The compiled loops, or ``None`` when ``buvc._kernels`` was not built."""
    if _library() is None:
        return None
    return Kernels(
        "c", clip_cells, row_sums, bucket_index, cut_candidates, cast, prefix_rows, None, ALL_PAIRS
    )


@lru_cache(maxsize=1)
def chosen() -> Kernels:
    """The loops every caller uses: compiled when built, unless ``BUVC_NO_KERNELS`` is set."""
    fast = None if os.environ.get("BUVC_NO_KERNELS") else compiled_kernels()
    return numpy_kernels() if fast is None else fast


def available() -> bool:
    """Whether the compiled kernels are in use."""
    return chosen().name == "c"


def _f(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64)


def _i(a) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.int64)


#: Cells clipped per call of the compiled loop: its work arrays hold room for every
#: half-plane's vertex (``cap`` ~ 65 a cell), while a finished cell has ~10; in
#: blocks, a team of 100,000 never holds the full-width arrays at once.
CLIP_BLOCK = 4096


def clip_cells(positions, radii, lambdas, who, table, vertices, counts, sources):
    """The compiled :func:`buvc.cells.halfplanes.clip_columns` (same arguments, same result).

    The result is compact: as wide as the largest cell, in its own memory.
    """
    lib = _library()
    m, k = table.shape
    cap = vertices.shape[1] + k + 1
    pos, rad, lam, ids, tab = _f(positions), _f(radii), _f(lambdas), _i(who), _i(table)
    c = _i(counts).copy()
    blocks = []
    for a in range(0, m, CLIP_BLOCK):
        b = min(a + CLIP_BLOCK, m)
        v = np.zeros((b - a, cap, 2))
        v[:, : vertices.shape[1]] = vertices[a:b]
        s = np.full((b - a, cap), -1, dtype=np.int64)
        s[:, : sources.shape[1]] = sources[a:b]
        cb = c[a:b].copy()
        lib.clip_cells(b - a, k, cap, pos, rad, lam, ids[a:b].copy(), tab[a:b].copy(), v, s, cb)
        c[a:b] = cb
        w = max(int(cb.max(initial=0)), 1)
        blocks.append((v[:, :w].copy(), s[:, :w].copy()))
    width = max(int(c.max(initial=0)), 1)
    v_out = np.zeros((m, width, 2))
    s_out = np.full((m, width), -1, dtype=np.int64)
    for (v, s), a in zip(blocks, range(0, m, CLIP_BLOCK), strict=True):
        v_out[a : a + len(v), : v.shape[1]] = v
        s_out[a : a + len(s), : s.shape[1]] = s
    return v_out, c, s_out


def row_sums(grid, cc, shadows=None) -> np.ndarray:
    """The compiled :func:`buvc.engines.grid_sums.row_sums_numpy` (same arguments, same result)."""
    lib = _library()
    m = cc.n
    v = _f(cc.vertices)
    sums = np.zeros((m, 5))
    if shadows is None:
        planes, valid = np.zeros((m, 0, 3, 3)), np.zeros((m, 0), dtype=np.int64)
    else:
        planes, valid = shadows
    lib.row_sums(
        m,
        v.shape[1],
        v,
        _i(cc.counts),
        _f(cc.positions),
        _f(cc.ranges),
        grid.x0,
        grid.y0,
        grid.h,
        grid.nx,
        grid.ny,
        grid.prefix,
        planes.shape[1],
        _f(planes),
        _i(valid),
        sums,
    )
    return sums


def bucket_index(positions: np.ndarray, tree=None) -> tuple:
    """Robots sorted into square buckets about one mean spacing wide.

    Returns ``(gx, gy, x0, y0, side, starts, items)`` for :func:`cut_candidates`
    (``tree`` is not needed).
    """
    p = np.asarray(positions, dtype=np.float64)
    lo, hi = p.min(axis=0), p.max(axis=0)
    span = float(max(hi[0] - lo[0], hi[1] - lo[1], 1e-12))
    side = span / max(np.sqrt(len(p)), 1.0)
    gx = int(min((hi[0] - lo[0]) // side + 1, 4096))
    gy = int(min((hi[1] - lo[1]) // side + 1, 4096))
    ix = np.clip(((p[:, 0] - lo[0]) // side).astype(np.int64), 0, gx - 1)
    iy = np.clip(((p[:, 1] - lo[1]) // side).astype(np.int64), 0, gy - 1)
    b = iy * gx + ix
    items = np.argsort(b, kind="stable").astype(np.int64)
    starts = np.concatenate([[0], np.cumsum(np.bincount(b, minlength=gx * gy))]).astype(np.int64)
    return gx, gy, float(lo[0]), float(lo[1]), float(side), starts, items


def cut_candidates(
    cc, rows, positions, radii, lambdas, who, used, sigma, r_max, rc, index, batch: int = 8
) -> np.ndarray:
    """The compiled :func:`buvc.cells.certificate.intruders` over a :func:`bucket_index`."""
    lib = _library()
    gx, gy, x0, y0, side, starts, items = index
    table = np.full((len(rows), batch), -1, dtype=np.int64)
    v = _f(cc.vertices)
    lib.cut_candidates(
        len(rows),
        _i(rows),
        v.shape[1],
        v,
        _i(cc.counts),
        _f(positions),
        _f(radii),
        _f(lambdas),
        _i(who),
        used.shape[1],
        _i(used),
        _f(sigma),
        float(r_max),
        float(rc) if np.isfinite(rc) else 1e300,
        gx,
        gy,
        x0,
        y0,
        side,
        starts,
        items,
        batch,
        table,
    )
    return table


def cast(p, u, radius, walls) -> np.ndarray:
    """The compiled :func:`buvc.world.boundary.cast_numpy` (same arguments, same result)."""
    m, k = u.shape[:2]
    out = np.empty((m, k))
    _library().cast(
        m,
        k,
        len(walls.a),
        len(walls.radii),
        _f(p),
        _f(u),
        _f(radius),
        _f(walls.a),
        _f(walls.normal),
        _f(walls.tangent),
        _f(walls.length),
        _i(walls.ok),
        _f(walls.centres),
        _f(walls.radii),
        out,
    )
    return out


def prefix_rows(free, rho, dx, dy, out) -> None:
    """The compiled :func:`buvc.engines.grid_sums.prefix_rows_numpy` (same arguments, same sums)."""
    rows, nx = np.shape(rho)
    _library().prefix_rows(rows, nx, _f(free), _f(rho), _f(dx), _f(dy), out)
