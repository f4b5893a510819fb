"""Grid engine: properties of the cells, and brute-force labelling as the reference."""

from __future__ import annotations

import numpy as np
import pytest
import shapely
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

from buvc import kernels
from buvc.cells.convex import clip_cells, convex_cells
from buvc.cells.halfplanes import boundary_offset, box_cells, pair_weight
from buvc.config.scenario import CellSettings
from buvc.engines.grid import GridEngine
from buvc.engines.shadows import visible_from
from buvc.world.density import ConstantDensity, GaussianDensity, LinearDensity
from buvc.world.environment import Environment, Polygon
from buvc.world.robots import Robots
from helpers import WORLDS, random_team

H = 0.025
SETTINGS = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
ENGINES = {
    name: GridEngine.build(env, GaussianDensity((3.5, 3.5)), H) for name, env in WORLDS.items()
}


def _points(eng: GridEngine):
    xs = eng.x0 + (np.arange(eng.nx) + 0.5) * eng.h
    ys = eng.y0 + (np.arange(eng.ny) + 0.5) * eng.h
    return np.meshgrid(xs, ys)


def brute_labels(eng: GridEngine, team: Robots, cells: CellSettings) -> np.ndarray:
    """Every grid point tested against every pairwise condition (docs/method.md)."""
    X, Y = _points(eng)
    q = np.stack([X.ravel(), Y.ravel()], axis=1)
    r = cells.effective_radii(team)
    lam = cells.effective_uncertainties(team)
    rng = cells.ranges(team)
    p = team.positions
    lab = np.full(len(q), -1)
    for i in range(team.n):
        ok = eng.free.ravel().copy()
        if rng is not None:
            ok &= np.hypot(*(q - p[i]).T) <= rng[i]
        for j in range(team.n):
            d = np.hypot(*(p[i] - p[j]))
            if j == i or (cells.communication_range is not None and d > cells.communication_range):
                continue
            w = pair_weight(p[i], p[j], r[i], r[j], lam[i], lam[j])
            ok &= ((q - p[i]) ** 2).sum(1) - ((q - p[j]) ** 2).sum(1) <= -w + 1e-12
        assert not (ok & (lab >= 0)).any(), "cells overlap"
        lab[ok] = i
    return lab.reshape(X.shape)


@SETTINGS
@given(seed=st.integers(0, 2**31), n=st.integers(2, 12), world=st.sampled_from(sorted(WORLDS)))
def test_voronoi_cells_are_nearest_robot_labels(seed, n, world):
    eng = ENGINES[world]
    team = random_team(seed, n, eng.environment)
    part = eng.partition(team, CellSettings(kind="voronoi"), labels=True)
    X, Y = _points(eng)
    _, nearest = cKDTree(team.positions).query(np.stack([X.ravel(), Y.ravel()], 1))
    nearest = np.where(eng.free.ravel(), nearest, -1).reshape(X.shape)
    # Ties on a bisector are measure-zero; allow a handful of points.
    assert (nearest != part.labels).sum() <= 2
    assert part.areas.sum() == pytest.approx(eng.free.sum() * H * H)


@SETTINGS
@given(
    seed=st.integers(0, 2**31),
    n=st.integers(2, 10),
    kind=st.sampled_from(["voronoi", "buffered", "buvc"]),
    rc=st.sampled_from([None, 1.5, 2.5]),
    world=st.sampled_from(sorted(WORLDS)),
)
def test_grid_cells_match_the_pairwise_definition(seed, n, kind, rc, world):
    eng = ENGINES[world]
    team = random_team(seed, n, eng.environment)
    cells = CellSettings(kind=kind, communication_range=rc)
    part = eng.partition(team, cells, labels=True)
    ref = brute_labels(eng, team, cells)
    # Points exactly on a boundary are the only possible disagreement.
    assert (ref != part.labels).sum() <= 2
    counts = np.bincount(part.labels[part.labels >= 0], minlength=n)
    np.testing.assert_allclose(part.areas, counts * H * H)


@SETTINGS
@given(seed=st.integers(0, 2**31), n=st.integers(2, 10), world=st.sampled_from(sorted(WORLDS)))
def test_neighbouring_cells_keep_the_buffer(seed, n, world):
    eng = ENGINES[world]
    team = random_team(seed, n, eng.environment, r_max=0.3)
    part = eng.partition(team, CellSettings(kind="buvc"), labels=True)
    X, Y = _points(eng)
    pts = [np.stack([X[part.labels == i], Y[part.labels == i]], 1) for i in range(n)]
    for i in range(n):
        for j in part.neighbors[i]:
            if len(pts[i]) and len(pts[j]):
                gap = cKDTree(pts[j]).query(pts[i])[0].min()
                need = team.radii[i] + team.radii[j]
                assert gap >= need - H * np.sqrt(2) - 1e-9


