"""The grid engine and the exact (shapely) engine are independent; they must agree."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from buvc.config.scenario import CellSettings
from buvc.engines.exact import ExactEngine
from buvc.engines.grid import GridEngine
from buvc.world.density import GaussianDensity, LinearDensity, MixtureComponent, MixtureDensity
from helpers import WORLDS, random_team

H = 0.01
DENSITIES = {
    "gauss": GaussianDensity((3.5, 3.5)),
    "linear": LinearDensity((0.2, 0.1), 0.5),
    "mixture": MixtureDensity((MixtureComponent((1, 1), 0.8, 2.0), MixtureComponent((4, 3), 1.2))),
}
GRIDS = {
    (w, d): GridEngine.build(env, DENSITIES[d], H) for w, env in WORLDS.items() for d in DENSITIES
}


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**31),
    n=st.integers(2, 9),
    world=st.sampled_from(sorted(WORLDS)),
    density=st.sampled_from(sorted(DENSITIES)),
    kind=st.sampled_from(["voronoi", "buffered", "buvc"]),
    rc=st.sampled_from([None, 2.0]),
    visibility=st.booleans(),
)
def test_engines_agree(seed, n, world, density, kind, rc, visibility):
    grid = GRIDS[(world, density)]
    exact = ExactEngine(grid.environment, DENSITIES[density])
    team = random_team(seed, n, grid.environment)
    cells = CellSettings(kind=kind, communication_range=rc, visibility=visibility)
    g = grid.partition(team, cells)
    e = exact.partition(team, cells)
    assert [tuple(x) for x in g.neighbors] == [tuple(x) for x in e.neighbors]
    for i in range(n):
        # Relative 1 % for cells large against the grid; tiny slivers get a
        # boundary-layer allowance of one grid spacing times their perimeter.
        tol = max(0.01 * e.areas[i], 4 * H * np.sqrt(max(e.areas[i], H * H)) * 2)
        assert abs(g.areas[i] - e.areas[i]) <= tol, (i, g.areas[i], e.areas[i])
        if e.areas[i] > 0.05:
            assert np.hypot(*(g.centroids[i] - e.centroids[i])) <= 2 * H
    assert g.cost == pytest.approx(e.cost, rel=0.02)


@pytest.mark.parametrize("name", ["paper-1", "paper-3", "paper-5", "paper-6"])
def test_engines_agree_on_the_paper_scenarios(name):
    import buvc

    for vis in ("false", "true"):
        sc = buvc.load(name, ["grid.resolution=0.01", f"cells.visibility={vis}"])
        g = buvc.partition(sc, "grid")
        e = buvc.partition(sc, "exact")
        np.testing.assert_allclose(g.areas, e.areas, rtol=0.01)
        np.testing.assert_allclose(g.centroids, e.centroids, atol=2 * 0.01)
        assert g.cost == pytest.approx(e.cost, rel=0.01)
