"""Benchmark: one partition (cells + centroids + cost) per engine, and the peer.

Prints, for n robots on an N x N grid, the median milliseconds per partition of
the grid engine and the exact engine, the ratio to one numpy pass over the
grid (``np.hypot(X - a, Y - b)``, measured in the same run), and, when the
``bench`` extra is installed, KumarRobotics CoverageControl
(``coverage-control`` on PyPI) on the same robots, region and density (its
default world: a 1024 x 1024 map at resolution 1 with a few Gaussians of sigma
40-50; we use the peer's own normalised map as our array density).

One-time set-up (grids, prefix sums) is excluded from the per-partition time,
for us as for the peer. Run: ``python benchmarks/partition.py [--quick]``.
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from buvc.config.scenario import CellSettings  # noqa: E402
from buvc.engines.exact import ExactEngine  # noqa: E402
from buvc.engines.grid import GridEngine  # noqa: E402
from buvc.world.density import ArrayDensity, MixtureComponent, MixtureDensity  # noqa: E402
from buvc.world.environment import Environment, Polygon  # noqa: E402
from buvc.world.robots import Robots  # noqa: E402


def median_ms(fn, repeats: int) -> float:
    fn()  # warm-up
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1e3 * float(np.median(times))


def numpy_pass_ms(size: int, repeats: int = 7) -> float:
    """One numpy pass over the grid: ``np.hypot(X - a, Y - b)``."""
    xs = np.arange(size) + 0.5
    X, Y = np.meshgrid(xs, xs)
    return median_ms(lambda: np.hypot(X - 3.0, Y - 4.0), repeats)


def gaussians(seed: int = 0, k: int = 4, size: float = 1024.0):
    rng = np.random.default_rng(seed)
    means = rng.uniform(0.0, size, (k, 2))
    sigmas = rng.uniform(40.0, 50.0, k) * size / 1024.0
    peaks = rng.uniform(6.0, 10.0, k)
    return [(tuple(m), float(s), float(p)) for m, s, p in zip(means, sigmas, peaks, strict=True)]


def team(n: int, size: float, seed: int = 1) -> Robots:
    rng = np.random.default_rng(seed)
    return Robots.make(rng.uniform(0.0, size, (n, 2)), radius=0.0, uncertainty=0.0)


def bench_ours(size: int, n: int, exact: bool, repeats: int, peer_map=None) -> dict:
    env = Environment(Polygon.rectangle(0, 0, size, size))
    if peer_map is not None:
        density = ArrayDensity(peer_map, (0, 0, size, size))
    else:
        density = MixtureDensity(
            tuple(MixtureComponent(m, s, p) for m, s, p in gaussians(size=size))
        )
    t = time.perf_counter()
    grid = GridEngine.build(env, density, 1.0)
    setup = time.perf_counter() - t
    robots = team(n, size)
    out = {"setup_s": setup}
    for kind in ("voronoi", "buvc"):
        cells = CellSettings(kind=kind)
        if kind == "buvc":
            rng = np.random.default_rng(2)
            robots = Robots(robots.positions, 0.0, rng.uniform(0, 1, n))
        out[f"grid_{kind}_ms"] = median_ms(lambda c=cells, r=robots: grid.partition(r, c), repeats)
    if exact:
        eng = ExactEngine(env, density)
        out["exact_ms"] = median_ms(
            lambda: eng.partition(robots, CellSettings()), max(1, repeats // 5)
        )
    out["grid_cost"] = grid.partition(team(n, size), CellSettings(kind="voronoi")).cost
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats, no exact engine at n=1000")
    ap.add_argument("--repeats", type=int, default=9)
    args = ap.parse_args(argv)
    repeats = 3 if args.quick else args.repeats
    try:
        import peer_coverage_control as peer

        has_peer = peer.available()
    except Exception:  # noqa: BLE001 - the peer is optional
        has_peer = False
    cases = [(1024, 9), (1024, 32), (1024, 100), (1024, 300), (1000, 1000), (2000, 1000)]
    print(
        f"{'grid':>10} {'n':>5} {'numpy pass':>11} {'grid vor':>9} {'grid buvc':>10} "
        f"{'x pass':>7} {'exact':>9} {'peer':>9} {'peer/ours':>10}"
    )
    for size, n in cases:
        peer_ms = None
        peer_map = None
        if has_peer and size == 1024:
            g = gaussians()
            peer_map = peer.peer_density_map(g)
            pos = team(n, 1024.0).positions
            peer_ms = peer.time_peer(pos, g, repeats=max(3, repeats // 2))["ms_per_step"]
        exact = not (args.quick and n >= 1000) and n <= 1000
        ours = bench_ours(size, n, exact, repeats, peer_map)
        base = numpy_pass_ms(size)
        g_ms = ours["grid_voronoi_ms"]
        print(
            f"{size}x{size:<5} {n:>5} {base:>9.2f}ms {g_ms:>7.2f}ms {ours['grid_buvc_ms']:>8.2f}ms "
            f"{g_ms / base:>7.2f} "
            + (f"{ours['exact_ms']:>7.0f}ms " if "exact_ms" in ours else f"{'-':>9} ")
            + (f"{peer_ms:>7.2f}ms {peer_ms / g_ms:>9.1f}x" if peer_ms else f"{'-':>9} {'-':>10}"),
            flush=True,
        )
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"peak memory (max RSS of this process, all cases): {rss:.0f} MB")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
