"""``buvc paper``: the paper's six scenarios and the TurtleBot3 runs, with a report."""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import signal
import sys
import time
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
    p.add_argument("--force", action="store_true",
                   help="replace an earlier report in DIR (runs not repeated are kept)")
    p.set_defaults(run=run)


def _folder_name(name: str, strategy: str, own: str) -> str:
    """A run's folder: the scenario's name, with the strategy when not the file's own."""
    return name if strategy == own else f"{name}-{strategy}"


def _one(job: tuple[str, str, str, bool, bool]) -> dict:
    """Run one scenario with one strategy and write its folder (a worker process).

    The files are written into a hidden temporary folder that then replaces
    the run's folder, so a folder is always one whole run (or absent).
    """
    import shutil
    import tempfile

    import numpy as np

    from ..report import WALL_SCENARIO
    from ..sim import run as simulate
    from ..variants import LAMBDA_VARIANTS, load, rank_correlation
    from ..virtual_centroid import hidden_areas

    name, strategy, out, figures, animations = job
    scenario = load(name, [f"obstacle_strategy={strategy}"])
    result = simulate(scenario)
    own = load(name).obstacle_strategy  # its file's default: the plain folder name
    final = Path(out) / _folder_name(name, strategy, own)
    folder = Path(tempfile.mkdtemp(prefix=f".{final.name}.", suffix=".tmp", dir=out))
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
        entry["figure"] = f"{final.name}/figure.png"
        if animations:
            result.animate(folder / "animation.gif")
            entry["animation"] = f"{final.name}/animation.gif"
    mask = os.umask(0o022)
    os.umask(mask)
    folder.chmod(0o777 & ~mask)
    trash = None
    if final.exists():
        trash = Path(tempfile.mkdtemp(prefix=f".{final.name}.", suffix=".old", dir=out))
        final.rename(trash / "run")
    folder.rename(final)
    if trash is not None:
        shutil.rmtree(trash, ignore_errors=True)
    return entry


def _worker_init() -> None:
    # Ctrl-C reaches the whole process group: only the parent handles it, and
    # stops the workers with SIGTERM (default action: end at once).
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _earlier_entries(out: Path, folder_of) -> list[dict]:
    """Entries of an earlier report in ``out`` whose run folders are still there."""
    try:
        entries = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return []
    if not isinstance(entries, list):
        return []
    keep = []
    for e in entries:
        if not (isinstance(e, dict) and isinstance(e.get("summary"), dict)
                and {"scenario", "strategy"} <= e.keys()):
            continue
        try:
            folder = out / folder_of(e["scenario"], e["strategy"])
        except Exception:  # a scenario this version no longer has
            continue
        if (folder / "metrics.json").is_file():
            keep.append(e)
    return keep


def _remove_partial(out: Path) -> None:
    """Remove the temporary folders of runs that were stopped."""
    import shutil

    for tmp in out.glob(".*.tmp"):
        shutil.rmtree(tmp, ignore_errors=True)
    for old in out.glob(".*.old"):
        final = out / old.name[1:].rsplit(".", 2)[0]
        if (old / "run").is_dir() and not final.exists():  # stopped between the renames
            (old / "run").rename(final)
        shutil.rmtree(old, ignore_errors=True)


