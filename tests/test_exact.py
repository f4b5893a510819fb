"""The exact engine: cells against scipy's Voronoi, the safety theorem, integrals, visibility."""

from __future__ import annotations

from math import asin, erf, exp, pi, sqrt, tan

import numpy as np
import pytest
import shapely
from hypothesis import assume, given, settings
from hypothesis import strategies as st
from scipy.spatial import Voronoi

from buvc.config.scenario import CellSettings
from buvc.engines.exact import ExactEngine, clip_convex, convex_cell, round_polygon, triangulate
from buvc.world.density import (
    ArrayDensity,
    ConstantDensity,
    GaussianDensity,
    LinearDensity,
    MixtureComponent,
    MixtureDensity,
)
from buvc.world.environment import Circle, Environment, Polygon
from buvc.world.robots import Robots

BOX = Environment(Polygon.rectangle(0, 0, 5, 5))
UNIT = ConstantDensity()
# Neighbouring cells share edges equal only to the last bits, on which GEOS's floating
# overlay can fail (issue 16): the tests' overlays snap-round, as the engine's do.
SNAP = ExactEngine(BOX, UNIT).grid_size
FEW = settings(max_examples=40, deadline=None)


@st.composite
def teams(draw, n_min=2, n_max=6, max_radius=0.3):
    """Non-overlapping robots in the 5 x 5 box."""
    n = draw(st.integers(n_min, n_max))
    coord = st.floats(0.2, 4.8)
    pos = np.array([[draw(coord), draw(coord)] for _ in range(n)])
    radii = np.array([draw(st.floats(0.0, max_radius)) for _ in range(n)])
    lams = np.array([draw(st.floats(0.0, 1.0)) for _ in range(n)])
    d = np.hypot(*(pos[:, None] - pos[None]).transpose(2, 0, 1))
    gap = d - radii[:, None] - radii[None]
    np.fill_diagonal(gap, np.inf)
    assume(gap.min() > 1e-3)
    return Robots(pos, radii, lams)


def scipy_cells(points: np.ndarray, box) -> list:
    """Voronoi cells from scipy, made finite by far points and clipped to the box."""
    far = np.array([[-1e3, -1e3], [1e3, -1e3], [1e3, 1e3], [-1e3, 1e3]])
    vor = Voronoi(np.concatenate([points, far]))
    clip = shapely.box(*box)
    cells = []
    for i in range(len(points)):
        region = vor.regions[vor.point_region[i]]
        assert -1 not in region and region
        cells.append(shapely.MultiPoint(vor.vertices[region]).convex_hull.intersection(clip))
    return cells


# --------------------------------------------------------------------------- cells


@FEW
@given(teams(n_max=8))
def test_voronoi_kind_matches_scipy(team):
    part = ExactEngine(BOX, UNIT).partition(team, CellSettings("voronoi"))
    ref = scipy_cells(team.positions, BOX.bounds)
    for i, cell in enumerate(ref):
        assert part.areas[i] == pytest.approx(cell.area, abs=1e-9)
        assert shapely.symmetric_difference(part.geometries[i], cell).area < 1e-9
        poly = shapely.Polygon(part.polygons[i])
        assert shapely.symmetric_difference(poly, cell).area < 1e-9
        assert shapely.Polygon(part.polygons[i]).exterior.is_ccw
    # Neighbours: every robot sharing a (non-tiny) edge, and only robots touching.
    for i in range(team.n):
        for j in range(team.n):
            if i != j:
                shared = shapely.intersection(ref[i], ref[j], grid_size=SNAP).length
                if shared > 1e-6:
                    assert j in part.neighbors[i]
                if j in part.neighbors[i]:
                    assert ref[i].distance(ref[j]) < 1e-9
        assert list(part.neighbors[i]) == sorted(set(part.neighbors[i]))


@FEW
@given(teams(), st.sampled_from(["buffered", "buvc"]))
def test_cells_are_disjoint_and_neighbours_keep_their_distance(team, kind):
    part = ExactEngine(BOX, UNIT).partition(team, CellSettings(kind))
    r = CellSettings(kind).effective_radii(team)
    for i in range(team.n):
        assert shapely.Point(team.positions[i]).distance(part.geometries[i]) < 1e-9
        for j in range(i + 1, team.n):
            gi, gj = part.geometries[i], part.geometries[j]
            assert shapely.intersection(gi, gj, grid_size=SNAP).area < 1e-12
            assert shapely.distance(gi, gj) >= r[i] + r[j] - 1e-9


