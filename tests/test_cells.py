"""buvc.cells.convex: the BUVC weight and offsets, half-plane clipping and the convex cells,
against independent computations (the cell formula point by point, shapely, scipy's
half-space intersection)."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull, HalfspaceIntersection

from buvc.cells.convex import convex_cells
from buvc.cells.halfplanes import BOX, boundary_offset, clip_polygons, halfplanes, pair_weight

FEW = settings(max_examples=30, deadline=None)
coord = st.floats(-5.0, 5.0)
radius = st.floats(0.0, 0.5)
lam = st.floats(0.0, 1.0)


@FEW
@given(coord, coord, coord, coord, radius, radius, lam, lam)
def test_the_weights_of_a_pair_add_up_and_its_buffer_is_r_i_plus_r_j(
    x1, y1, x2, y2, ri, rj, li, lj
):
    d = float(np.hypot(x2 - x1, y2 - y1))
    wij = pair_weight([x1, y1], [x2, y2], ri, rj, li, lj)
    wji = pair_weight([x2, y2], [x1, y1], rj, ri, lj, li)
    assert wij + wji == pytest.approx(2 * (ri + rj) * d, abs=1e-9)  # the safety theorem's key
    tij, tji = boundary_offset(d, ri, rj, li, lj), boundary_offset(d, rj, ri, lj, li)
    assert tij + tji == pytest.approx(d - ri - rj, abs=1e-9)  # a strip r_i + r_j wide
    gap = d - ri - rj
    lo, hi = sorted((gap / 4, 3 * gap / 4))
    assert lo - 1e-9 <= tij <= hi + 1e-9
    if li > lj and gap > 0:  # the more uncertain robot gets the larger share
        assert tij >= tji - 1e-12


@FEW
@given(coord, coord, coord, coord, radius, radius, lam, lam, st.floats(-3.0, 3.0))
def test_a_half_planes_boundary_is_where_the_cell_condition_is_tight(
    x1, y1, x2, y2, ri, rj, li, lj, s
):
    p = np.array([[x1, y1], [x2, y2]])
    if np.hypot(*(p[1] - p[0])) < 1e-3:
        return
    a, b, valid = halfplanes(
        p, np.array([ri, rj]), np.array([li, lj]), np.array([[0]]), np.array([[1]])
    )
    assert valid[0, 0]
    u = a[0, 0]
    q = u * b[0, 0] + s * np.array([-u[1], u[0]])  # a point of the line a . q = b
    w = pair_weight(p[0], p[1], ri, rj, li, lj)
    lhs = np.sum((p[0] - q) ** 2) - np.sum((p[1] - q) ** 2)
    assert lhs == pytest.approx(-w, abs=1e-8 * (1 + abs(w) + np.sum(q * q)))


def _random_convex(rng, k) -> np.ndarray:
    pts = rng.uniform(-2, 2, (k, 2))
    hull = ConvexHull(pts)
    return pts[hull.vertices]  # counter-clockwise


@pytest.mark.parametrize("seed", range(20))
def test_clipping_agrees_with_shapely_and_labels_the_new_edge(seed):
    rng = np.random.default_rng(seed)
    m = 6
    polys = [_random_convex(rng, 12) for _ in range(m)]
    cap = max(len(p) for p in polys)
    v = np.zeros((m, cap, 2))
    counts = np.array([len(p) for p in polys])
    for i, p in enumerate(polys):
        v[i, : len(p)] = p
    sources = np.tile(np.arange(cap), (m, 1)) + 100
    theta = rng.uniform(0, 2 * np.pi, m)
    a = np.column_stack([np.cos(theta), np.sin(theta)])
    b = rng.uniform(-1.5, 1.5, m)
    out, n_out, src = clip_polygons(v, counts, sources, a, b, np.ones(m, bool), np.full(m, 7))
    for i, p in enumerate(polys):
        big = 10.0
        t = np.array([-a[i, 1], a[i, 0]])
        base = a[i] * b[i]
        half = shapely.Polygon(
            [
                base - big * t,
                base + big * t,
                base + big * t - big * a[i],
                base - big * t - big * a[i],
            ]
        )
        ref = shapely.Polygon(p).intersection(half)
        got = shapely.Polygon(out[i, : n_out[i]]) if n_out[i] else shapely.Polygon()
        assert got.area == pytest.approx(ref.area, abs=1e-12)
        if n_out[i]:
            assert shapely.Polygon(out[i, : n_out[i]]).exterior.is_ccw
            q = out[i, : n_out[i]]
            new = src[i, : n_out[i]] == 7
            # An edge labelled with the new source lies on the clipping line.
            on = np.abs(q @ a[i] - b[i]) < 1e-9
            assert np.all(on[new] & np.roll(on, -1)[new])
            assert new.sum() == (1 if ref.area < shapely.Polygon(p).area - 1e-12 else 0)


def test_an_invalid_half_plane_leaves_the_polygon_alone():
    square = np.array([[[0, 0], [1, 0], [1, 1], [0, 1]]], float)
    out, n, src = clip_polygons(
        square,
        np.array([4]),
        np.full((1, 4), BOX),
        np.array([[1.0, 0.0]]),
        np.array([0.5]),
        np.array([False]),
        np.array([3]),
    )
    np.testing.assert_array_equal(out[0, : n[0]], square[0])


@st.composite
def teams(draw):
    n = draw(st.integers(2, 25))
    seed = draw(st.integers(0, 2**31))
    rng = np.random.default_rng(seed)
    p = rng.uniform(0, 10, (n, 2))
    r = rng.uniform(0, draw(st.sampled_from([0.0, 0.2, 0.6])), n)
    lams = rng.uniform(0, draw(st.sampled_from([0.0, 1.0])), n)
    d = np.hypot(*(p[:, None] - p[None]).transpose(2, 0, 1)) - r[:, None] - r[None]
    np.fill_diagonal(d, np.inf)
    keep = []
    for i in range(n):  # drop robots overlapping one already kept
        if all(d[i, j] > 1e-2 for j in keep):
            keep.append(i)
    rc = draw(st.sampled_from([None, 3.0]))
    return p[keep], r[keep], lams[keep], rc


@FEW
@given(teams())
def test_convex_cells_are_the_intersection_of_every_half_plane(team):
    """Each cell against scipy's half-space intersection of *all* its constraints
    (every robot in range and the box), computed without the neighbour certificate."""
    p, r, lams, rc = team
    n = len(p)
    bounds = (0.0, 0.0, 10.0, 10.0)
    cc = convex_cells(p, r, lams, bounds, communication_range=rc)
    for i in range(n):
        others = np.array(
            [j for j in range(n) if j != i and (rc is None or np.hypot(*(p[j] - p[i])) <= rc)], int
        )
        rows = np.zeros((1, len(others)), int) + i
        a, b, valid = halfplanes(p, r, lams, rows, others[None])
        box_a = np.array([[-1.0, 0], [1, 0], [0, -1], [0, 1]])
        box_b = np.array([0.0, 10.0, 0.0, 10.0])
        A = np.concatenate([a[0][valid[0]], box_a])
        B = np.concatenate([b[0][valid[0]], box_b])
        hs = HalfspaceIntersection(np.column_stack([A, -B]), p[i])
        area = ConvexHull(hs.intersections).volume
        poly = cc.polygon(i)
        assert shapely.Polygon(poly).area == pytest.approx(area, rel=1e-9, abs=1e-9)
        # Every vertex satisfies every constraint; each neighbour is a real edge.
        assert np.all(poly @ A.T - B[None] <= 1e-9)
        for j in cc.neighbors(i):
            assert j in others


def test_neighbours_with_a_range_are_the_edges_reaching_into_the_disc():
    p = np.array([[1.0, 2.5], [2.9, 2.5], [4.0, 2.5]])
    cc = convex_cells(p, 0.0, 0.0, (0, 0, 5, 5), communication_range=2.0, ranges=np.full(3, 0.9))
    # 0 and 1 are in range, but their bisector is 0.95 from both: beyond the 0.9 disc.
    assert [cc.neighbors(i) for i in range(3)] == [(), (2,), (1,)]
