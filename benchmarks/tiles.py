"""CPU per agent-step of ``buvc swarm --local`` at constant density (issue 23's measure).

N robots (default 16 and 64) on a 1 m grid in a square room a little larger than the
grid (side ``1.25 sqrt(N)`` m, so that they spread out and cross tiles), communication
range 2.5 m (each agent has about the same neighbours whatever N), single integrator,
BUVC cells, grid 0.05. Each size runs twice, for 60 and for 10 control steps
(``stop.max_iterations``; the tolerance is too small to stop earlier); the CPU of every
process of the run (world and agents: ``RUSAGE_CHILDREN``) of the 60-step run minus the
10-step run, divided by ``50 N``, is the CPU per agent-step without start-up and
shut-down. Prints one line per size and the machine's load (``os.getloadavg``) around
each run: the machine is shared, so compare CPU, not wall time.

Usage::

    python benchmarks/tiles.py [--sizes 16 64] [--steps 10 60] [--range 2.5]
                               [--before SRC [--after SRC]]

``--before SRC`` first measures the code in ``SRC`` (a copy of an earlier ``src/``, put
on the children's ``PYTHONPATH``), then this one: before and after in one run.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def scenario(n: int, steps: int, rc: float, grid: float = 0.05) -> dict:
    """``n`` robots on a 1 m grid in a room of side ``1.25 sqrt(n)`` m."""
    side = math.ceil(math.sqrt(n))
    room = 1.25 * side
    positions = [[(k % side) + 0.5, (k // side) + 0.5] for k in range(n)]
    return {
        "name": f"tiles-{n}",
        "domain": {"rectangle": [0, 0, room, room]},
        "robots": {"defaults": {"radius": 0.1, "uncertainty": 0.2}, "positions": positions},
        "cells": {"kind": "buvc", "communication_range": rc},
        "grid": {"resolution": grid},
        "controller": {"type": "single_integrator", "dt": 0.1, "max_speed": 1.0},
        "stop": {"tolerance": 1e-9, "max_iterations": steps},
    }


def run(n: int, steps: int, rc: float, timeout: float, src: str | None = None) -> dict:
    """One ``buvc swarm --local --json`` run: its summary, CPU and wall seconds."""
    import yaml

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "tiles.yaml"
        path.write_text(yaml.safe_dump(scenario(n, steps, rc)))
        cmd = [sys.executable, "-m", "buvc", "swarm", str(path), "--local", "--json"]
        cmd += ["--quiet", "--timeout", str(timeout)]
        load = os.getloadavg()[0]
        cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        start = time.perf_counter()
        env = dict(os.environ)
        if src is not None:
            env["PYTHONPATH"] = src
        done = subprocess.run(cmd, capture_output=True, text=True, env=env)
        wall = time.perf_counter() - start
        cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode not in (0, 1):  # 1: not converged, which is expected here
        raise RuntimeError(f"swarm of {n} failed ({done.returncode}): {done.stderr[-2000:]}")
    summary = json.loads(done.stdout.strip().splitlines()[-1])
    cpu = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
    return {"summary": summary, "cpu": cpu, "wall": wall, "load": load}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[16, 64])
    p.add_argument("--steps", type=int, nargs=2, default=[10, 60], metavar=("SHORT", "LONG"))
    p.add_argument("--range", type=float, default=2.5, dest="rc")
    p.add_argument("--timeout", type=float, default=1500.0)
    p.add_argument("--before", default=None, metavar="SRC", help="an earlier src/ first")
    p.add_argument("--after", default=None, metavar="SRC", help="this src/ (default: as run)")
    args = p.parse_args(argv)
    short, long = args.steps
    print(f"communication range {args.rc} m, 1 m grid, single integrator; CPU of a {long}-step")
    print(f"run minus a {short}-step run, all processes, per agent-step")
    runs = [("before", args.before), ("after", args.after)] if args.before else [("", None)]
    for label, src in runs:
        if label:
            print(f"{label}: {src or os.path.dirname(os.path.dirname(os.path.abspath(__file__)))}")
        measure(args, short, long, src)
    return 0


def measure(args, short: int, long: int, src: str | None) -> None:
    """One line per size, then the ratio of the largest to the smallest."""
    per: dict[int, float] = {}
    for n in args.sizes:
        a = run(n, short, args.rc, args.timeout, src)
        b = run(n, long, args.rc, args.timeout, src)
        steps = b["summary"]["iterations"] - a["summary"]["iterations"]
        per[n] = (b["cpu"] - a["cpu"]) / (steps * n)
        agents = b["summary"].get("agents") or {}
        print(
            f"n={n:>4}: {per[n] * 1e3:6.2f} ms per agent-step  "
            f"(CPU {a['cpu']:.1f} s / {b['cpu']:.1f} s for {a['summary']['iterations']} / "
            f"{b['summary']['iterations']} steps; wall {a['wall']:.0f} s / {b['wall']:.0f} s; "
            f"load {a['load']:.1f} / {b['load']:.1f}; stale {agents.get('stale')}, "
            f"far {agents.get('far')}, late {agents.get('late')}; "
            f"min gap {b['summary']['min_pair_gap']:.3f})",
            flush=True,
        )
    if len(per) >= 2:
        lo, hi = min(per), max(per)
        print(f"ratio {hi} / {lo} agents: {per[hi] / per[lo]:.2f}x", flush=True)


if __name__ == "__main__":
    sys.exit(main())