@FEW
@given(teams(), st.floats(1.0, 4.0))
def test_limited_range_keeps_every_pair_apart(team, rc):
    cells = CellSettings("buvc", communication_range=rc)
    part = ExactEngine(BOX, UNIT).partition(team, cells)
    rho = cells.ranges(team)
    for i in range(team.n):
        xy = shapely.get_coordinates(part.geometries[i])
        assert np.all(np.hypot(*(xy - team.positions[i]).T) <= rho[i] * (1 + 1e-4))
        for j in range(i + 1, team.n):
            d = shapely.distance(part.geometries[i], part.geometries[j])
            # Range disks are area-preserving polygons, a hair outside the true disk.
            assert d >= team.radii[i] + team.radii[j] - 1e-4


@FEW
@given(teams(), st.data())
def test_raising_own_uncertainty_never_shrinks_the_cell(team, data):
    i = data.draw(st.integers(0, team.n - 1))
    lam = np.array(team.uncertainties)
    lam[i] = data.draw(st.floats(lam[i], 1.0))
    eng = ExactEngine(BOX, UNIT)
    before = eng.cell(team, i, CellSettings("buvc")).geometries[0]
    after = eng.cell(Robots(team.positions, team.radii, lam), i, CellSettings("buvc")).geometries[0]
    assert shapely.difference(before, after, grid_size=SNAP).area < 1e-12
    assert after.area >= before.area - 1e-12


@FEW
@given(
    st.floats(0.3, 2.2),
    st.floats(0.3, 4.7),
    st.floats(0.0, 0.3),
    st.floats(0, 1),
    st.floats(0, 1),
    st.floats(0.5, 4.5),
    st.floats(0, 1),
)
def test_swapping_uncertainties_of_a_mirror_pair_mirrors_the_cells(x, y, r, la, lb, y2, lc):
    assume(2.5 - x > r + 1e-3)
    pos = [[x, y], [5 - x, y], [2.5, y2]]
    assume(np.hypot(2.5 - x, y - y2) > r + 0.1 + 1e-3)
    radii = [r, r, 0.1]
    eng = ExactEngine(BOX, UNIT)
    cells = CellSettings("buvc")
    one = eng.partition(Robots(pos, radii, [la, lb, lc]), cells).geometries
    two = eng.partition(Robots(pos, radii, [lb, la, lc]), cells).geometries

    def mirror(g):
        return shapely.transform(g, lambda c: np.column_stack([5.0 - c[:, 0], c[:, 1]]))

    for a, b in ((0, 1), (1, 0), (2, 2)):
        assert shapely.symmetric_difference(mirror(one[a]), two[b]).area < 1e-9


@FEW
@given(teams(n_min=2, n_max=2), st.sampled_from(["buffered", "buvc"]))
def test_two_cells_plus_buffer_strip_fill_the_box(team, kind):
    cells = CellSettings(kind)
    part = ExactEngine(BOX, UNIT).partition(team, cells)
    p, q = team.positions
    d = np.hypot(*(q - p))
    n = (q - p) / d
    lam = cells.effective_uncertainties(team)
    r = cells.effective_radii(team)
    t01 = (1 + (lam[0] - lam[1]) / 2) * (d - r[0] - r[1]) / 2
    m = np.array([-n[1], n[0]]) * 100.0
    a, b = p + t01 * n, p + (t01 + r[0] + r[1]) * n
    strip = shapely.Polygon([a - m, a + m, b + m, b - m]).intersection(shapely.box(0, 0, 5, 5))
    assert part.areas.sum() + strip.area == pytest.approx(25.0, abs=1e-9)


def world_with_everything() -> Environment:
    region = Polygon(
        np.array([[0, 0], [6, 0], [6, 2], [4, 2], [4, 5], [0, 5]], float),
        (np.array([[0.5, 3.5], [1.0, 3.5], [1.0, 4.2], [0.5, 4.2]]),),
    )
    return Environment(region, (Circle((2.0, 3.0), 0.6), Polygon.rectangle(4.5, 0.5, 5.2, 1.2)))


