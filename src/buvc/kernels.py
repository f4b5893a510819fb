"""Optional compiled kernels for the grid engine's inner loops.

``buvc._kernels`` is a small C file built at install time (``setup.py``,
``optional=True``: without a compiler buvc still installs and uses numpy).
Its two functions are called through ctypes. Set ``BUVC_NO_KERNELS=1`` to force
the numpy code, which the tests compare with the kernels.
"""

from __future__ import annotations

import ctypes
import os
from functools import lru_cache

import numpy as np

_D = np.ctypeslib.ndpointer(dtype=np.float64, flags="C_CONTIGUOUS")
_I = np.ctypeslib.ndpointer(dtype=np.int64, flags="C_CONTIGUOUS")
_i64 = ctypes.c_int64
_f64 = ctypes.c_double


@lru_cache(maxsize=1)
def _library():
    if os.environ.get("BUVC_NO_KERNELS"):
        return None
    try:
        from . import _kernels
    except ImportError:
        return None
    lib = ctypes.CDLL(_kernels.__file__)
    lib.buvc_clip_cells.argtypes = [_i64, _i64, _i64, _D, _D, _D, _I, _I, _D, _I, _I]
    lib.buvc_clip_cells.restype = None
    lib.buvc_row_sums.argtypes = [_i64, _i64, _D, _I, _D, _D, _f64, _f64, _f64, _i64, _i64,
                                  _D, _D]
    lib.buvc_row_sums.restype = None
    lib.buvc_cut_candidates.argtypes = [_i64, _I, _i64, _D, _I, _D, _D, _D, _I, _i64, _I, _D,
                                        _f64, _f64, _i64, _i64, _f64, _f64, _f64, _I, _I, _i64,
                                        _I]
    lib.buvc_cut_candidates.restype = None
    return lib


def available() -> bool:
    """Whether the compiled kernels are in use."""
    return _library() is not None


def clip_cells(positions, radii, lambdas, who, nbrs, vertices, sources, counts):
    """Clip the padded polygons of robots ``who`` by their neighbours' half-planes.

    Same contract as the numpy path of :func:`buvc.cells.clip_cells`; returns
    new ``(vertices, counts, sources)`` trimmed to the widest polygon.
    """
    lib = _library()
    m, k = nbrs.shape
    cap = vertices.shape[1] + k + 1
    v = np.zeros((m, cap, 2))
    v[:, : vertices.shape[1]] = vertices
    s = np.full((m, cap), -1, dtype=np.int64)
    s[:, : sources.shape[1]] = sources
    c = np.ascontiguousarray(counts, dtype=np.int64).copy()
    lib.buvc_clip_cells(
        m, k, cap, np.ascontiguousarray(positions, dtype=np.float64),
        np.ascontiguousarray(radii, dtype=np.float64),
        np.ascontiguousarray(lambdas, dtype=np.float64),
        np.ascontiguousarray(who, dtype=np.int64), np.ascontiguousarray(nbrs, dtype=np.int64),
        v, s, c,
    )
    width = max(int(c.max(initial=0)), 1)
    return v[:, :width], c, s[:, :width]


def row_sums(cc, grid) -> np.ndarray:
    """Per cell ``(count, sum rho, sum x rho, sum y rho, sum rho |q|^2)`` over its grid rows."""
    lib = _library()
    m = cc.n
    v = np.ascontiguousarray(cc.vertices, dtype=np.float64)
    sums = np.zeros((m, 5))
    lib.buvc_row_sums(
        m, v.shape[1], v, np.ascontiguousarray(cc.counts, dtype=np.int64),
        np.ascontiguousarray(cc.positions, dtype=np.float64),
        np.ascontiguousarray(cc.ranges, dtype=np.float64), grid.x0, grid.y0, grid.h,
        grid.nx, grid.ny, grid.prefix, sums,
    )
    return sums


def bucket_grid(positions: np.ndarray) -> tuple:
    """Robots sorted into square buckets about one mean spacing wide.

    Returns ``(gx, gy, x0, y0, side, starts, items)`` for :func:`cut_candidates`.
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


def cut_candidates(cc, rows, positions, radii, lambdas, who, used, sigma, r_max, rc, grid,
                   batch: int = 8) -> np.ndarray:
    """The compiled :func:`buvc.cells._intruders`: an ``(len(rows), batch)`` table."""
    lib = _library()
    gx, gy, x0, y0, side, starts, items = grid
    table = np.full((len(rows), batch), -1, dtype=np.int64)
    v = np.ascontiguousarray(cc.vertices, dtype=np.float64)
    lib.buvc_cut_candidates(
        len(rows), np.ascontiguousarray(rows, dtype=np.int64), v.shape[1], v,
        np.ascontiguousarray(cc.counts, dtype=np.int64),
        np.ascontiguousarray(positions, dtype=np.float64),
        np.ascontiguousarray(radii, dtype=np.float64),
        np.ascontiguousarray(lambdas, dtype=np.float64), np.ascontiguousarray(who, np.int64),
        used.shape[1], np.ascontiguousarray(used, dtype=np.int64),
        np.ascontiguousarray(sigma, dtype=np.float64), float(r_max),
        float(rc) if np.isfinite(rc) else 1e300, gx, gy, x0, y0, side, starts, items, batch,
        table,
    )
    return table
