"""Benchmark: the learning environment's step beside one ``buvc run`` iteration, and the
live view's cost when nobody watches.

Cases, each on paper-6 (nine robots, 1000 x 1000 grid, visibility, an obstacle) unless
``--resolution`` changes the grid:

* ``run``: one iteration of :func:`buvc.sim.run` (a whole run to convergence divided by
  its iterations + 1; the grid engine built once, outside the timing);
* ``env centroid``: one ``CoverageEnv.step`` along the same run (the centroid policy,
  :func:`buvc.envs.policies.centroid_policy`, which makes ``buvc run``'s trajectory);
* ``env random``: one step under uniform random actions (episodes restart on their
  end), ``--steps`` steps;
* ``run + live view``: ``run`` with a :class:`buvc.live.server.LiveView` open on a free
  loopback port and no client (what ``buvc run --foxglove`` costs unwatched).

Each figure is the median over ``--repeats`` of CPU time (``time.process_time``: the
measure to read on a shared machine) and wall time; ``uptime`` is printed before and
after. The issue's goals: an env step within 1.5x of a run iteration, and >= 1000 steps/s
for nine robots. Run: ``python benchmarks/envs.py [--repeats 3] [--resolution 0.05]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

import numpy as np

import buvc
import buvc.core.iteration
from buvc.engines.protocol import make_engine


def timed(fn) -> tuple[float, float, int]:
    """(cpu s, wall s, count) of ``fn()``, which returns its count of units."""
    c0, w0 = time.process_time(), time.perf_counter()
    n = fn()
    return time.process_time() - c0, time.perf_counter() - w0, n


def run_iterations(scenario, engine, observe=None) -> int:
    result = buvc.run(scenario, engine=engine, observe=observe)
    return result.iterations + 1


def env_steps(env, policy, limit: int | None = None) -> int:
    obs, _ = env.reset(seed=0)
    steps = 0
    while True:
        obs, _, term, trunc, _ = env.step(policy(obs))
        steps += 1
        if limit is not None and steps >= limit:
            return steps
        if term or trunc:
            if limit is None:
                return steps
            obs, _ = env.reset()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="paper-6")
    ap.add_argument("--resolution", type=float, help="override grid.resolution")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--steps", type=int, default=1000, help="random-policy steps")
    args = ap.parse_args()
    import gymnasium

    import buvc.envs  # noqa: F401 - registers buvc/Coverage-v0
    from buvc.envs.policies import centroid_policy
    from buvc.live.server import LiveView

    over = [] if args.resolution is None else [f"grid.resolution={args.resolution}"]
    sc = buvc.load(args.scenario, over)
    engine = make_engine(sc, "grid")
    env = gymnasium.make("buvc/Coverage-v0", scenario=args.scenario, overrides=over).unwrapped
    policy = centroid_policy(env.model)
    rng = np.random.default_rng(0)

    def random_policy(obs):
        return rng.uniform(-1, 1, (env.model.n, 2))

    print(f"uptime: {os.getloadavg()}")
    run_iterations(sc, engine)  # warm-up: lazy imports, first-touch memory
    env_steps(env, policy)
    cases = {
        "run": lambda: run_iterations(sc, engine),
        "env centroid": lambda: env_steps(env, policy),
        "env random": lambda: env_steps(env, random_policy, args.steps),
    }
    with LiveView(sc, port=0) as view:
        cases["run + live view"] = lambda: run_iterations(sc, engine, view.observe)
        rows = {}
        for name, fn in cases.items():
            samples = [timed(fn) for _ in range(args.repeats)]
            n = samples[0][2]
            cpu = statistics.median(s[0] / s[2] for s in samples)
            wall = statistics.median(s[1] / s[2] for s in samples)
            rows[name] = (cpu, wall, n)
        # The unwatched view's own work per iteration, apart from the run's noise.
        rec = buvc.core.iteration.Recorder(sc, engine)
        part = engine.partition(sc.robots, sc.cells)
        rec.record(sc.robots, np.zeros(sc.robots.n), part.centroids, part, 0)
        calls = 20_000
        c0 = time.process_time()
        for _ in range(calls):
            view.observe(rec, part)
        observe_us = (time.process_time() - c0) / calls * 1e6
    grid = sc.resolution
    print(f"{args.scenario}, grid resolution {grid}, {args.repeats} repeats (median)")
    print(f"{'case':<18}{'units':>7}{'CPU ms':>10}{'wall ms':>10}{'per s (CPU)':>13}")
    for name, (cpu, wall, n) in rows.items():
        print(f"{name:<18}{n:>7}{cpu * 1e3:>10.3f}{wall * 1e3:>10.3f}{1 / cpu:>13.0f}")
    base = rows["run"][0]
    for name in ("env centroid", "env random"):
        ratio = rows[name][0] / base
        verdict = "ok" if ratio <= 1.5 else "over"
        print(f"{name}: {ratio:.2f}x a run iteration (goal <= 1.5x: {verdict})")
    live = rows["run + live view"][0] / base - 1
    print(f"live view open, no client: {100 * live:+.1f} % per iteration (run to run noise)")
    share = observe_us / base / 1e4
    print(f"  its observe() call alone: {observe_us:.1f} us ({share:.2f} % of an iteration)")
    steps = 1 / rows["env random"][0]
    print(f"random steps/s (CPU): {steps:.0f} (aim >= 1000: {'ok' if steps >= 1000 else 'below'})")
    print(f"uptime: {os.getloadavg()}")


if __name__ == "__main__":
    main()