@FEW
@given(teams(n_max=7, max_radius=0.0))
def test_voronoi_cells_tile_the_free_space(team):
    env = world_with_everything()
    part = ExactEngine(env, UNIT).partition(team, CellSettings("voronoi"))
    assert part.areas.sum() == pytest.approx(env.free_area, rel=1e-12)
    assert shapely.union_all(part.geometries, grid_size=SNAP).area == pytest.approx(
        env.free_area, rel=1e-12
    )


def test_cells_meeting_at_a_point_are_not_neighbours():
    team = Robots.make([[1.25, 1.25], [3.75, 1.25], [1.25, 3.75], [3.75, 3.75]], radius=0.1)
    for kind in ("voronoi", "buffered"):
        part = ExactEngine(BOX, UNIT).partition(team, CellSettings(kind))
        assert part.neighbors == ((1, 2), (0, 3), (0, 3), (1, 2))
    # Out of communication range, a robot is no neighbour whatever the geometry.
    part = ExactEngine(BOX, UNIT).partition(team, CellSettings("voronoi", communication_range=2))
    assert part.neighbors == ((), (), (), ())
    np.testing.assert_allclose(part.areas, np.pi * 0.9**2, rtol=1e-12)  # r_c / 2 - r_i
    assert part.engine == "exact" and len(part.polygons) == 4


def test_with_a_range_only_edges_reaching_into_the_disc_make_neighbours():
    team = Robots.make([[1.0, 2.5], [2.9, 2.5], [4.0, 2.5]])
    cells = CellSettings("voronoi", communication_range=2.0, cell_range=0.9)
    part = ExactEngine(BOX, UNIT).partition(team, cells)
    # 0 and 1 are in range, but their bisector is 0.95 from both: beyond the 0.9 disc.
    assert part.neighbors == ((), (2,), (1,))
    wide = ExactEngine(BOX, UNIT).partition(team, CellSettings("voronoi", 2.0, cell_range=1.0))
    assert wide.neighbors == ((1,), (0, 2), (1,))


def test_engine_is_a_frozen_value():
    eng = ExactEngine(BOX, UNIT)
    with pytest.raises(AttributeError):
        eng.density = GaussianDensity()
    cell = eng.cell(Robots.make([[1.0, 1.0]]), 0, CellSettings())
    assert cell.areas[0] == pytest.approx(25.0) and cell.neighbors == ((),)


def test_coincident_or_overlapping_robots_do_not_crash():
    team = Robots([[1, 1], [1, 1], [1.1, 1.0]], [0.2, 0.2, 0.2], [0.0, 0.5, 1.0])
    part = ExactEngine(BOX, GaussianDensity(center=(3.5, 3.5))).partition(team, CellSettings())
    assert np.all(np.isfinite(part.centroids)) and np.all(part.areas >= 0)
    empty = [i for i in range(3) if part.masses[i] == 0]
    for i in empty:
        np.testing.assert_array_equal(part.centroids[i], team.positions[i])


def test_clip_convex_tracks_edge_labels():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    v, lab = clip_convex(square, np.array([10, 11, 12, 13]), [1.0, 1.0], 1.0, 7)
    assert shapely.Polygon(v).area == pytest.approx(0.5)
    assert sorted(lab) == [7, 10, 13]
    v, lab = convex_cell(
        (0, 0, 1, 1), np.zeros(2), np.array([[1.0, 0.0]]), np.array([2.0]), np.array([5])
    )
    assert 5 not in lab and len(v) == 4


def test_round_polygon_has_the_disc_area():
    for segs in (4, 16, 128):
        assert round_polygon((1, 2), 0.7, segs).area == pytest.approx(pi * 0.49, rel=1e-13)
    assert triangulate(round_polygon((0, 0), 0.0, 8)).shape == (0, 3, 2)


# --------------------------------------------------------------------------- integrals


