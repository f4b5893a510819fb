"""``buvc paper``: the paper's six scenarios and the TurtleBot3 runs, with a report."""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

DEFAULT_OUT = "paper-out"


def register(subparsers) -> None:
    """Add the ``paper`` command."""
    p = subparsers.add_parser(
        "paper", help="reproduce the paper's scenarios and write a report",
        description="Run paper-1..6 and the TurtleBot3 scenarios, compare the obstacle "
        "strategies, and write DIR/report.md with Table 2 and the figures.",
    )
    p.add_argument("--out", metavar="DIR", default=DEFAULT_OUT,
                   help=f"output folder (default {DEFAULT_OUT})")
    p.add_argument("--no-figures", action="store_true", help="skip figures and animations")
    p.add_argument("--no-animations", action="store_true", help="skip the GIF animations")
    p.add_argument("--only", action="append", metavar="SCENARIO",
                   help="run only these scenarios (repeatable)")
    p.add_argument("--jobs", type=int, default=2, metavar="N",
                   help="runs in parallel (default 2)")
    p.add_argument("--json", action="store_true", help="print every summary as one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.set_defaults(run=run)


def _one(job: tuple[str, str, str, bool, bool]) -> dict:
    """Run one scenario with one strategy and write its files (a worker process)."""
    import numpy as np

    from ..report import WALL_SCENARIO
    from ..sim import run as simulate
    from ..variants import LAMBDA_VARIANTS, load, rank_correlation
    from ..virtual_centroid import hidden_areas

    name, strategy, out, figures, animations = job
    scenario = load(name, [f"obstacle_strategy={strategy}"])
    result = simulate(scenario)
    own = load(name).obstacle_strategy  # its file's default: the plain folder name
    folder = Path(out) / (name if strategy == own else f"{name}-{strategy}")
    result.save(folder)
    summary = result.summary()
    summary["substituted_steps"] = int(result.substituted.sum())
    entry = {"scenario": name, "strategy": strategy, "summary": summary,
             "dt": scenario.controller.dt}
    if name in LAMBDA_VARIANTS:
        lam = scenario.robots.uncertainties
        order = np.argsort(lam, kind="stable")
        area, mass = result.areas[-1], result.masses[-1]
        entry["extra"] = {
            "density": type(scenario.density).__name__.removesuffix("Density").lower(),
            "rho_area": rank_correlation(lam, area), "rho_mass": rank_correlation(lam, mass),
            "areas_by_lambda": area[order].tolist(), "masses_by_lambda": mass[order].tolist(),
        }
    if name == WALL_SCENARIO:
        start = hidden_areas(result.engine, scenario.robots, scenario.cells)
        end = hidden_areas(result.engine, scenario.robots.with_positions(result.positions[-1]),
                           scenario.cells)
        entry["extra"] = {
            "robots_substituted": int(result.substituted.any(axis=0).sum()),
            "hidden_area_start": float(start.sum()), "hidden_area_end": float(end.sum()),
        }
    if figures:
        result.plot(folder / "figure.png")
        entry["figure"] = str((folder / "figure.png").relative_to(out))
        if animations:
            result.animate(folder / "animation.gif")
            entry["animation"] = str((folder / "animation.gif").relative_to(out))
    return entry


def run(args: argparse.Namespace) -> int:
    """Run everything, write the report; return the exit status."""
    from ..report import (
        DETOUR_SCENARIOS,
        OBSTACLE_SCENARIOS,
        PAPER_SCENARIOS,
        TURTLEBOT_SCENARIOS,
        WALL_SCENARIO,
        Row,
        report_markdown,
    )
    from ..variants import LAMBDA_VARIANTS, load
    from . import UsageError

    names = list(PAPER_SCENARIOS + TURTLEBOT_SCENARIOS + LAMBDA_VARIANTS + (WALL_SCENARIO,)
                 + DETOUR_SCENARIOS)
    if args.only:
        unknown = sorted(set(args.only) - set(names))
        if unknown:
            raise UsageError(f"paper: --only: unknown scenario {unknown[0]!r}; "
                             f"choose from {', '.join(names)}")
        names = [n for n in names if n in args.only]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    figures = not args.no_figures
    # Figures for the paper's runs, the wall and the detours, not for the variants.
    drawn = set(PAPER_SCENARIOS + TURTLEBOT_SCENARIOS + DETOUR_SCENARIOS)
    anim = figures and not args.no_animations
    drawn.add(WALL_SCENARIO)
    # Each scenario with its own obstacle strategy (its file's default), drawn; the
    # obstacle scenarios once more with the other strategy, for the comparison (drawn
    # for the detours, the clearest pictures of the two strategies).
    own = {n: load(n).obstacle_strategy for n in names}
    jobs = [(n, own[n], str(out), figures and n in drawn, anim and n in drawn) for n in names]
    jobs += [(n, "project" if own[n] == "paper" else "paper", str(out),
              figures and n in DETOUR_SCENARIOS, anim and n in DETOUR_SCENARIOS)
             for n in names if n in OBSTACLE_SCENARIOS]
    from ..progress import Progress

    t0 = time.perf_counter()
    entries = []
    # A bar over the runs on stderr (a terminal only); one line per run on stdout.
    bar = Progress(len(jobs), "buvc paper", enabled=None if not args.quiet else False)
    with bar, ProcessPoolExecutor(max_workers=max(1, args.jobs)) as pool:
        for k, entry in enumerate(pool.map(_one, jobs), 1):
            entries.append(entry)
            s = entry["summary"]
            bar(k, s["cost"], s["mean_position_error"])
            if not args.quiet and not args.json:
                print(f"[{k}/{len(jobs)}] {entry['scenario']} ({entry['strategy']}): "
                      f"{s['iterations']} iterations, cost {s['cost']:.4g}, "
                      f"converged {s['converged']}", flush=True)
    seconds = time.perf_counter() - t0
    rows = {(e["scenario"], e["strategy"]): Row(**e) for e in entries}
    main = [rows[(n, own[n])] for n in names if n in PAPER_SCENARIOS]
    bots = [rows[(n, own[n])] for n in names if n in TURTLEBOT_SCENARIOS]
    lambdas = [rows[(n, own[n])] for n in names if n in LAMBDA_VARIANTS]
    wall = rows.get((WALL_SCENARIO, own.get(WALL_SCENARIO, "paper")))
    pairs = [(rows[(n, "paper")], rows[(n, "project")]) for n in names if n in OBSTACLE_SCENARIOS]
    report = out / "report.md"
    report.write_text(report_markdown(main, pairs, seconds, bots, lambdas, wall))
    (out / "summary.json").write_text(json.dumps(entries, indent=1))
    if args.json:
        print(json.dumps(entries))
    elif not args.quiet:
        print(f"wrote {report} ({seconds:.0f} s)")
    return 0
