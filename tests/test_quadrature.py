"""Triangle quadrature: exactness degrees, subdivision, adaptive accuracy."""

from __future__ import annotations

from math import erf, factorial, pi, sqrt

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from buvc.engines.quadrature import (
    bisect,
    collapsed_gauss,
    integrate_adaptive,
    integrate_triangles,
    max_edge,
    radon7,
    refine_to_edge,
    subdivide,
    triangle_areas,
    triangle_rule,
)

REFERENCE = np.array([[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]])
RULES = [(radon7(), 5), (collapsed_gauss(3), 5), (collapsed_gauss(4), 7), (collapsed_gauss(6), 11)]


def rect_monomial(a: int, b: int, x0, x1, y0, y1) -> float:
    """Closed form of the integral of x^a y^b over a rectangle."""
    return (x1 ** (a + 1) - x0 ** (a + 1)) / (a + 1) * (y1 ** (b + 1) - y0 ** (b + 1)) / (b + 1)


def fan(x0, x1, y0, y1, c) -> np.ndarray:
    """The rectangle as four triangles around an interior point ``c``."""
    corners = np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]])
    return np.array([[c, corners[k], corners[(k + 1) % 4]] for k in range(4)])


@pytest.mark.parametrize(("rule", "degree"), RULES)
def test_rule_is_a_weighted_mean_over_interior_points(rule, degree):
    bary, w = rule
    assert w.sum() == pytest.approx(1.0, abs=1e-14)
    assert np.all(w > 0) and np.all(bary > 0)
    np.testing.assert_allclose(bary.sum(axis=1), 1.0, atol=1e-14)


@pytest.mark.parametrize(("rule", "degree"), RULES)
def test_exact_on_reference_triangle_up_to_degree_and_not_beyond(rule, degree):
    worst_above = 0.0
    for a in range(degree + 2):
        for b in range(degree + 2 - a):
            exact = factorial(a) * factorial(b) / factorial(a + b + 2)
            got = integrate_triangles(REFERENCE, lambda x, y, a=a, b=b: x**a * y**b, rule)[0, 0]
            if a + b <= degree:
                assert got == pytest.approx(exact, rel=1e-13), (a, b)
            else:
                worst_above = max(worst_above, abs(got / exact - 1))
    assert worst_above > 1e-8  # the claimed degree is the true one


@settings(max_examples=40, deadline=None)
@given(
    st.floats(-3, 3),
    st.floats(0.1, 4),
    st.floats(-3, 3),
    st.floats(0.1, 4),
    st.floats(0.05, 0.95),
    st.floats(0.05, 0.95),
    st.sampled_from(range(len(RULES))),
)
def test_exact_for_monomials_on_any_triangles(x0, w, y0, h, fx, fy, k):
    rule, degree = RULES[k]
    x1, y1 = x0 + w, y0 + h
    tri = fan(x0, x1, y0, y1, np.array([x0 + fx * w, y0 + fy * h]))
    for a in range(degree + 1):
        for b in range(degree + 1 - a):
            exact = rect_monomial(a, b, x0, x1, y0, y1)
            got = integrate_triangles(tri, lambda x, y, a=a, b=b: x**a * y**b, rule).sum()
            scale = rect_monomial(a, b, 0, max(abs(x0), abs(x1)), 0, max(abs(y0), abs(y1)))
            assert abs(got - exact) <= 1e-12 * max(scale, 1.0), (a, b)


def test_vector_integrand_gives_one_row_per_component():
    out = integrate_triangles(
        np.concatenate([REFERENCE, REFERENCE + 1.0]),
        lambda x, y: np.stack([x, y, x * 0 + 1]),
        radon7(),
    )
    assert out.shape == (3, 2)
    np.testing.assert_allclose(out[:, 0], [1 / 6, 1 / 6, 1 / 2])
    np.testing.assert_allclose(out[:, 1], [1 / 6 + 1 / 2, 1 / 6 + 1 / 2, 1 / 2])


def test_triangle_rule_picks_a_rule_of_at_least_that_degree():
    for d in range(1, 14):
        rule = triangle_rule(d)
        got = integrate_triangles(REFERENCE, lambda x, y, d=d: x**d, rule)[0, 0]
        assert got == pytest.approx(factorial(d) / factorial(d + 2), rel=1e-12)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-5, 5), min_size=6, max_size=6), st.floats(0.05, 2.0))
def test_subdivision_preserves_area_and_bounds_edges(coords, h):
    tri = np.array(coords, float).reshape(1, 3, 2)
    kids = subdivide(tri)
    assert kids.shape == (4, 3, 2)
    assert triangle_areas(kids).sum() == pytest.approx(triangle_areas(tri)[0], abs=1e-12)
    halves = bisect(tri)
    assert halves.shape == (2, 3, 2)
    assert triangle_areas(halves).sum() == pytest.approx(triangle_areas(tri)[0], abs=1e-12)
    assert np.all(max_edge(halves) <= max_edge(tri)[0] + 1e-12)
    fine = refine_to_edge(tri, h)
    assert np.all(max_edge(fine) <= h)
    assert triangle_areas(fine).sum() == pytest.approx(triangle_areas(tri)[0], abs=1e-10)


def gauss_1d(k: float, c: float, x0: float, x1: float) -> float:
    """Closed form of the integral of exp(-k (x - c)^2) over [x0, x1]."""
    return sqrt(pi / k) / 2 * (erf(sqrt(k) * (x1 - c)) - erf(sqrt(k) * (x0 - c)))


@pytest.mark.parametrize("sigma", [1.0, 0.3, 0.1])
def test_adaptive_gaussian_over_a_square_matches_erf(sigma):
    k = 1.0 / (2.0 * sigma**2)
    c = (3.5, 3.2)
    tri = np.array([[[0, 0], [5, 0], [5, 5]], [[0, 0], [5, 5], [0, 5]]], float)
    got = integrate_adaptive(
        refine_to_edge(tri, sigma), lambda x, y: np.exp(-k * ((x - c[0]) ** 2 + (y - c[1]) ** 2))
    )
    exact = gauss_1d(k, c[0], 0, 5) * gauss_1d(k, c[1], 0, 5)
    assert got.shape == (1,)
    assert abs(got[0] / exact - 1) < 1e-10


def test_adaptive_refines_where_needed_and_is_exact_for_polynomials():
    tri = np.array([[[0, 0], [5, 0], [5, 5]], [[0, 0], [5, 5], [0, 5]]], float)
    got = integrate_adaptive(tri, lambda x, y: np.stack([x**3 * y**2, x * 0 + 1]))
    np.testing.assert_allclose(got, [rect_monomial(3, 2, 0, 5, 0, 5), 25.0], rtol=1e-13)
    # A sharp peak that the unrefined rules miss entirely is found by refinement.
    peak = integrate_adaptive(tri, lambda x, y: np.exp(-200.0 * ((x - 1) ** 2 + (y - 1) ** 2)))
    assert peak[0] == pytest.approx(pi / 200.0, rel=1e-8)


def test_adaptive_of_nothing_is_zero():
    got = integrate_adaptive(np.empty((0, 3, 2)), lambda x, y: np.stack([x, y]))
    np.testing.assert_array_equal(got, [0.0, 0.0])