def rect_moments(rect, grad, off, p):
    """Mass, first moments and cost of off + grad . q over a rectangle, closed form."""
    x0, y0, x1, y1 = rect

    def m(a, b):
        return (x1 ** (a + 1) - x0 ** (a + 1)) / (a + 1) * (y1 ** (b + 1) - y0 ** (b + 1)) / (b + 1)

    def rho_times(a, b):
        return off * m(a, b) + grad[0] * m(a + 1, b) + grad[1] * m(a, b + 1)

    mass = rho_times(0, 0)
    cx, cy = rho_times(1, 0) / mass, rho_times(0, 1) / mass
    px, py = p
    cost = (
        rho_times(2, 0)
        - 2 * px * rho_times(1, 0)
        + px**2 * mass
        + rho_times(0, 2)
        - 2 * py * rho_times(0, 1)
        + py**2 * mass
    )
    return (x1 - x0) * (y1 - y0), mass, (cx, cy), cost


@pytest.mark.parametrize("density", [ConstantDensity(2.5), LinearDensity((0.3, -0.2), 1.5)])
def test_polynomial_density_integrals_match_closed_forms(density):
    env = Environment(Polygon.rectangle(0, 0, 4, 3))
    team = Robots.make([[1.0, 1.2], [3.0, 1.2]])
    part = ExactEngine(env, density).partition(team, CellSettings("voronoi"))
    grad = getattr(density, "gradient", (0.0, 0.0))
    off = getattr(density, "offset", getattr(density, "value", 0.0))
    for i, rect in enumerate([(0, 0, 2, 3), (2, 0, 4, 3)]):
        area, mass, c, cost = rect_moments(rect, grad, off, team.positions[i])
        assert part.areas[i] == pytest.approx(area, rel=1e-13)
        assert part.masses[i] == pytest.approx(mass, rel=1e-13)
        np.testing.assert_allclose(part.centroids[i], c, rtol=1e-13)
        assert part.costs[i] == pytest.approx(cost, rel=1e-13)


def test_clipped_linear_density_is_integrated_exactly():
    rho = LinearDensity((1.0, 1.0), -5.0)  # max(0, x + y - 5): a wedge over one triangle
    part = ExactEngine(BOX, rho).partition(Robots.make([[1.0, 1.0]]), CellSettings("voronoi"))
    assert part.masses[0] == pytest.approx(125 / 6, rel=1e-13)
    np.testing.assert_allclose(part.centroids[0], [3.75, 3.75], rtol=1e-13)
    nothing = ExactEngine(BOX, LinearDensity((0.0, 0.0), -1.0))
    part = nothing.partition(Robots.make([[1.0, 1.0]]), CellSettings("voronoi"))
    assert part.masses[0] == 0.0 and part.areas[0] == 25.0
    np.testing.assert_array_equal(part.centroids[0], [1.0, 1.0])


def test_array_density_of_a_linear_function_is_that_function():
    bounds = (0.0, 0.0, 7.0, 5.0)  # 7 x 5 pixels of side 1, centres at k + 0.5
    xs, ys = np.meshgrid(np.arange(7) + 0.5, np.arange(5) + 0.5)
    arr = ArrayDensity(1.0 + 0.2 * xs + 0.1 * ys, bounds)
    env = Environment(Polygon.rectangle(0.5, 0.5, 6.5, 4.5))
    team = Robots.make([[2.0, 2.0], [5.0, 3.0]])
    got = ExactEngine(env, arr).partition(team, CellSettings("voronoi"))
    ref = ExactEngine(env, LinearDensity((0.2, 0.1), 1.0)).partition(team, CellSettings("voronoi"))
    np.testing.assert_allclose(got.masses, ref.masses, rtol=1e-12)
    np.testing.assert_allclose(got.centroids, ref.centroids, rtol=1e-12)
    np.testing.assert_allclose(got.costs, ref.costs, rtol=1e-12)


