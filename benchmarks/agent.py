"""One agent's compute per control step (its own cell) vs a whole centralized partition,
and the DDS message latency between two processes.

For n = 9, 100, 1000 robots at random non-overlapping positions in a square of side
``sqrt(n)`` (so a cell is about 1 x 1 whatever n), on a 1000 x 1000 grid, BUVC cells with
communication range 3 (an agent knows the ~25 robots within 3): the time of

- ``GridEngine.cell`` for one robot with the neighbours it knows (what an agent computes),
- the whole :func:`buvc.runtime.agent.agent_step` (cell, target, safe step, messages),
- ``GridEngine.partition`` of the whole team (what a centralized controller computes);

then the one-way DDS latency (``ping_pong`` of ``benchmarks/dds_latency.py``) between this
process and an echo process over loopback.

Usage::

    python benchmarks/agent.py [--sizes 9 100 1000] [--grid 1000] [--repeat 5] [--pings 500]
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np
from scipy.spatial import cKDTree

import buvc
from buvc.comms.messages import Pose
from buvc.runtime.agent import AgentState, agent_step, announce

RADIUS = 0.05
RANGE = 3.0


def random_team(n: int, side: float, seed: int = 0) -> np.ndarray:
    """``n`` points at least ``4 RADIUS`` apart and ``RADIUS`` from the edge (rejection)."""
    rng = np.random.default_rng(seed)
    pts = np.empty((0, 2))
    while len(pts) < n:
        cand = rng.uniform(RADIUS, side - RADIUS, (4 * n, 2))
        for c in cand:
            if len(pts) == n:
                break
            if not len(pts) or cKDTree(pts).query(c)[0] >= 4 * RADIUS:
                pts = np.vstack([pts, c])
    return pts


def scenario(n: int, grid: int) -> buvc.Scenario:
    side = float(np.sqrt(n))
    pts = random_team(n, side)
    return buvc.load(
        {
            "name": f"bench-{n}",
            "domain": {"rectangle": [0, 0, side, side]},
            "robots": {
                "defaults": {"radius": RADIUS, "uncertainty": 0.5},
                "positions": pts.tolist(),
            },
            "cells": {"kind": "buvc", "communication_range": RANGE},
            "grid": {"resolution": side / grid},
        }
    )


def best(fn, repeat: int) -> float:
    """Median wall time of ``fn()`` over ``repeat`` calls, in seconds."""
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times))


def compute_row(n: int, grid: int, repeat: int, agents: int = 20) -> dict:
    sc = scenario(n, grid)
    t = time.perf_counter()
    eng = buvc.make_engine(sc)
    setup = time.perf_counter() - t
    team = sc.robots
    tree = cKDTree(team.positions)
    rng = np.random.default_rng(1)
    picks = rng.choice(n, size=min(agents, n), replace=False)
    cell_t, step_t, known = [], [], []
    for i in picks:
        near = sorted(tree.query_ball_point(team.positions[i], RANGE))
        order = [i] + [j for j in near if j != i]
        local = team.subset(np.array(order))
        cell_t.append(best(lambda local=local: eng.cell(local, 0, sc.cells), repeat))
        state = AgentState.initial(sc, int(i))
        heard = [
            announce(AgentState.initial(sc, int(j)), Pose(int(j), tuple(team.positions[j])))
            for j in order[1:]
        ]
        pose = Pose(int(i), tuple(team.positions[i]))
        step_t.append(
            best(lambda s=state, p=pose, h=heard: agent_step(s, p, h, 0.0, sc, eng), repeat)
        )
        known.append(len(order) - 1)
    central = best(lambda: eng.partition(team, sc.cells), max(2, repeat // 2))
    return {
        "n": n,
        "grid": f"{eng.nx}x{eng.ny}",
        "setup": setup,
        "known": np.mean(known),
        "cell": np.median(cell_t),
        "step": np.median(step_t),
        "central": central,
    }


def dds_latency(pings: int) -> tuple[float, float, float, int] | None:
    """Median, p95 and p99 one-way latency (us) and losses, or ``None`` without DDS."""
    try:
        sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
        from dds_latency import measure
    except ImportError:
        return None
    try:
        rtts, lost, _ = measure(pings, warmup=50)
    except RuntimeError:
        return None
    med, p95, p99 = np.percentile(rtts / 2 * 1e6, [50, 95, 99])
    return float(med), float(p95), float(p99), lost


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[9, 100, 1000])
    parser.add_argument("--grid", type=int, default=1000, help="grid points per side")
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--pings", type=int, default=500)
    args = parser.parse_args(argv)
    print(
        f"grid {args.grid} x {args.grid}, cells ~1 x 1, communication range {RANGE}; "
        "median times in ms"
    )
    print(
        f"{'n':>6} {'grid':>10} {'set-up':>8} {'known':>6} {'own cell':>9} "
        f"{'agent step':>11} {'centralized':>12} {'ratio':>7}"
    )
    for n in args.sizes:
        r = compute_row(n, args.grid, args.repeat)
        print(
            f"{r['n']:>6} {r['grid']:>10} {r['setup'] * 1e3:>8.0f} {r['known']:>6.1f} "
            f"{r['cell'] * 1e3:>9.2f} {r['step'] * 1e3:>11.2f} {r['central'] * 1e3:>12.1f} "
            f"{r['central'] / r['step']:>6.0f}x",
            flush=True,
        )
    lat = dds_latency(args.pings)
    if lat is None:
        print("DDS latency: cyclonedds not available or echo not discovered")
    else:
        med, p95, p99, lost = lat
        print(
            f"DDS one-way latency (RTT/2, loopback, best effort, {args.pings} pings, "
            f"{lost} lost): median {med:.0f} us, p95 {p95:.0f} us, p99 {p99:.0f} us"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
