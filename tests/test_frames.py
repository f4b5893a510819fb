"""Geometry is exact in any frame: a far-offset copy of every built-in behaves the same.

Real-world coordinates (UTM: eastings ~5e5 m, northings ~4e6 m) once made
``geometry.polygon_edges`` drop a vertex (a tolerance relative to the
coordinates), so walls vanished. The library keeps the user's frame (no
hidden shift to a local origin): every computation must be translation
invariant in float64. Each built-in is translated by ``SHIFT`` and must give
the same cells, the same safety margins and the same short run, up to the
translation.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from buvc.config import load as config
from buvc.engines.protocol import compute_partition
from buvc.sim import run
from buvc.world.density import ArrayDensity, GaussianDensity, LinearDensity, MixtureDensity
from buvc.world.environment import Circle, Environment, Polygon
from buvc.world.geometry import polygon_edges

SHIFT = np.array([5e5, 4e6])


def shifted(shape, s):
    if isinstance(shape, Circle):
        return Circle((shape.center[0] + s[0], shape.center[1] + s[1]), shape.radius)
    return Polygon(shape.exterior + s, tuple(h + s for h in shape.holes))


def shifted_density(rho, s):
    if isinstance(rho, GaussianDensity):
        return dataclasses.replace(rho, center=tuple(np.add(rho.center, s)))
    if isinstance(rho, MixtureDensity):
        return MixtureDensity(
            tuple(dataclasses.replace(c, center=tuple(np.add(c.center, s))) for c in rho.components)
        )
    if isinstance(rho, LinearDensity):
        return LinearDensity(rho.gradient, rho.offset - float(np.dot(rho.gradient, s)))
    if isinstance(rho, ArrayDensity):
        b = rho.bounds
        return ArrayDensity(rho.values, (b[0] + s[0], b[1] + s[1], b[2] + s[0], b[3] + s[1]))
    return rho


def translate(sc, s):
    env = sc.environment
    return sc.replace(
        environment=Environment(
            shifted(env.region, s), tuple(shifted(o, s) for o in env.obstacles)
        ),
        robots=sc.robots.with_positions(sc.robots.positions + s),
        density=shifted_density(sc.density, s),
    )


def test_polygon_edges_keep_every_vertex_at_utm_coordinates():
    ring = np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 10.0], [0.0, 0.1]]) + SHIFT
    a, b = polygon_edges(ring)
    assert len(a) == 4 and np.array_equal(b[-1], ring[0])


@pytest.mark.parametrize("name", config.builtin_names())
def test_far_offset_copy_gives_the_same_cells_safety_and_run(name):
    base = config.load(name, ["stop.max_iterations=4"])
    h = base.environment.size / 61.37  # no grid point exactly on a cell edge (ties)
    base = base.replace(resolution=h)
    far = translate(base, SHIFT)
    assert len(far.environment.segments[0]) == len(base.environment.segments[0])
    p0, p1 = compute_partition(base), compute_partition(far)
    np.testing.assert_allclose(p1.areas, p0.areas, rtol=1e-6, atol=1e-9 * h)
    np.testing.assert_allclose(p1.masses, p0.masses, rtol=1e-6, atol=1e-12)
    np.testing.assert_allclose(p1.centroids - SHIFT, p0.centroids, atol=1e-6 * h)
    np.testing.assert_allclose(
        far.environment.clearance(far.robots.positions),
        base.environment.clearance(base.robots.positions),
        atol=1e-8,
    )
    r0, r1 = run(base), run(far)
    assert r1.iterations == r0.iterations
    np.testing.assert_allclose(r1.positions - SHIFT, r0.positions, atol=1e-6 * h)
    np.testing.assert_allclose(r1.clearances, r0.clearances, atol=1e-6 * h)
    np.testing.assert_allclose(r1.pair_gaps, r0.pair_gaps, atol=1e-6 * h)
    assert r1.clearances.min() >= 0 and r1.pair_gaps.min() >= 0
    np.testing.assert_allclose(r1.costs, r0.costs, rtol=1e-6)