def test_array_density_mass_matches_the_pixel_formula():
    rng = np.random.default_rng(3)
    v = rng.uniform(0.0, 2.0, (4, 6))
    arr = ArrayDensity(v, (0.0, 0.0, 6.0, 4.0))
    # Bilinear pieces between centres average their corners; clamped strips their ends.
    inner = (v[:-1, :-1] + v[1:, :-1] + v[:-1, 1:] + v[1:, 1:]).sum() / 4
    strips = 0.5 * ((v[0, :-1] + v[0, 1:]).sum() + (v[-1, :-1] + v[-1, 1:]).sum()) / 2
    strips += 0.5 * ((v[:-1, 0] + v[1:, 0]).sum() + (v[:-1, -1] + v[1:, -1]).sum()) / 2
    corners = 0.25 * (v[0, 0] + v[0, -1] + v[-1, 0] + v[-1, -1])
    env = Environment(Polygon.rectangle(0, 0, 6, 4))
    part = ExactEngine(env, arr).partition(Robots.make([[1.0, 1.0]]), CellSettings("voronoi"))
    assert part.masses[0] == pytest.approx(inner + strips + corners, rel=1e-12)


def erf_moments(k: float, c: float, lo: float, hi: float, p: float):
    """Integrals of exp(-k (x - c)^2) times 1, (x - c) and (x - p)^2 over [lo, hi]."""
    i0 = sqrt(pi / k) / 2 * (erf(sqrt(k) * (hi - c)) - erf(sqrt(k) * (lo - c)))
    i1 = (exp(-k * (lo - c) ** 2) - exp(-k * (hi - c) ** 2)) / (2 * k)
    u2 = ((lo - c) * exp(-k * (lo - c) ** 2) - (hi - c) * exp(-k * (hi - c) ** 2)) / (2 * k)
    i2 = u2 + i0 / (2 * k)
    s = c - p
    return i0, i1, i2 + 2 * s * i1 + s * s * i0


@pytest.mark.parametrize(
    "rho",
    [GaussianDensity(center=(3.5, 3.5)), GaussianDensity(center=(1.0, 4.0), a=4.0, b=0.5, delta=2)],
)
def test_gaussian_integrals_over_the_square_match_erf(rho):
    p = np.array([2.0, 1.5])
    part = ExactEngine(BOX, rho).partition(Robots.make([p]), CellSettings("voronoi"))
    kx, ky = rho.delta * rho.a / 2, rho.delta * rho.b / 2
    x0, x1, xc = erf_moments(kx, rho.center[0], 0, 5, p[0])
    y0, y1, yc = erf_moments(ky, rho.center[1], 0, 5, p[1])
    mass = x0 * y0
    assert abs(part.masses[0] / mass - 1) < 1e-10
    centroid = np.array([rho.center[0] + x1 / x0, rho.center[1] + y1 / y0])
    np.testing.assert_allclose(part.centroids[0], centroid, rtol=1e-10)
    assert abs(part.costs[0] / (xc * y0 + yc * x0) - 1) < 1e-10


def test_adaptive_engine_agrees_with_a_much_tighter_one():
    rng = np.random.default_rng(0)
    team = Robots.make(rng.uniform(0.3, 4.7, (9, 2)), radius=0.1, uncertainty=0.5)
    env = Environment(Polygon.rectangle(0, 0, 5, 5), (Circle((2.5, 3.0), 0.6),))
    rho = MixtureDensity((MixtureComponent((1, 1), 0.3, 2.0), MixtureComponent((4, 3), 0.5)))
    a = ExactEngine(env, rho).partition(team, CellSettings())
    b = ExactEngine(env, rho, rtol=1e-12).partition(team, CellSettings())
    np.testing.assert_allclose(a.masses, b.masses, rtol=1e-9)
    np.testing.assert_allclose(a.costs, b.costs, rtol=1e-9)


# --------------------------------------------------------------------------- visibility


def test_point_robot_loses_the_shadow_of_a_thin_wall():
    env = Environment(Polygon.rectangle(0, 0, 10, 10), (Polygon.rectangle(4, 5, 6, 5.01),))
    vis = CellSettings("voronoi", visibility=True)
    area = ExactEngine(env, UNIT).partition(Robots.make([[5.0, 2.0]]), vis).areas[0]
    # The cone from (5, 2) through (4, 5) and (6, 5) up to y = 10: width 2 (y - 2) / 3.
    assert area == pytest.approx(100 - 55 / 3, abs=1e-9)
    blind = ExactEngine(env, UNIT).partition(Robots.make([[5.0, 2.0]]), CellSettings("voronoi"))
    assert blind.areas[0] == pytest.approx(100 - 0.02, abs=1e-9)