@SETTINGS
@given(
    seed=st.integers(0, 2**31), n=st.integers(2, 10), i=st.integers(0, 9), bump=st.floats(0.01, 1.0)
)
def test_raising_uncertainty_never_shrinks_the_cell(seed, n, i, bump):
    eng = ENGINES["obstacles"]
    team = random_team(seed, n, eng.environment, lam_max=0.9)
    i %= n
    lam = team.uncertainties.copy()
    lam[i] = min(1.0, lam[i] + bump)
    before = eng.partition(team, CellSettings(kind="buvc"), labels=True)
    after = eng.partition(
        Robots(team.positions, team.radii, lam), CellSettings(kind="buvc"), labels=True
    )
    assert after.areas[i] >= before.areas[i]
    # Not only the area: the old cell is a subset of the new one.
    assert np.all(after.labels[before.labels == i] == i)


def test_swapping_uncertainties_mirrors_a_symmetric_pair():
    env = Environment(Polygon.rectangle(0, 0, 4, 2))
    eng = GridEngine.build(env, ConstantDensity(), 0.01)
    p = np.array([[1.2, 1.0], [2.8, 1.0]])
    a = eng.partition(Robots(p, [0.2, 0.2], [0.9, 0.1]), CellSettings(), labels=True)
    b = eng.partition(Robots(p, [0.2, 0.2], [0.1, 0.9]), CellSettings(), labels=True)
    assert a.areas[0] > a.areas[1]  # the more uncertain robot gets the larger cell
    np.testing.assert_allclose(a.areas, b.areas[::-1])
    np.testing.assert_allclose(a.centroids[0], [4 - b.centroids[1][0], b.centroids[1][1]])
    mirrored = b.labels[:, ::-1]
    swapped = np.where(mirrored >= 0, 1 - mirrored, -1)
    assert (swapped != a.labels).sum() == 0


@pytest.mark.parametrize("lam", [(0.0, 0.0), (0.5, 0.5), (0.8, 0.3), (1.0, 0.0)])
def test_areas_plus_buffer_equal_the_free_area(lam):
    env = Environment(Polygon.rectangle(0, 0, 4, 2))
    eng = GridEngine.build(env, ConstantDensity(), 0.005)
    team = Robots(np.array([[1.0, 1.0], [3.0, 1.0]]), [0.15, 0.25], lam)
    part = eng.partition(team, CellSettings())
    buffer = (0.15 + 0.25) * 2.0  # a strip r_i + r_j wide across the 2-high region
    assert part.areas.sum() + buffer == pytest.approx(8.0, abs=2 * 0.005 * 2)
    t = boundary_offset(2.0, 0.15, 0.25, lam[0], lam[1])
    assert part.areas[0] == pytest.approx((1.0 + t) * 2.0, abs=0.005 * 2 * 2)


def test_linear_density_centroid_matches_closed_form():
    env = Environment(Polygon.rectangle(0, 0, 2, 1))
    eng = GridEngine.build(env, LinearDensity(gradient=(1.0, 0.0), offset=0.0), 0.001)
    part = eng.partition(Robots.make([[1.0, 0.5]]), CellSettings(kind="voronoi"))
    # rho = x on [0, 2] x [0, 1]: mass 2, centroid x = (8/3) / 2 = 4/3.
    assert part.masses[0] == pytest.approx(2.0, rel=1e-6)
    assert part.centroids[0][0] == pytest.approx(4 / 3, rel=1e-6)
    # cost = int x ((x - 1)^2 + (y - 0.5)^2) = 2/3 + 2/12
    assert part.costs[0] == pytest.approx(2 / 3 + 1 / 6, rel=1e-5)


def test_one_robot_cell_equals_its_row_of_the_partition():
    eng = ENGINES["obstacles"]
    team = random_team(3, 12, eng.environment)
    cells = CellSettings(communication_range=2.0, visibility=True)
    whole = eng.partition(team, cells)
    for i in range(team.n):
        one = eng.cell(team, i, cells)
        assert one.areas[0] == pytest.approx(whole.areas[i])
        np.testing.assert_allclose(one.centroids[0], whole.centroids[i])


