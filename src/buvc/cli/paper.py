"""``buvc paper``: the paper's six scenarios and the TurtleBot3 runs, with a report.

This module plans the runs, keeps what an earlier report left and writes the
report; the runs themselves, in worker processes, are :mod:`buvc.cli._paper_jobs`.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ._common import whole_number
from ._paper_jobs import (
    campaign_job,
    folder_name,
    nonconvex_job,
    remove_partial,
    run_job,
    run_pool,
    swap_in,
)

if TYPE_CHECKING:
    from buvc.experiments.campaign import Point
    from buvc.experiments.report import Row

    from ._common import Subparsers

__all__ = ["CAMPAIGN", "CampaignTable", "DEFAULT_OUT", "register", "run"]

#: A campaign for the report: its cells, its figure (or ``None``) and how many points
#: were planned.
CampaignTable = tuple[list[dict], str | None, int]

DEFAULT_OUT = "paper-out"
CAMPAIGN = "campaign"  # the campaign's folder and its name for --only
TABLES = "nonconvex"  # the non-convex tables' name for --only


def register(subparsers: Subparsers) -> None:
    """Add the ``paper`` command."""
    p = subparsers.add_parser(
        "paper",
        help="reproduce the paper's scenarios and write a report",
        description="Run paper-1..6 and the TurtleBot3 scenarios, compare the obstacle "
        "strategies, run a small localisation-error campaign, and write DIR/report.md with "
        "Table 2, the campaign's table and the figures.",
    )
    p.add_argument(
        "--out", metavar="DIR", default=DEFAULT_OUT, help=f"output folder (default {DEFAULT_OUT})"
    )
    p.add_argument("--no-figures", action="store_true", help="skip figures and animations")
    p.add_argument("--no-animations", action="store_true", help="skip the GIF animations")
    p.add_argument(
        "--only",
        action="append",
        metavar="SCENARIO",
        help=(
            "run only these scenarios (repeatable; 'campaign': the campaign; "
            "'nonconvex': the non-convex tables)"
        ),
    )
    p.add_argument("--jobs", type=int, default=2, metavar="N", help="runs in parallel (default 2)")
    p.add_argument("--json", action="store_true", help="print every summary as one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress output")
    p.add_argument(
        "--force",
        action="store_true",
        help="replace an earlier report in DIR (runs not repeated are kept)",
    )
    p.add_argument(
        "--campaign-trials",
        type=whole_number(1),
        metavar="N",
        default=None,
        help="trials per point of the localisation-error campaign (default 4; "
        "its figure is skipped with --no-figures, its table kept)",
    )
    p.add_argument(
        "--no-campaign", action="store_true", help="skip the localisation-error campaign"
    )
    p.set_defaults(run=run)


def _earlier_entries(out: Path, folder_of: Callable[[str, str], str]) -> list[dict]:
    """Entries of an earlier report in ``out`` whose run folders are still there."""
    try:
        entries = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return []
    if not isinstance(entries, list):
        return []
    keep = []
    for e in entries:
        if not (
            isinstance(e, dict)
            and isinstance(e.get("summary"), dict)
            and {"scenario", "strategy"} <= e.keys()
        ):
            continue
        try:
            folder = out / folder_of(e["scenario"], e["strategy"])
        except Exception:  # a scenario this version no longer has
            continue
        if (folder / "metrics.json").is_file():
            keep.append(e)
    return keep


def run(args: argparse.Namespace) -> int:
    """Run everything, write the report; return the exit status.

    The output folder is checked before any run (see :mod:`buvc.outputs`): an
    earlier report there is refused unless ``--force``; with ``--force`` the
    runs not repeated now (``--only``) stay in the report. On Ctrl-C or
    SIGTERM the workers are stopped at once and the report lists the runs
    that finished; a worker killed from outside ends the command with one
    error line (the finished runs are kept the same way).
    """
    from buvc.experiments.campaign import REPORT_TRIALS, report_points
    from buvc.experiments.nonconvex import NONCONVEX_SCENARIOS
    from buvc.experiments.report import (
        DETOUR_SCENARIOS,
        OBSTACLE_SCENARIOS,
        PAPER_SCENARIOS,
        TURTLEBOT_SCENARIOS,
        WALL_SCENARIO,
    )
    from buvc.experiments.variants import LAMBDA_VARIANTS, load

    from ..outputs import prepare_folder
    from . import UsageError
    from .run import check_plotting

    names = list(
        PAPER_SCENARIOS
        + TURTLEBOT_SCENARIOS
        + LAMBDA_VARIANTS
        + (WALL_SCENARIO,)
        + DETOUR_SCENARIOS
    )
    campaign = not args.no_campaign
    with_tables = True
    if args.only:
        unknown = sorted(set(args.only) - set(names) - {CAMPAIGN, TABLES})
        if unknown:
            raise UsageError(
                f"paper: --only: unknown scenario {unknown[0]!r}; "
                f"choose from {', '.join(names)}, {CAMPAIGN}, {TABLES}"
            )
        names = [n for n in names if n in args.only]
        campaign = campaign and CAMPAIGN in args.only
        with_tables = TABLES in args.only
    if args.jobs < 1:
        raise UsageError(f"paper: argument --jobs: must be at least 1, got {args.jobs}")
    if args.campaign_trials is not None and not campaign:
        raise UsageError(
            "paper: argument --campaign-trials: the campaign is not run "
            "(--no-campaign, or --only without campaign)"
        )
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
    jobs += [
        (
            n,
            "project" if own[n] == "paper" else "paper",
            str(out),
            figures and n in DETOUR_SCENARIOS,
            anim and n in DETOUR_SCENARIOS,
        )
        for n in names
        if n in OBSTACLE_SCENARIOS
    ]
    # The non-convex tables: each obstacle scenario six ways (no folders).
    from buvc.experiments.nonconvex import variants

    tables = variants(NONCONVEX_SCENARIOS) if with_tables else []
    # The campaign's points come last: short, they fill the pool's tail.
    points = report_points(args.campaign_trials or REPORT_TRIALS) if campaign else []
    folders = [folder_name(j[0], j[1], own[j[0]]) for j in jobs]
    prepare_folder(
        out,
        ["report.md", "summary.json", *folders, *([CAMPAIGN] if campaign else [])],
        force=args.force,
    )
    if figures:
        check_plotting()
    redo = {(j[0], j[1]) for j in jobs}
    earlier = [
        e
        for e in _earlier_entries(
            out, lambda n, s: folder_name(n, s, own[n] if n in own else load(n).obstacle_strategy)
        )
        if (e["scenario"], e["strategy"]) not in redo
    ]
    earlier_campaign = None if campaign else _earlier_campaign(out)
    from ..progress import Progress

    t0 = time.perf_counter()
    entries: list[dict] = []
    cells: list[dict] = []
    nonconvex: list[dict] = []
    total = len(jobs) + len(tables) + len(points)
    # A bar over the runs on stderr (a terminal only); one line per run on stdout.
    bar = Progress(total, "buvc paper", enabled=None if not args.quiet else False)

    def done(k: int, result: dict) -> None:
        if "nonconvex" in result:
            r = result["nonconvex"]
            nonconvex.append(r)
            point = (r["cost"], 0.0)
            line = (
                f"{r['scenario']} ({r['strategy']}, visibility {r['visibility']}): "
                f"{r['iterations']} iterations, {r['substituted']} substituted"
            )
        elif "campaign" in result:
            c = result["campaign"]
            cells.append(c)
            point = (c["coverage_cost"], 0.0)
            line = (
                f"campaign {c['scenario']} {c['kind']} L={c['level']:g}: "
                f"{c['contacts']}/{c['trials']} trials with a true contact"
            )
        else:
            entries.append(result)
            s = result["summary"]
            point = (s["cost"], s["mean_position_error"])
            line = (
                f"{result['scenario']} ({result['strategy']}): {s['iterations']} "
                f"iterations, cost {s['cost']:.4g}, converged {s['converged']}"
            )
        if not args.quiet and not args.json:
            bar.clear()  # on a terminal the line would otherwise continue the bar's text
            print(f"[{k}/{total}] {line}", flush=True)
        bar(k, *point)  # redrawn below the line

    work: list[tuple[Any, Any]] = [(run_job, j) for j in jobs]
    work += [(nonconvex_job, t) for t in tables]
    work += [(campaign_job, p) for p in points]
    try:
        with bar:
            stopped = run_pool(work, min(args.jobs, total) or 1, done)
    finally:
        remove_partial(out)
    seconds = time.perf_counter() - t0
    order = {(j[0], j[1]): i for i, j in enumerate(jobs)}
    entries.sort(key=lambda e: order[(e["scenario"], e["strategy"])])
    where: dict[Point | None, int] = {p: i for i, p in enumerate(points)}
    cells.sort(key=lambda c: where.get(_point_of(c), len(where)))
    figure = None
    if cells:
        figure = _write_campaign(out, cells, figures, len(points))
    camp = (cells, figure, len(points)) if cells else earlier_campaign
    partial = None if stopped is None else (len(entries) + len(cells) + len(nonconvex), total)
    where_t = {t: i for i, t in enumerate(tables)}
    nonconvex.sort(key=lambda r: where_t.get((r["scenario"], r["strategy"], r["visibility"]), 0))
    report = _write_report(
        out, earlier + entries, seconds, partial, camp, nonconvex, kept=len(earlier)
    )
    if isinstance(stopped, BaseException):
        from concurrent.futures.process import BrokenProcessPool

        from . import Interrupted

        kept = f"; {report} lists the {len(entries) + len(cells)} finished" if report else ""
        if isinstance(stopped, BrokenProcessPool):
            from ..errors import BuvcError

            raise BuvcError(
                f"paper: a worker process ended abruptly (killed from outside, or "
                f"out of memory); {len(entries) + len(cells)} of {total} runs "
                f"finished{kept}"
            )
        assert isinstance(stopped, Interrupted)
        where_ = f"; {report} lists them" if report else ""
        print(
            f"buvc: interrupted: {len(entries) + len(cells)} of {total} runs finished{where_}",
            file=sys.stderr,
        )
        return 128 + stopped.signum
    if args.json:
        print(json.dumps(entries))
    elif not args.quiet:
        print(f"wrote {report} ({seconds:.0f} s)")
    return 0


def _point_of(cell: dict) -> Point | None:
    from buvc.experiments.campaign import Point

    try:
        return Point(
            **{
                k: cell[k]
                for k in (
                    "scenario",
                    "kind",
                    "level",
                    "model",
                    "trials",
                    "resolution",
                    "iterations",
                    "delta",
                )
            }
        )
    except (KeyError, TypeError):
        return None


def _earlier_campaign(out: Path) -> CampaignTable | None:
    """``(cells, figure, points)`` of a campaign kept from an earlier report, or ``None``."""
    try:
        data = json.loads((out / CAMPAIGN / "campaign.json").read_text(encoding="utf-8"))
        cells = [c for c in data["cells"] if isinstance(c, dict)]
        planned = int(data["settings"].get("points", len(cells)))
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None
    figure = f"{CAMPAIGN}/campaign.png" if (out / CAMPAIGN / "campaign.png").is_file() else None
    return (cells, figure, planned) if cells else None


def _write_campaign(out: Path, cells: list[dict], figures: bool, planned: int) -> str | None:
    """Write the campaign's folder as a whole (temporary folder, then renamed)."""
    import shutil
    import tempfile

    from buvc.experiments.campaign import REPORT_LEVELS, REPORT_SCENARIOS, save

    folder = Path(tempfile.mkdtemp(prefix=f".{CAMPAIGN}.", suffix=".tmp", dir=out))
    settings = {
        "scenarios": list(REPORT_SCENARIOS),
        "levels": list(REPORT_LEVELS),
        "points": planned,
        "finished": len(cells),
    }
    try:
        names = save(folder, cells, settings, figure=figures)
        swap_in(folder, out / CAMPAIGN)
    except BaseException:
        shutil.rmtree(folder, ignore_errors=True)
        raise
    return f"{CAMPAIGN}/{names[0]}" if names else None