def test_robot_behind_a_circle_loses_the_tangent_cone():
    env = Environment(Polygon.rectangle(0, 0, 10, 10), (Circle((5.0, 5.0), 1.0),))
    vis = CellSettings("voronoi", visibility=True)
    area = ExactEngine(env, UNIT).partition(Robots.make([[5.0, 1.0]]), vis).areas[0]
    alpha = asin(1 / 4)
    cone = 81 * tan(alpha)  # apex (5, 1) to the top edge y = 10
    front = sqrt(15) - (pi - 2 * alpha) / 2  # kite p-T1-c-T2 minus the disc's sector
    assert area == pytest.approx(100 - (cone - front), rel=1e-7)


def test_l_shaped_region_cuts_the_cell_behind_the_reflex_corner():
    env = Environment(Polygon(np.array([[0, 0], [4, 0], [4, 2], [2, 2], [2, 4], [0, 4]], float)))
    team = Robots.make([[3.0, 1.0]])
    seen = ExactEngine(env, UNIT).partition(team, CellSettings("voronoi", visibility=True))
    # The lower arm (8) and the part of the upper arm with x + y <= 4 (2).
    assert seen.areas[0] == pytest.approx(10.0, abs=1e-12)
    assert seen.geometries[0].covers(shapely.Point(0.5, 3.0))
    assert not seen.geometries[0].intersects(shapely.Point(1.5, 3.0))
    blind = ExactEngine(env, UNIT).partition(team, CellSettings("voronoi"))
    assert blind.areas[0] == pytest.approx(12.0, abs=1e-12)


@FEW
@given(teams(n_max=5, max_radius=0.0))
def test_every_visible_point_sees_its_robot(team):
    env = world_with_everything()
    assume(all(env.contains(p[:1], p[1:])[0] for p in team.positions))
    eng = ExactEngine(env, UNIT)
    part = eng.partition(team, CellSettings("voronoi", visibility=True))
    blind = eng.partition(team, CellSettings("voronoi"))
    grown, shrunk = eng.free_geometry.buffer(1e-9), eng.free_geometry.buffer(-1e-9)
    pts = np.random.default_rng(0).uniform(0, 6, (1000, 2))
    for i, g in enumerate(part.geometries):
        seen = shapely.contains_xy(g, pts[:, 0], pts[:, 1])
        hidden = shapely.contains_xy(blind.geometries[i], pts[:, 0], pts[:, 1]) & ~seen
        segs = shapely.linestrings([[team.positions[i], q] for q in pts])
        assert np.all(shapely.covered_by(segs[seen], grown))
        assert not np.any(shapely.covered_by(segs[hidden], shrunk))


def test_robot_inside_an_obstacle_sees_nothing():
    env = Environment(Polygon.rectangle(0, 0, 5, 5), (Circle((2.0, 2.0), 0.5),))
    part = ExactEngine(env, UNIT).partition(
        Robots.make([[2.0, 2.1], [4.0, 4.0]]), CellSettings("voronoi", visibility=True)
    )
    assert part.areas[0] == 0.0 and part.areas[1] > 0.0


def test_nearly_coincident_edges_issue_16():
    # The shared edge's end points differ in the last bit (x = 1.0000000000000002 and
    # 0.9999999999999998); GEOS 3.14's floating overlay then found an intersection of
    # area 8 and a union of area 17. The cells are cut by the project's own clipping.
    team = Robots([[2.0, 1.5], [2.5, 1.0]], [0.0, 0.0], [0.0, 0.0])
    for env in (BOX, Environment(BOX.region, (Circle((4.0, 4.0), 0.5),))):
        eng = ExactEngine(env, UNIT)
        part = eng.partition(team, CellSettings("buffered"))  # self-checked
        a, b = part.geometries
        assert shapely.intersection(a, b, grid_size=eng.grid_size).area < 1e-12
        union = shapely.union(a, b, grid_size=eng.grid_size).area
        assert union == pytest.approx(eng.free_geometry.area, abs=1e-9)
    np.testing.assert_allclose(
        ExactEngine(BOX, UNIT).partition(team, CellSettings("buffered")).areas,
        [17.0, 8.0],
        rtol=1e-12,
    )


