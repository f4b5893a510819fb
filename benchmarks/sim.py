"""Benchmark: one whole ``buvc run`` iteration beside one partition.

For each case, the world's one-time set-up (the grid engine) is built once and
excluded. A *whole iteration* is ``(T(K + 1 iterations) - T(1 iteration)) / K``
for runs of :func:`buvc.sim.run` on that engine (so the run's own set-up and its
first partition are excluded too), the *partition* is one
``GridEngine.partition`` at the start positions; both are the median over
``--repeats`` runs, after one untimed warm-up run (lazy imports, first-touch
memory). Robots start on a jittered lattice (BUVC cases: radius 1 per 1000 units
of region, random uncertainties in [0, 1]).

Cases (``--cases`` picks some):

* ``lloyd100``: n = 100 on 1024², Voronoi cells, Lloyd, the peer's own density
  map (four Gaussians, as ``benchmarks/partition.py``); with the ``bench`` extra
  also coverage-control's Voronoi + centroid step on the same robots and map;
* ``n9``, ``n100``, ``n1000``: BUVC on 1024², 1024², 2000², double integrator;
* ``n10000``: BUVC on 4000² (peak memory printed);
* ``obst9``, ``obst100``, ``obst300``, ``obst1000``: 100 × 100 at h = 0.1 with 20
  disc obstacles, visibility on, communication range 30.

``--profile CASE`` prints the top entries of a cProfile of that case's K
iterations. After the table, the paper job: ``buvc paper --no-figures --no-campaign`` (the
issue's job: the scenarios' runs) in a subprocess, its CPU time (the process and
its workers) and CPU per iteration, then the default job with its campaign
(``--no-paper`` skips both). Last, every goal of the speed issue with its verdict.
CPU time is the measure to read on a shared machine (``uptime`` is printed before
and after). Run: ``python benchmarks/sim.py [--quick]`` (``--quick``: two repeats,
no n = 10,000; the default run takes about 5 minutes on 2 idle cores).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import os
import pstats
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from buvc.config.scenario import (  # noqa: E402
    CellSettings,
    ControllerSettings,
    Scenario,
    StopSettings,
)
from buvc.engines.grid import GridEngine  # noqa: E402
from buvc.sim import run  # noqa: E402
from buvc.world.density import ArrayDensity, MixtureComponent, MixtureDensity  # noqa: E402
from buvc.world.environment import Circle, Environment, Polygon  # noqa: E402
from buvc.world.robots import Robots  # noqa: E402


def gaussians(seed: int = 0, k: int = 4, size: float = 1024.0):
    """Four Gaussians of sigma 40-50 per 1024 (the partition benchmark's)."""
    rng = np.random.default_rng(seed)
    means = rng.uniform(0.0, size, (k, 2))
    sigmas = rng.uniform(40.0, 50.0, k) * size / 1024.0
    peaks = rng.uniform(6.0, 10.0, k)
    return [(tuple(m), float(s), float(p)) for m, s, p in zip(means, sigmas, peaks, strict=True)]


def lattice(n: int, lo: float, hi: float, seed: int, keep=None) -> np.ndarray:
    """About ``n`` points on a jittered square lattice over ``[lo, hi]^2``."""
    rng = np.random.default_rng(seed)
    side = int(np.ceil(np.sqrt(n)))
    step = (hi - lo) / side
    g = (np.arange(side) + 0.5) * step + lo
    X, Y = np.meshgrid(g, g)
    p = np.column_stack([X.ravel(), Y.ravel()])
    p = p + rng.uniform(-0.2, 0.2, p.shape) * step
    if keep is not None:
        p = p[keep(p)]
    return p[rng.permutation(len(p))[:n]]


def case(name: str, peer_map=None) -> tuple[Scenario, dict]:
    """The scenario of a benchmark case and what to print about it."""
    ctrl = ControllerSettings(type="double_integrator", max_speed=5.0, kp=1.0, kd=1.0)
    stop = StopSettings(tolerance=1e-9, max_iterations=10**6)
    if name == "lloyd100":
        size = 1024.0
        env = Environment(Polygon.rectangle(0, 0, size, size))
        dens = (
            ArrayDensity(peer_map, (0, 0, size, size))
            if peer_map is not None
            else MixtureDensity(tuple(MixtureComponent(m, s, p) for m, s, p in gaussians()))
        )
        rng = np.random.default_rng(1)
        team = Robots.make(rng.uniform(0.0, size, (100, 2)))
        return Scenario(
            "lloyd100",
            env,
            team,
            dens,
            CellSettings(kind="voronoi"),
            1.0,
            ControllerSettings(type="lloyd", max_speed=1e9),
            stop=stop,
        ), {"n": 100, "world": "1024², Voronoi, Lloyd"}
    if name.startswith("n"):
        n = int(name[1:])
        size = {9: 1024.0, 100: 1024.0, 1000: 2000.0, 10000: 4000.0}[n]
        env = Environment(Polygon.rectangle(0, 0, size, size))
        dens = MixtureDensity(tuple(MixtureComponent(m, s, p) for m, s, p in gaussians(size=size)))
        rng = np.random.default_rng(2)
        team = Robots(lattice(n, 0, size, 3), size / 1000, rng.uniform(0, 1, n))
        return Scenario(name, env, team, dens, CellSettings(kind="buvc"), 1.0, ctrl, stop=stop), {
            "n": n,
            "world": f"{size:.0f}², BUVC, random λ",
        }
    if name.startswith("obst"):
        n = int(name[4:])
        rng = np.random.default_rng(5)
        centres = rng.uniform(10, 90, (20, 2))
        radii = rng.uniform(2.0, 4.0, 20)
        env = Environment(
            Polygon.rectangle(0, 0, 100, 100),
            tuple(Circle(tuple(c), float(r)) for c, r in zip(centres, radii, strict=True)),
        )

        def clear(p):
            d = np.hypot(*(p[:, None] - centres[None]).transpose(2, 0, 1))
            return (d > radii + 1.0).all(axis=1)

        pos = lattice(int(n * 1.3) + 4, 0, 100, 6, keep=clear)[:n]
        team = Robots(pos, 0.2, rng.uniform(0, 1, len(pos)))
        dens = MixtureDensity(
            (MixtureComponent((70.0, 70.0), 15.0), MixtureComponent((25.0, 60.0), 10.0))
        )
        return Scenario(
            name,
            env,
            team,
            dens,
            CellSettings(kind="buvc", communication_range=30.0, visibility=True),
            0.1,
            ctrl,
            stop=stop,
        ), {"n": len(pos), "world": "100² h=0.1, 20 discs, visibility, r_c=30"}
    raise SystemExit(f"unknown case {name!r}")


def engine_of(sc: Scenario) -> GridEngine:
    return GridEngine.build(sc.environment, sc.density, sc.resolution)


def iterations(sc: Scenario, eng, k: int):
    return run(sc.replace(stop=StopSettings(tolerance=1e-12, max_iterations=k)), engine=eng)


def time_case(sc: Scenario, eng, k: int, repeats: int) -> dict:
    """Median wall and CPU (this process) milliseconds of a partition and an iteration."""
    clocks = {"wall": time.perf_counter, "cpu": time.process_time}
    iterations(sc, eng, 1)  # warm-up: lazy imports, first-touch memory
    part = {c: [] for c in clocks}
    for _ in range(repeats):
        t = {c: f() for c, f in clocks.items()}
        eng.partition(sc.robots, sc.cells)
        for c, f in clocks.items():
            part[c].append(f() - t[c])
    whole = {c: [] for c in clocks}
    for _ in range(repeats):
        t = {c: f() for c, f in clocks.items()}
        iterations(sc, eng, 0)
        t1 = {c: f() - t[c] for c, f in clocks.items()}
        t = {c: f() for c, f in clocks.items()}
        r = iterations(sc, eng, k)
        for c, f in clocks.items():
            whole[c].append((f() - t[c] - t1[c]) / k)
    out = {"clipped": int(r.clipped.sum()), "substituted": int(r.substituted.sum())}
    for c in clocks:
        out[f"partition_{c}_ms"] = 1e3 * float(np.median(part[c]))
        out[f"iteration_{c}_ms"] = 1e3 * float(np.median(whole[c]))
    return out


def profile(sc: Scenario, eng, k: int, top: int = 15) -> str:
    iterations(sc, eng, 1)  # warm-up: lazy imports, first-touch memory
    pr = cProfile.Profile(time.process_time)  # CPU time: less disturbed by other load
    pr.enable()
    iterations(sc, eng, k)
    pr.disable()
    out = io.StringIO()
    pstats.Stats(pr, stream=out).sort_stats("tottime").print_stats(top)
    lines = out.getvalue().splitlines()
    first = next(i for i, line in enumerate(lines) if "ncalls" in line)
    keep = [
        line.replace(str(Path(__file__).resolve().parents[1]) + "/", "")
        for line in lines[first:]
        if line.strip()
    ]
    return "\n".join(keep)


def peer_ms(positions: np.ndarray, repeats: int):
    """The peer's density map and a function timing its Voronoi + centroid step:
    ``(median wall ms, median CPU ms)``, CPU over all of this process's threads (the
    peer runs one OpenMP thread per robot)."""
    try:
        import peer_coverage_control as peer
    except Exception:  # noqa: BLE001 - the peer is optional
        return None, None
    if not peer.available():
        return None, None
    g = gaussians()

    def timed():
        wall = peer.time_peer(positions, g, repeats=repeats)["ms_per_step"]
        system = peer.build_system(positions, g)
        for _ in range(2):
            system.GetObjectiveValue()
        cpu = []
        for _ in range(repeats):
            t = time.process_time()
            system.GetObjectiveValue()
            cpu.append(time.process_time() - t)
        return wall, 1e3 * float(np.median(cpu))

    return peer.peer_density_map(g), timed


def measure(name: str, k: int, repeats: int) -> dict:
    """One case, in this process: its times, the peer's and this process's peak memory."""
    peer_map, peer_fn = (
        peer_ms(case("lloyd100")[0].robots.positions, max(3, repeats))
        if name == "lloyd100"
        else (None, None)
    )
    sc, info = case(name, peer_map)
    t0 = time.perf_counter()
    eng = engine_of(sc)
    setup = time.perf_counter() - t0
    big = sc.robots.n >= 5000
    res = time_case(sc, eng, max(2, k // 3) if big else k, 1 if big else repeats)
    peer = peer_fn() if peer_fn else (None, None)
    res |= info | {
        "case": name,
        "setup_s": setup,
        "peer_ms": peer[0],
        "peer_cpu_ms": peer[1],
        "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }
    return res


PAPER_BASELINE_S = 27.0  # the issue's `buvc paper --no-figures` CPU time before the work
PAPER_BASELINE_MS = 4.5  # and its CPU per iteration for nine robots


def paper_job(campaign: bool = False) -> dict:
    """CPU seconds (this subprocess and its workers) and iterations of
    ``buvc paper --no-figures`` (its runs; ``campaign``: with the localisation-error
    campaign that the report has gained since the issue, whose trials are not counted
    in ``iterations``)."""
    flags = [] if campaign else ["--no-campaign"]
    with tempfile.TemporaryDirectory() as out:
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        t0 = time.perf_counter()
        done = subprocess.run(
            [
                sys.executable,
                "-m",
                "buvc",
                "paper",
                "--no-figures",
                *flags,
                "--out",
                out,
                "--force",
                "--json",
                "--quiet",
            ],
            capture_output=True,
            text=True,
            check=True,
        )
        wall = time.perf_counter() - t0
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    entries = json.loads(done.stdout.strip().splitlines()[-1])
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {
        "cpu_s": cpu,
        "wall_s": wall,
        "runs": len(entries),
        "iterations": sum(int(e["summary"]["iterations"]) for e in entries),
    }


def uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()
    except OSError:
        return "load average: " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


def goals(rows: dict, paper: dict | None) -> list[str]:
    """The speed issue's goals, each with the measured figure (CPU time) and a verdict."""
    out = []

    def say(text: str, ok: bool) -> None:
        out.append(f"- {text}: **{'met' if ok else 'not met'}**")

    def ratio(name: str) -> float:
        r = rows[name]
        return r["iteration_cpu_ms"] / r["partition_cpu_ms"]

    if "n1000" in rows:
        say(
            f"n = 1000 on 2000², BUVC: whole iteration ≤ 2 partitions ({ratio('n1000'):.2f})",
            ratio("n1000") <= 2,
        )
    if "lloyd100" in rows and rows["lloyd100"]["peer_cpu_ms"]:
        r = rows["lloyd100"]
        x = r["peer_cpu_ms"] / r["iteration_cpu_ms"]
        say(
            f"n = 100 on 1024², Lloyd: ≥ 10× coverage-control's Voronoi + centroid step "
            f"({x:.1f}× in CPU, {r['peer_ms'] / r['iteration_wall_ms']:.1f}× in wall time)",
            x >= 10,
        )
    if "n10000" in rows:
        r = rows["n10000"]
        say(
            f"n = 10,000 on 4000²: whole iteration < 300 ms ({r['iteration_cpu_ms']:.0f} ms "
            f"CPU, {r['iteration_wall_ms']:.0f} ms wall) and memory < 3 GB "
            f"({r['rss_mb']:.0f} MB)",
            r["iteration_cpu_ms"] < 300 and r["rss_mb"] < 3072,
        )
    if "obst300" in rows:
        say(
            f"n = 300, 20 obstacles, visibility: whole iteration < 3 partitions "
            f"({ratio('obst300'):.2f})",
            ratio("obst300") < 3,
        )
    if paper:
        per = 1e3 * paper["cpu_s"] / paper["iterations"]
        say(
            f"`buvc paper --no-figures --no-campaign` ≥ 4× less CPU than "
            f"{PAPER_BASELINE_S:.0f} s "
            f"({paper['cpu_s']:.1f} s for {paper['runs']} runs, {paper['iterations']} "
            f"iterations: {PAPER_BASELINE_S / paper['cpu_s']:.1f}×)",
            paper["cpu_s"] <= PAPER_BASELINE_S / 4,
        )
        say(
            f"… and per iteration ≥ 4× less than {PAPER_BASELINE_MS} ms ({per:.2f} ms, "
            f"start-up, engine set-ups and output included: "
            f"{PAPER_BASELINE_MS / per:.1f}×)",
            per <= PAPER_BASELINE_MS / 4,
        )
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats, no n = 10000")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--iterations", type=int, default=10, help="K")
    ap.add_argument("--cases", default="lloyd100,n9,n100,n1000,n10000,obst9,obst100,obst300")
    ap.add_argument(
        "--profile",
        metavar="CASES",
        default="n1000,obst300",
        help="print the top of a profile of these cases ('' for none)",
    )
    ap.add_argument("--top", type=int, default=8)
    ap.add_argument("--no-paper", action="store_true", help="skip the buvc paper job")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    repeats = 2 if args.quick else args.repeats
    names = [c for c in args.cases.split(",") if c and not (args.quick and c == "n10000")]
    if args.child:  # one case in a fresh process, so that its peak memory is its own
        print(json.dumps(measure(names[0], args.iterations, repeats)))
        return 0
    print(f"before: `{uptime()}`\n", flush=True)
    print(
        "| case | n | world | partition | whole iteration | iteration ÷ partition "
        "| CPU: partition | CPU: iteration | CPU ratio | peer step | peer ÷ iteration "
        "| peak memory |",
        flush=True,
    )
    print("|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|", flush=True)
    rows: dict[str, dict] = {}
    for name in names:
        cmd = [
            sys.executable,
            __file__,
            "--child",
            "--cases",
            name,
            "--repeats",
            str(repeats),
            "--iterations",
            str(args.iterations),
        ]
        out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
        r = json.loads(out.strip().splitlines()[-1])
        rows[name] = r
        peer, peer_cpu = r["peer_ms"], r["peer_cpu_ms"]
        pw, iw = r["partition_wall_ms"], r["iteration_wall_ms"]
        pc, ic = r["partition_cpu_ms"], r["iteration_cpu_ms"]
        print(
            f"| {name} | {r['n']} | {r['world']} | {pw:.2f} ms | {iw:.2f} ms | {iw / pw:.2f} "
            f"| {pc:.2f} ms | {ic:.2f} ms | {ic / pc:.2f} "
            + (
                f"| {peer:.1f} ms, CPU {peer_cpu:.1f} ms | {peer / iw:.1f}×, CPU "
                f"{peer_cpu / ic:.1f}× "
                if peer
                else "| — | — "
            )
            + f"| {r['rss_mb']:.0f} MB |",
            flush=True,
        )
    for name in [c for c in args.profile.split(",") if c]:
        sc, _ = case(name)
        print(
            f"\nProfile of {args.iterations} iterations of `{name}` (top {args.top} by own "
            "CPU time):\n\n```"
        )
        print(profile(sc, engine_of(sc), args.iterations, args.top))
        print("```")
    paper = None
    if not args.no_paper:
        paper = paper_job()
        print(
            f"\n`buvc paper --no-figures --no-campaign` (the issue's job, now {paper['runs']} "
            f"runs): {paper['cpu_s']:.1f} s CPU (the process and its workers; "
            f"{paper['wall_s']:.1f} s wall), {paper['iterations']} iterations: "
            f"{1e3 * paper['cpu_s'] / paper['iterations']:.2f} ms CPU per iteration"
        )
        whole = paper_job(campaign=True)
        print(
            f"`buvc paper --no-figures` with its default localisation-error campaign: "
            f"{whole['cpu_s']:.1f} s CPU ({whole['wall_s']:.1f} s wall)"
        )
    print("\nGoals (CPU time):")
    print("\n".join(goals(rows, paper)))
    print(f"\nafter: `{uptime()}`")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
