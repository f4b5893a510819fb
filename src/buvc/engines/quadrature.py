"""Quadrature on triangles: pure functions over ``(t, 3, 2)`` arrays of triangles.

A *rule* is a pair ``(bary, weights)``: ``(m, 3)`` barycentric points and
``(m,)`` weights summing to one, so that the integral of ``f`` over a triangle
``T`` is approximated by ``|T| * sum_k weights[k] f(x_k)``. Two families:

- :func:`radon7`: the classical 7-point rule (Radon 1948, Dunavant's degree 5).
- :func:`collapsed_gauss`: the Stroud conical product of Gauss-Jacobi and
  Gauss-Legendre rules on the collapsed square, exact to degree ``2 n - 1``.

:func:`integrate_adaptive` refines triangles until the two rules agree.

Examples
--------
>>> tri = np.array([[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]])
>>> round(float(integrate_triangles(tri, lambda x, y: x * y, radon7())[0, 0]) * 24, 12)
1.0
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache

import numpy as np
from scipy.special import roots_jacobi, roots_legendre

__all__ = [
    "Integrand",
    "Rule",
    "bisect",
    "collapsed_gauss",
    "integrate_adaptive",
    "integrate_triangles",
    "max_edge",
    "radon7",
    "refine_to_edge",
    "rule_points",
    "subdivide",
    "triangle_areas",
    "triangle_rule",
]

Rule = tuple[np.ndarray, np.ndarray]
Integrand = Callable[[np.ndarray, np.ndarray], np.ndarray]


def _frozen(points: np.ndarray, weights: np.ndarray) -> Rule:
    points.setflags(write=False)
    weights.setflags(write=False)
    return points, weights


@lru_cache(maxsize=1)
def radon7() -> Rule:
    """The 7-point rule exact for polynomials of degree <= 5 (read-only arrays)."""
    s = np.sqrt(15.0)
    a1, a2 = (6.0 - s) / 21.0, (6.0 + s) / 21.0
    w1, w2 = (155.0 - s) / 1200.0, (155.0 + s) / 1200.0
    bary = [[1 / 3, 1 / 3, 1 / 3]]
    weights = [9.0 / 40.0]
    for a, w in ((a1, w1), (a2, w2)):
        b = 1.0 - 2.0 * a
        bary += [[b, a, a], [a, b, a], [a, a, b]]
        weights += [w, w, w]
    return _frozen(np.array(bary), np.array(weights))


@lru_cache(maxsize=16)
def collapsed_gauss(n: int) -> Rule:
    """The ``n * n``-point conical product rule, exact for degree <= ``2 n - 1``.

    The triangle ``(0,0), (1,0), (0,1)`` is the image of the unit square under
    ``(u, s) -> (u, (1 - u) s)``, with Jacobian ``1 - u``; Gauss-Jacobi with
    weight ``1 - u`` in ``u`` and Gauss-Legendre in ``s`` integrate the pulled
    back polynomial exactly.
    """
    xu, wu = roots_jacobi(n, 1.0, 0.0)
    xs, ws = roots_legendre(n)
    u = (1.0 + xu) / 2.0
    s = (1.0 + xs) / 2.0
    uu, ss = np.meshgrid(u, s, indexing="ij")
    v = (1.0 - uu) * ss
    w = np.outer(wu, ws).ravel()
    bary = np.column_stack([(1.0 - uu - v).ravel(), uu.ravel(), v.ravel()])
    return _frozen(bary, w / w.sum())


def triangle_rule(degree: int) -> Rule:
    """A rule exact for polynomials up to ``degree`` (the cheapest one here)."""
    if degree <= 5:
        return radon7()
    return collapsed_gauss((degree + 2) // 2)


def triangle_areas(tri: np.ndarray) -> np.ndarray:
    """Unsigned areas of ``(t, 3, 2)`` triangles, ``(t,)``."""
    e1 = tri[:, 1] - tri[:, 0]
    e2 = tri[:, 2] - tri[:, 0]
    return 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])


def rule_points(tri: np.ndarray, bary: np.ndarray) -> np.ndarray:
    """The rule's points in every triangle, ``(t, m, 2)``."""
    return np.matmul(bary[None], tri)


def integrate_triangles(tri: np.ndarray, integrand: Integrand, rule: Rule) -> np.ndarray:
    """Per-triangle integrals of a vector integrand.

    Parameters
    ----------
    tri
        ``(t, 3, 2)`` triangles.
    integrand
        ``f(x, y)`` with ``x, y`` of shape ``(t, m)``, returning ``(k, t, m)``
        (``k`` components) or ``(t, m)`` (one component).
    rule
        ``(bary, weights)``, e.g. :func:`radon7`.

    Returns
    -------
    ``(k, t)`` integrals (``k = 1`` for a scalar integrand).
    """
    tri = np.asarray(tri, float).reshape(-1, 3, 2)
    bary, weights = rule
    pts = rule_points(tri, bary)
    vals = np.asarray(integrand(pts[..., 0], pts[..., 1]), float)
    if vals.ndim == 2:
        vals = vals[None]
    return (vals @ weights) * triangle_areas(tri)[None]