def test_the_self_check_names_the_robots_whose_cells_overlap():
    from buvc.engines.partition_check import check_cells
    from buvc.errors import PartitionError

    left, right = shapely.box(0, 0, 3, 5), shapely.box(2, 0, 5, 5)
    with pytest.raises(PartitionError, match="robots 0 and 1 overlap") as err:
        check_cells([left, right], np.array([15.0, 15.0]), shapely.box(0, 0, 5, 5), 1e-9, SNAP)
    assert err.value.robots == (0, 1)
    with pytest.raises(PartitionError, match="outside the free space: \\[1\\]"):
        check_cells(
            [shapely.box(0, 0, 1, 1), shapely.box(5, 5, 6, 6)],
            np.array([1.0, 1.0]),
            shapely.box(0, 0, 5, 5),
            1e-9,
            SNAP,
        )


@pytest.mark.parametrize("kind", ["voronoi", "buffered", "buvc"])
def test_cell_touching_an_obstacle_along_a_line_issue_22(kind):
    # Two point robots at (0.8, 0.2) and (0.2, 0.2): one's cell met F along a line as
    # well as in its area, and GEOS raised "Overlay input is mixed-dimension" from the
    # visibility overlay. Both engines now give the same cells.
    from buvc.engines.grid import GridEngine

    env = world_with_everything()
    team = Robots.make([[0.8, 0.2], [0.2, 0.2]])
    cells = CellSettings(kind, visibility=True)
    exact = ExactEngine(env, UNIT).partition(team, cells)
    grid = GridEngine.build(env, UNIT, 0.01).partition(team, cells)
    assert all(g.geom_type in ("Polygon", "MultiPolygon") for g in exact.geometries)
    np.testing.assert_allclose(grid.areas, exact.areas, rtol=0.01)
    np.testing.assert_allclose(grid.centroids, exact.centroids, atol=0.02)
    blind = ExactEngine(env, UNIT).partition(team, CellSettings(kind))
    assert (exact.areas <= blind.areas + 1e-9).all() and exact.areas.sum() > 0.5 * env.free_area


@st.composite
def lattice_teams(draw):
    """Point robots on a 0.1 lattice: on the lines of the world's edges and corners,
    the degenerate cases of the visibility overlay (issue 22)."""
    n = draw(st.integers(2, 5))
    cells = st.tuples(st.integers(1, 59), st.integers(1, 49))
    pos = np.array(draw(st.lists(cells, min_size=n, max_size=n, unique=True)), float) / 10.0
    return Robots.make(pos)


@FEW
@given(lattice_teams(), st.sampled_from(["voronoi", "buffered", "buvc"]))
def test_exact_engine_never_raises_on_aligned_robots(team, kind):
    env = world_with_everything()
    assume(all(env.contains(p[:1], p[1:])[0] for p in team.positions))
    eng = ExactEngine(env, UNIT)
    seen = eng.partition(team, CellSettings(kind, visibility=True))
    blind = eng.partition(team, CellSettings(kind))
    assert all(g.geom_type in ("Polygon", "MultiPolygon") for g in seen.geometries)
    assert (seen.areas <= blind.areas + 1e-9).all()
    assert seen.areas.sum() <= env.free_area + 1e-9


def test_a_failed_self_check_falls_back_to_the_coarser_grid():
    from buvc.errors import PartitionError

    class FirstFails(ExactEngine):
        """The first (fine) grid's partition fails its check, as GEOS might."""

        def _checked(self, robots, cells, grid):
            if grid == self.grid_size:
                raise PartitionError("cells of robots 0 and 1 overlap", (0, 1))
            return super()._checked(robots, cells, grid)

    env = world_with_everything()
    team = Robots.make([[0.8, 0.2], [2.2, 1.2], [3.0, 4.0]])
    cells = CellSettings("buvc", visibility=True)
    fine = ExactEngine(env, UNIT)
    coarse = FirstFails(env, UNIT)
    assert coarse.fallback_grid_size > coarse.grid_size
    np.testing.assert_allclose(
        coarse.partition(team, cells).areas, fine.partition(team, cells).areas, atol=1e-7
    )
