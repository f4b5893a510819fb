"""``buvc run SCENARIO``: a whole coverage run, with its summary and files."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from buvc.config.scenario import CONTROLLER_TYPES, OBSTACLE_STRATEGIES

from ._common import (
    add_foxglove_argument,
    add_record_argument,
    add_scenario_arguments,
    check_record_path,
    load_scenario,
    whole_number,
)


def register(subparsers) -> None:
    """Add the ``run`` command."""
    p = subparsers.add_parser(
        "run",
        help="run a coverage experiment to convergence",
        description="Drive every robot to its (virtual) centroid, safely, and report "
        "what the paper measures.",
    )
    add_run_arguments(p)
    p.add_argument(
        "--out", metavar="DIR", help="write metrics.json and summary.md (and figures) into DIR"
    )
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument("--plot", action="store_true", help="write DIR/figure.png (paper style)")
    p.add_argument(
        "--animate",
        nargs="?",
        const="gif",
        choices=("gif", "mp4"),
        help="write DIR/animation.gif (or .mp4 with ffmpeg)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="replace the files of an earlier run in DIR (default: refuse)",
    )
    add_record_argument(p)
    add_foxglove_argument(p, realtime=True)
    p.set_defaults(run=run)


RUN_FILES = ("metrics.json", "summary.md", "figure.png", "animation.gif", "animation.mp4")
"""Every file ``buvc run`` may write into its folder (an earlier run's are replaced
or removed together under ``--force``)."""


def add_run_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments shared by the commands that run scenarios."""
    add_scenario_arguments(p)
    p.add_argument("--controller", choices=CONTROLLER_TYPES, help="override controller.type")
    p.add_argument(
        "--obstacle-strategy", choices=OBSTACLE_STRATEGIES, help="override obstacle_strategy"
    )
    p.add_argument(
        "--max-iterations", type=whole_number(1), metavar="N", help="override stop.max_iterations"
    )
    p.add_argument("--seed", type=int, help="override the scenario's seed")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def apply_run_arguments(args: argparse.Namespace) -> list[str]:
    """Turn the shortcut options into ``--set`` overrides (they win over ``--set``)."""
    extra = list(args.overrides)
    if args.controller:
        extra.append(f"controller.type={args.controller}")
    if args.obstacle_strategy:
        extra.append(f"obstacle_strategy={args.obstacle_strategy}")
    if args.max_iterations:
        extra.append(f"stop.max_iterations={args.max_iterations}")
    if args.seed is not None:
        extra.append(f"seed={args.seed}")
    return extra


def make_progress(label: str, total: int, quiet: bool):
    """A progress bar on stderr, or ``None`` when quiet or unavailable."""
    if quiet:
        return None
    try:
        from ..progress import Progress
    except ImportError:
        return None
    return Progress(total, label)


def run(args: argparse.Namespace) -> int:
    """Run, print the summary, write the files; return the exit status.

    Everything that could fail afterwards is checked first: the scenario, the
    memory the grid needs, the plotting libraries and the output folder
    (created, written to, and free of an earlier run's files unless ``--force``).
    """
    from buvc.engines.protocol import checked_grid_engine

    from ..outputs import prepare_folder, safe_name
    from ..preflight import check_grid, check_team
    from ..sim import run as simulate

    args.overrides = apply_run_arguments(args)
    scenario = load_scenario(args)
    check_grid(scenario)
    check_team(scenario)
    record = check_record_path(args.record)
    if args.realtime and args.foxglove is None:
        from ..errors import BuvcError

        raise BuvcError("--realtime paces the live view: give --foxglove [HOST:]PORT too")
    out = Path(args.out) if args.out else None
    if out is None and (args.plot or args.animate):
        out = Path("buvc-out") / safe_name(scenario.name)
    if args.plot or args.animate:
        check_plotting(args.animate)
    files = run_files(args.plot, args.animate)
    if out is not None:
        prepare_folder(out, RUN_FILES, force=args.force)
    engine = checked_grid_engine(scenario)
    view = open_live_view(scenario, args.foxglove, args.realtime)
    progress = make_progress(scenario.name, scenario.stop.max_iterations, args.quiet)
    try:
        observe = None if view is None else view.observe
        result = simulate(scenario, engine=engine, progress=progress, observe=observe)
    finally:
        if progress is not None:
            progress.close()
        if view is not None:
            view.close()
    written = write_outputs(result, out, args.plot, args.animate) if out else []
    if out is not None:
        from ..outputs import remove_stale

        remove_stale(out, set(RUN_FILES) - set(files))
    if record is not None:
        from ..ros2.recording import record_result

        record_result(record, result)  # after the run: no cost without --record
        written.append(record)
    if args.json:
        print(json.dumps(result.summary()))
    else:
        print(format_summary(result.summary()))
        for path in written:
            print(f"wrote {path}")
    return 0


def open_live_view(scenario, address, realtime: bool = False, frames=None):
    """The started live view for ``--foxglove`` (``None`` without it); says where on stderr.
    ``frames``: the robots' ``/tf`` frame names (default ``robot_<i>/base_footprint``)."""
    if address is None:
        return None
    import sys

    from ..live import open_view

    view = open_view(scenario, address, realtime, frames)
    print(
        f"live view: ws://{address[0]}:{view.port} (Foxglove WebSocket protocol; open it "
        "in Foxglove: Open connection, Foxglove WebSocket)",
        file=sys.stderr,
        flush=True,
    )
    return view


def run_files(plot: bool, animate: str | None) -> list[str]:
    """The names :func:`write_outputs` writes."""
    return [
        "metrics.json",
        "summary.md",
        *(["figure.png"] if plot else []),
        *([f"animation.{animate}"] if animate else []),
    ]


def check_plotting(animate: str | None = None) -> None:
    """Refuse ``--plot`` / ``--animate`` before a run when their libraries are missing."""
    from ..errors import BuvcError

    try:
        import matplotlib  # noqa: F401
        import PIL  # noqa: F401
    except ImportError as e:
        raise BuvcError(
            f"plotting needs matplotlib and pillow (missing {e.name}): pip install 'buvc[plot]'"
        ) from None
    if animate == "mp4":
        from ..viz.animation import find_ffmpeg

        if find_ffmpeg() is None:
            raise BuvcError(
                "--animate mp4 needs ffmpeg on the PATH (or pip install "
                "imageio-ffmpeg); install it or use --animate gif"
            )


def write_outputs(result, out: Path, plot: bool, animate: str | None) -> list[Path]:
    """Save metrics, summary and the requested figures, each atomically; return the paths."""
    from ..outputs import atomic_path

    result.save(out)
    written = [out / "metrics.json", out / "summary.md"]
    if plot:
        with atomic_path(out / "figure.png") as tmp:
            result.plot(tmp)
        written.append(out / "figure.png")
    if animate:
        path = out / f"animation.{animate}"
        with atomic_path(path) as tmp:
            result.animate(tmp)
        written.append(path)
    return written


def format_summary(s: dict) -> str:
    """The run summary as aligned ``key: value`` lines."""
    lines = []
    for key in (
        "scenario",
        "converged",
        "iterations",
        "cost",
        "mean_position_error",
        "min_pair_gap",
        "min_obstacle_clearance",
        "clipped_steps",
        "simulated_seconds",
        "compute_seconds",
    ):
        value = s[key]
        if isinstance(value, float):
            value = f"{value:.6g}"
        lines.append(f"{key + ':':<24}{value}")
    if s.get("outcome") and not s.get("converged"):
        lines.append(s["outcome"])  # how far a cut-off run was, and which setting to raise
    return "\n".join(lines)