def subdivide(tri: np.ndarray) -> np.ndarray:
    """Split each triangle into four by its edge midpoints, ``(4 t, 3, 2)``."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    ab, bc, ca = (a + b) / 2.0, (b + c) / 2.0, (c + a) / 2.0
    kids = np.stack(
        [
            np.stack([a, ab, ca], axis=1),
            np.stack([ab, b, bc], axis=1),
            np.stack([ca, bc, c], axis=1),
            np.stack([ab, bc, ca], axis=1),
        ],
        axis=1,
    )
    return kids.reshape(-1, 3, 2)


def bisect(tri: np.ndarray) -> np.ndarray:
    """Split each triangle in two at the midpoint of its longest edge, ``(2 t, 3, 2)``.

    Unlike :func:`subdivide` this shortens long thin triangles where they are long.
    """
    e = np.roll(tri, -1, axis=1) - tri  # edge k runs from vertex k to k + 1
    k = np.argmax(np.hypot(e[..., 0], e[..., 1]), axis=1)
    t = np.arange(len(tri))
    a, b, c = tri[t, k], tri[t, (k + 1) % 3], tri[t, (k + 2) % 3]
    m = (a + b) / 2.0
    return np.stack([np.stack([a, m, c], axis=1), np.stack([m, b, c], axis=1)], axis=1).reshape(
        -1, 3, 2
    )


def max_edge(tri: np.ndarray) -> np.ndarray:
    """Longest edge of each triangle, ``(t,)``."""
    e = tri - np.roll(tri, -1, axis=1)
    return np.hypot(e[..., 0], e[..., 1]).max(axis=1)


def refine_to_edge(tri: np.ndarray, h: float) -> np.ndarray:
    """Subdivide triangles until every edge is at most ``h`` long."""
    tri = np.asarray(tri, float).reshape(-1, 3, 2)
    done = []
    while len(tri):
        big = max_edge(tri) > h
        done.append(tri[~big])
        tri = bisect(tri[big])
    return np.concatenate(done) if done else tri


def integrate_adaptive(
    tri: np.ndarray,
    integrand: Integrand,
    rtol: float = 1e-9,
    low: int = 7,
    high: int = 11,
    max_levels: int = 24,
    max_triangles: int = 50_000,
) -> np.ndarray:
    """Integrate a smooth vector integrand over a union of triangles.

    Each triangle is integrated with a degree-``low`` and a degree-``high``
    rule; the higher one is kept where the two agree to within the triangle's
    share (by area) of ``rtol`` times the L1 size of each component's
    integral (or to rounding), and the triangle is bisected otherwise.
    ``|high - low|`` over-estimates the error of the kept value, so the result
    is usually far more accurate than ``rtol``. Refinement stops after
    ``max_levels`` levels or when more than ``max_triangles`` would be active.

    Returns
    -------
    ``(k,)`` integrals.
    """
    tri = np.asarray(tri, float).reshape(-1, 3, 2)
    (blo, wlo), (bhi, whi) = triangle_rule(low), triangle_rule(high)
    m = len(whi)
    both = (np.concatenate([bhi, blo]), np.zeros(m + len(wlo)))
    total_area = float(triangle_areas(tri).sum())
    if len(tri) == 0 or total_area == 0.0:
        k = np.asarray(integrand(np.zeros((1, 1)), np.zeros((1, 1))))
        return np.zeros(1 if k.ndim == 2 else k.shape[0])
    total = np.zeros(0)
    scale = None
    for level in range(max_levels + 1):
        pts = rule_points(tri, both[0])
        vals = np.asarray(integrand(pts[..., 0], pts[..., 1]), float)
        vals = vals[None] if vals.ndim == 2 else vals
        areas = triangle_areas(tri)[None]
        hi = (vals[..., :m] @ whi) * areas
        lo = (vals[..., m:] @ wlo) * areas
        if scale is None:
            scale = np.abs(hi).sum(axis=1)
            total = np.zeros(len(scale))
        tol = rtol * scale[:, None] * (areas / total_area)
        tol = np.maximum(tol, 64.0 * np.finfo(float).eps * np.abs(hi))
        ok = np.all(np.abs(hi - lo) <= tol, axis=0)
        if level == max_levels or 4 * np.count_nonzero(~ok) > max_triangles:
            ok[:] = True
        total += hi[:, ok].sum(axis=1)
        if ok.all():
            break
        tri = bisect(tri[~ok])
    return total