@pytest.mark.parametrize("rc", [None, 9.0])
@pytest.mark.parametrize("compiled", [True, False])
def test_neighbour_search_matches_all_pairs_for_many_robots(rc, compiled, monkeypatch):
    if not compiled:
        monkeypatch.setattr(kernels, "chosen", kernels.numpy_kernels)
    rng = np.random.default_rng(7)
    p = rng.uniform(0, 100, (400, 2))
    r = rng.uniform(0, 0.3, 400)
    lam = rng.uniform(0, 1, 400)
    fast = convex_cells(p, r, lam, (0, 0, 100, 100), rc)
    for i in rng.choice(400, 25, replace=False):
        near = [j for j in range(400) if j != i and (rc is None or np.hypot(*(p[j] - p[i])) <= rc)]
        others = np.array([near])
        ref = convex_cells(p, r, lam, (0, 0, 100, 100), rc, who=np.array([i]))
        v, c, _ = clip_cells(p, r, lam, np.array([i]), others, *box_cells((0, 0, 100, 100), 1))
        a = shapely.Polygon(v[0, : c[0]])
        assert a.symmetric_difference(shapely.Polygon(fast.polygon(i))).area < 1e-9
        assert a.symmetric_difference(shapely.Polygon(ref.polygon(0))).area < 1e-9


@pytest.mark.parametrize("n", [1, 2, 3, 5, 30])
def test_collinear_and_tiny_teams(n):
    """Degenerate triangulations (collinear robots, fewer than four) still work."""
    env = WORLDS["square"]
    eng = ENGINES["square"]
    team = Robots.make(np.column_stack([np.linspace(0.3, 4.7, n), np.full(n, 2.5)]), 0.05, 0.0)
    cells = CellSettings(kind="buffered")
    part = eng.partition(team, cells, labels=True)
    assert (brute_labels(eng, team, cells) != part.labels).sum() <= 2
    assert part.areas.sum() <= env.free_area + 1e-9


@SETTINGS
@given(
    seed=st.integers(0, 2**31),
    n=st.integers(1, 8),
    world=st.sampled_from(sorted(WORLDS)),
    rc=st.sampled_from([None, 2.0]),
)
def test_visibility_rows_match_point_by_point_visibility(seed, n, world, rc):
    eng = ENGINES[world]
    team = random_team(seed, n, eng.environment)
    cells = CellSettings(kind="buvc", communication_range=rc, visibility=True)
    part = eng.partition(team, cells, labels=True)
    ref = brute_labels(eng, team, CellSettings(kind="buvc", communication_range=rc))
    X, Y = _points(eng)
    for i in range(n):
        mine = ref == i
        vis = visible_from(
            team.positions[i], X[mine], Y[mine], eng.seg_a, eng.seg_b, eng.circle_c, eng.circle_r
        )
        hidden = np.zeros_like(mine)
        hidden[mine] = ~vis
        ref[hidden] = -1
    assert (ref != part.labels).sum() <= 3
    counts = np.bincount(part.labels[part.labels >= 0], minlength=n)
    np.testing.assert_allclose(part.areas, counts * H * H)


@pytest.mark.skipif(not kernels.available(), reason="compiled kernels not built")
@pytest.mark.parametrize(
    "kind,rc,vis",
    [
        ("voronoi", None, False),
        ("buvc", None, False),
        ("buvc", 2.0, False),
        ("buvc", None, True),
        ("buvc", 2.0, True),
    ],
)
def test_compiled_kernels_equal_the_numpy_code(kind, rc, vis, monkeypatch):
    """The C loops and the numpy code compute the same cells and sums (shadows too)."""
    eng = ENGINES["obstacles"]
    team = random_team(11, 12, eng.environment, lam_max=1.0)
    cells = CellSettings(kind=kind, communication_range=rc, visibility=vis)
    fast = eng.partition(team, cells)
    monkeypatch.setattr(kernels, "chosen", kernels.numpy_kernels)
    assert not kernels.available()
    slow = eng.partition(team, cells)
    np.testing.assert_allclose(fast.areas, slow.areas, rtol=0, atol=1e-12)
    np.testing.assert_allclose(fast.masses, slow.masses, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(fast.centroids, slow.centroids, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(fast.costs, slow.costs, rtol=1e-9, atol=1e-12)
    assert [tuple(x) for x in fast.neighbors] == [tuple(x) for x in slow.neighbors]


@pytest.mark.skipif(not kernels.available(), reason="compiled kernels not built")
@pytest.mark.parametrize("world", sorted(WORLDS))
def test_compiled_prefix_sums_equal_the_numpy_ones_exactly(world, monkeypatch):
    """The engine's set-up in C adds the same numbers in the same order as np.cumsum."""
    fast = GridEngine.build(WORLDS[world], GaussianDensity((3.5, 3.5)), 0.05)
    monkeypatch.setattr(kernels, "chosen", kernels.numpy_kernels)
    slow = GridEngine.build(WORLDS[world], GaussianDensity((3.5, 3.5)), 0.05)
    np.testing.assert_array_equal(fast.prefix, slow.prefix)