def _write_report(
    out: Path,
    entries: list[dict],
    seconds: float,
    partial: tuple[int, int] | None,
    campaign: CampaignTable | None = None,
    nonconvex: list[dict] | None = None,
    kept: int = 0,
) -> Path | None:
    """Write ``report.md`` and ``summary.json`` (atomically) for ``entries``."""
    import dataclasses

    from buvc.experiments.report import (
        OBSTACLE_SCENARIOS,
        PAPER_SCENARIOS,
        TURTLEBOT_SCENARIOS,
        WALL_SCENARIO,
        Row,
        report_markdown,
    )
    from buvc.experiments.variants import LAMBDA_VARIANTS, load

    from ..outputs import write_text

    if not entries and not campaign and not nonconvex:
        return None
    fields = {f.name for f in dataclasses.fields(Row)}
    rows = {
        (e["scenario"], e["strategy"]): Row(**{k: v for k, v in e.items() if k in fields})
        for e in entries
    }
    present = {e["scenario"] for e in entries}
    own = {n: load(n).obstacle_strategy for n in present}

    def pick(group: Sequence[str]) -> list[Row]:
        return [rows[(n, own[n])] for n in group if n in own and (n, own[n]) in rows]

    main = pick(PAPER_SCENARIOS)
    bots = pick(TURTLEBOT_SCENARIOS)
    lambdas = pick(LAMBDA_VARIANTS)
    wall = rows.get((WALL_SCENARIO, own.get(WALL_SCENARIO, "paper")))
    pairs = [
        (rows[(n, "paper")], rows[(n, "project")])
        for n in OBSTACLE_SCENARIOS
        if (n, "paper") in rows and (n, "project") in rows
    ]
    text = report_markdown(
        main,
        pairs,
        seconds,
        bots,
        lambdas,
        wall,
        campaign=campaign,
        nonconvex=nonconvex or (),
        ran=len(entries) - kept,
        kept=kept,
    )
    if partial is not None:
        head, _, rest = text.partition("\n")
        text = (
            f"{head}\n\n> **Interrupted**: {partial[0]} of {partial[1]} runs finished; "
            f"this report shows those (and earlier runs kept in this folder).\n{rest}"
        )
    report = out / "report.md"
    write_text(report, text)
    write_text(
        out / "summary.json",
        json.dumps(entries + [{"nonconvex": r} for r in nonconvex or ()], indent=1),
    )
    return report
