"""``buvc run SCENARIO``: a whole coverage run, with its summary and files."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from ..scenario import CONTROLLER_TYPES, OBSTACLE_STRATEGIES
from ._common import add_record_argument, add_scenario_arguments, check_record_path, load_scenario


def register(subparsers) -> None:
    """Add the ``run`` command."""
    p = subparsers.add_parser(
        "run", help="run a coverage experiment to convergence",
        description="Drive every robot to its (virtual) centroid, safely, and report "
        "what the paper measures.",
    )
    add_run_arguments(p)
    p.add_argument("--out", metavar="DIR",
                   help="write metrics.json and summary.md (and figures) into DIR")
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument("--plot", action="store_true", help="write DIR/figure.png (paper style)")
    p.add_argument("--animate", nargs="?", const="gif", choices=("gif", "mp4"),
                   help="write DIR/animation.gif (or .mp4 with ffmpeg)")
    add_record_argument(p)
    p.set_defaults(run=run)


def add_run_arguments(p: argparse.ArgumentParser) -> None:
    """Arguments shared by the commands that run scenarios."""
    add_scenario_arguments(p)
    p.add_argument("--controller", choices=CONTROLLER_TYPES, help="override controller.type")
    p.add_argument("--obstacle-strategy", choices=OBSTACLE_STRATEGIES,
                   help="override obstacle_strategy")
    p.add_argument("--max-iterations", type=_positive_int, metavar="N",
                   help="override stop.max_iterations")
    p.add_argument("--seed", type=int, help="override the scenario's seed")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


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
    """Run, print the summary, write the files; return the exit status."""
    from ..sim import run as simulate

    args.overrides = apply_run_arguments(args)
    scenario = load_scenario(args)
    record = check_record_path(args.record)
    out = Path(args.out) if args.out else None
    if out is None and (args.plot or args.animate):
        out = Path("buvc-out") / scenario.name
    progress = make_progress(scenario.name, scenario.stop.max_iterations, args.quiet)
    try:
        result = simulate(scenario, progress=progress)
    finally:
        if progress is not None:
            progress.close()
    written = write_outputs(result, out, args.plot, args.animate) if out else []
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


def write_outputs(result, out: Path, plot: bool, animate: str | None) -> list[Path]:
    """Save metrics, summary and the requested figures; return the paths written."""
    result.save(out)
    written = [out / "metrics.json", out / "summary.md"]
    if plot:
        result.plot(out / "figure.png")
        written.append(out / "figure.png")
    if animate:
        path = out / f"animation.{animate}"
        result.animate(path)
        written.append(path)
    return written


def format_summary(s: dict) -> str:
    """The run summary as aligned ``key: value`` lines."""
    lines = []
    for key in ("scenario", "converged", "iterations", "cost", "mean_position_error",
                "min_pair_gap", "min_obstacle_clearance", "clipped_steps", "seconds"):
        value = s[key]
        if isinstance(value, float):
            value = f"{value:.6g}"
        lines.append(f"{key + ':':<24}{value}")
    if s.get("outcome") and not s.get("converged"):
        lines.append(s["outcome"])  # how far a cut-off run was, and which setting to raise
    return "\n".join(lines)