def run(args: argparse.Namespace) -> int:
    """Run everything, write the report; return the exit status.

    The output folder is checked before any run (see :mod:`buvc.outputs`): an
    earlier report there is refused unless ``--force``; with ``--force`` the
    runs not repeated now (``--only``) stay in the report. On Ctrl-C or
    SIGTERM the workers are stopped at once and the report lists the runs
    that finished.
    """
    from ..outputs import prepare_folder
    from ..report import (
        DETOUR_SCENARIOS,
        OBSTACLE_SCENARIOS,
        PAPER_SCENARIOS,
        TURTLEBOT_SCENARIOS,
        WALL_SCENARIO,
    )
    from ..variants import LAMBDA_VARIANTS, load
    from . import Interrupted, UsageError
    from .run import check_plotting

    names = list(PAPER_SCENARIOS + TURTLEBOT_SCENARIOS + LAMBDA_VARIANTS + (WALL_SCENARIO,)
                 + DETOUR_SCENARIOS)
    if args.only:
        unknown = sorted(set(args.only) - set(names))
        if unknown:
            raise UsageError(f"paper: --only: unknown scenario {unknown[0]!r}; "
                             f"choose from {', '.join(names)}")
        names = [n for n in names if n in args.only]
    if args.jobs < 1:
        raise UsageError(f"paper: argument --jobs: must be at least 1, got {args.jobs}")
    out = Path(args.out)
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
    folders = [_folder_name(j[0], j[1], own[j[0]]) for j in jobs]
    prepare_folder(out, ["report.md", "summary.json", *folders], force=args.force)
    if figures:
        check_plotting()
    redo = {(j[0], j[1]) for j in jobs}
    earlier = [e for e in _earlier_entries(
        out, lambda n, s: _folder_name(n, s, own[n] if n in own else load(n).obstacle_strategy))
        if (e["scenario"], e["strategy"]) not in redo]
    from ..progress import Progress

    t0 = time.perf_counter()
    entries: list[dict] = []
    stopped: Interrupted | None = None
    # A bar over the runs on stderr (a terminal only); one line per run on stdout.
    bar = Progress(len(jobs), "buvc paper", enabled=None if not args.quiet else False)
    pool = multiprocessing.get_context("fork").Pool(min(args.jobs, len(jobs)) or 1,
                                                    initializer=_worker_init)
    try:
        with bar:
            for k, entry in enumerate(pool.imap_unordered(_one, jobs), 1):
                entries.append(entry)
                s = entry["summary"]
                bar(k, s["cost"], s["mean_position_error"])
                if not args.quiet and not args.json:
                    print(f"[{k}/{len(jobs)}] {entry['scenario']} ({entry['strategy']}): "
                          f"{s['iterations']} iterations, cost {s['cost']:.4g}, "
                          f"converged {s['converged']}", flush=True)
    except Interrupted as e:
        stopped = e
    finally:
        pool.terminate()
        pool.join()
        _remove_partial(out)
    seconds = time.perf_counter() - t0
    order = {(j[0], j[1]): i for i, j in enumerate(jobs)}
    entries.sort(key=lambda e: order[(e["scenario"], e["strategy"])])
    report = _write_report(out, earlier + entries, seconds,
                           None if stopped is None else (len(entries), len(jobs)))
    if stopped is not None:
        where = f"; {report} lists them" if report else ""
        print(f"buvc: interrupted: {len(entries)} of {len(jobs)} runs finished{where}",
              file=sys.stderr)
        return 128 + stopped.signum
    if args.json:
        print(json.dumps(entries))
    elif not args.quiet:
        print(f"wrote {report} ({seconds:.0f} s)")
    return 0


def _write_report(out: Path, entries: list[dict], seconds: float,
                  partial: tuple[int, int] | None) -> Path | None:
    """Write ``report.md`` and ``summary.json`` (atomically) for ``entries``."""
    import dataclasses

    from ..outputs import write_text
    from ..report import (
        OBSTACLE_SCENARIOS,
        PAPER_SCENARIOS,
        TURTLEBOT_SCENARIOS,
        WALL_SCENARIO,
        Row,
        report_markdown,
    )
    from ..variants import LAMBDA_VARIANTS, load

    if not entries:
        return None
    fields = {f.name for f in dataclasses.fields(Row)}
    rows = {(e["scenario"], e["strategy"]): Row(**{k: v for k, v in e.items() if k in fields})
            for e in entries}
    present = {e["scenario"] for e in entries}
    own = {n: load(n).obstacle_strategy for n in present}

    def pick(group):
        return [rows[(n, own[n])] for n in group if n in own and (n, own[n]) in rows]

    main = pick(PAPER_SCENARIOS)
    bots = pick(TURTLEBOT_SCENARIOS)
    lambdas = pick(LAMBDA_VARIANTS)
    wall = rows.get((WALL_SCENARIO, own.get(WALL_SCENARIO, "paper")))
    pairs = [(rows[(n, "paper")], rows[(n, "project")]) for n in OBSTACLE_SCENARIOS
             if (n, "paper") in rows and (n, "project") in rows]
    text = report_markdown(main, pairs, seconds, bots, lambdas, wall)
    if partial is not None:
        head, _, rest = text.partition("\n")
        text = (f"{head}\n\n> **Interrupted**: {partial[0]} of {partial[1]} runs finished; "
                f"this report shows those (and earlier runs kept in this folder).\n{rest}")
    report = out / "report.md"
    write_text(report, text)
    write_text(out / "summary.json", json.dumps(entries, indent=1))
    return report
