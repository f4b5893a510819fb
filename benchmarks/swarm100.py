"""A swarm of N agent processes (default 100) plus a world over Cyclone DDS on loopback.

Writes a scenario with N robots on a squeezed grid in a square room (side
``sqrt(N) * spacing``),
single-integrator robots, BUVC cells (unlimited range), a coarse grid; runs
``buvc swarm SCENARIO --local --json`` and prints the summary's key figures, the wall
time and the machine's load (``uptime``) before and after.

Usage::

    python benchmarks/swarm100.py [--robots 100] [--spacing 1.0] [--grid 0.05] [--out DIR]
                                  [--range RC]

``--range RC`` gives the cells a communication range (default: unlimited), so that an
agent hears only the robots its tiles reach (``docs/runtime.md``, spatial tiles).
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


def scenario(n: int, spacing: float, grid: float, rc: float | None = None) -> dict:
    """N robots on a grid squeezed to 70 % toward a corner of the room (they spread out)."""
    side = math.ceil(math.sqrt(n))
    room = side * spacing
    positions = [
        [0.7 * ((k % side) + 0.5) * spacing, 0.7 * ((k // side) + 0.5) * spacing] for k in range(n)
    ]
    return {
        "name": f"swarm-{n}",
        "domain": {"rectangle": [0, 0, room, room]},
        "robots": {"defaults": {"radius": 0.1, "uncertainty": 0.2}, "positions": positions},
        "cells": {"kind": "buvc", **({} if rc is None else {"communication_range": rc})},
        "grid": {"resolution": grid},
        "controller": {"type": "single_integrator", "dt": 0.1, "max_speed": 1.0},
        # Every robot must come within tolerance of its target (the distributed
        # world's rule): one grid step, since centroids move by about that much.
        "stop": {"tolerance": grid, "max_iterations": 600},
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--robots", type=int, default=100)
    p.add_argument("--spacing", type=float, default=1.0)
    p.add_argument("--grid", type=float, default=0.05)
    p.add_argument("--timeout", type=float, default=1500.0)
    p.add_argument("--out", default=None)
    p.add_argument("--range", type=float, default=None, dest="rc")
    args = p.parse_args(argv)
    import yaml

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "swarm.yaml"
        path.write_text(yaml.safe_dump(scenario(args.robots, args.spacing, args.grid, args.rc)))
        load = os.getloadavg()
        start = time.perf_counter()
        cmd = [
            sys.executable,
            "-m",
            "buvc",
            "swarm",
            str(path),
            "--local",
            "--json",
            "--timeout",
            str(args.timeout),
        ]
        if args.out:
            cmd += ["--out", args.out]
        cpu0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        run = subprocess.run(cmd, capture_output=True, text=True)
        wall = time.perf_counter() - start
        # Every process of the run (world and agents) has been waited for by now.
        cpu1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (cpu1.ru_utime - cpu0.ru_utime) + (cpu1.ru_stime - cpu0.ru_stime)
    if run.returncode != 0:
        print(run.stderr[-3000:], file=sys.stderr)
        return run.returncode
    s = json.loads(run.stdout.strip().splitlines()[-1])
    per_step = cpu / max(s["iterations"] * args.robots, 1)  # start-up included
    print(
        json.dumps(
            {
                "robots": args.robots,
                "communication_range": args.rc,
                "cpu_per_agent_step_ms": round(per_step * 1e3, 2),
                "converged": s["converged"],
                "stalled": s["stalled"],
                "iterations": s["iterations"],
                "alive": len(s["alive"]),
                "min_pair_gap": s["min_pair_gap"],
                "rejected": s["rejected"],
                "agents_rejected": s["agents_rejected"],
                "guarded": s["guarded"],
                "agents": s.get("agents"),
                "events": s.get("events", [])[:20],
                "wall_seconds": round(wall, 1),
                "cpu_seconds": round(cpu, 1),
                "load_before": load,
                "load_after": os.getloadavg(),
            },
            indent=1,
        )
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
