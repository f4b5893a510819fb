"""``buvc world SCENARIO --agents N ...``: the world process of a distributed run, over DDS.

Started by ``buvc swarm`` (one per run), or by hand on the operator's machine with one
``buvc agent --id I`` per robot (``docs/runtime.md``, "On real robots"). The command
line is parsed here; the world itself is :class:`buvc.runtime.world.World` and its loop
:func:`buvc.runtime.world_loop.serve_world`.

It prints the run's summary as one JSON line on stdout, also when stopped by SIGTERM
or Ctrl-C (then with ``stopped_early``). Exit status: 0 for a run that ended by its stop
rule, 1 if the agents were not discovered in time or the world failed, 2 for bad
arguments (one line), 3 if the team was lost (no robot left, some of them removed while
alive: their agents paused or unreachable), 130/143 when interrupted.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys

from . import UsageError
from ._common import add_scenario_arguments, load_scenario
from ._options import parse_join, parse_kill

#: The exit status of a run whose team was lost.
EXIT_TEAM_LOST = 3


def register(subparsers) -> None:
    """Add the ``world`` command."""
    p = subparsers.add_parser(
        "world",
        help="run the world of a distributed run over DDS (agents: buvc agent --id I)",
        description="Simulate the robots of SCENARIO and their motion-capture system: "
        "publish each live robot's pose every step, wait for the agents' commands (buvc "
        "agent --id I, on this or other machines), move the robots, stop by the stop rule "
        "and print the run's summary as one JSON line. Exit 3 if the team was lost.",
    )
    add_scenario_arguments(p)
    p.add_argument(
        "--domain",
        type=int,
        default=None,
        metavar="D",
        help="DDS domain id 0..231 (default: $ROS_DOMAIN_ID or 0)",
    )
    p.add_argument(
        "--config",
        default="local",
        metavar="local|robots|PATH",
        help="Cyclone DDS configuration (default local; '' for Cyclone's defaults)",
    )
    p.add_argument("--namespace", default="buvc", help="topic namespace (default buvc)")
    p.add_argument(
        "--agents",
        type=int,
        default=None,
        metavar="N",
        help="agent processes to wait for (default: robots + joins)",
    )
    p.add_argument(
        "--kill", action="append", default=[], type=parse_kill, metavar="I@T", help="crash I at T s"
    )
    p.add_argument(
        "--join",
        action="append",
        default=[],
        type=parse_join,
        metavar="X,Y@T",
        help="a new robot at (X, Y) at T s",
    )
    for flag, kind, default, text in (
        ("--noise", float, 0.0, "positioning noise R_U"),
        ("--seed", int, 0, "seed of the noise"),
        ("--cmd-timeout", float, 1.0, "seconds to wait for a step's commands"),
        ("--startup-timeout", float, 60.0, "seconds to wait for the agents at the start"),
        ("--join-lead", int, 0, "steps a joiner is announced before it enters"),
        ("--missing-limit", int, 3, "steps without a command before a robot is removed"),
        ("--resend", float, 0.2, "seconds between re-sent poses"),
    ):
        p.add_argument(flag, type=kind, default=default, help=f"{text} (default {default})")
    p.add_argument("--out", default=None, metavar="DIR", help="write metrics.json, summary.md")
    p.add_argument("--record", default=None, help="write the run as MCAP (ROS 2 schemas)")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument("--orphan-exit", action="store_true", help="exit when the parent dies")
    p.add_argument("--secure", default=None, metavar="KEYS", help="DDS Security keystore")
    p.add_argument(
        "--foxglove",
        default=None,
        metavar="[HOST:]PORT",
        help="serve the live view to Foxglove (docs/robots.md; pip install 'buvc[live]')",
    )
    p.set_defaults(run=run)


def progress_printer(every: int = 50):
    """A ``progress`` callback for :func:`~buvc.runtime.world_loop.serve_world`: a line on
    stderr every ``every`` steps."""

    def show(world) -> None:
        if world.step % every == 0 or world.done:
            err = world.target_error
            shown = f"{err:.4g}" if math.isfinite(err) else "none"
            print(
                f"buvc world: k={world.step} robots={len(world.live)} target error={shown}",
                file=sys.stderr,
                flush=True,
            )

    return show


def run(args: argparse.Namespace) -> int:
    """Run the world; print its summary; return the exit status (module docstring)."""
    from buvc.core.result import nan_to_none

    from ..runtime.world import World
    from ..runtime.world_loop import serve_world

    scenario = load_scenario(args)
    _check_args(args, scenario)
    transport = _transport(args, scenario)
    world = World(
        scenario,
        joins=args.join,
        noise=args.noise,
        seed=args.seed,
        join_lead=args.join_lead,
        missing_limit=args.missing_limit,
    )
    parent = os.getppid() if args.orphan_exit else None
    ok, failure, signal_ = True, None, None
    view = None
    if args.foxglove:  # the live view (docs/robots.md)
        from ..live import parse_address
        from .run import open_live_view

        try:
            view = open_live_view(scenario, parse_address(args.foxglove))
        except ValueError as e:
            raise UsageError(f"world: --foxglove: {e}") from None
    with transport:
        try:
            ok = serve_world(
                world,
                transport,
                args.kill,
                agents=args.agents,
                cmd_timeout=args.cmd_timeout,
                startup_timeout=args.startup_timeout,
                resend=args.resend,
                progress=_with_view(None if args.quiet else progress_printer(), view),
                parent_pid=parent,
            )
        except KeyboardInterrupt as e:
            failure, signal_ = "interrupted", e
        except Exception as e:  # noqa: BLE001 - the run so far is still written below
            failure = f"{type(e).__name__}: {e}"
        if failure:  # the agents are told as at a normal end (else they time out)
            from ..comms.messages import ALL_ROBOTS, Control

            try:
                transport.publish(Control("kill", ALL_ROBOTS, world.time))
            except Exception:  # noqa: BLE001 - best effort; they also time out
                pass
        world.rejected.merge(transport.rejections)
    if view is not None:
        view.close()
    if not ok:
        print(
            f"buvc world: error: agents not discovered within {args.startup_timeout:g} s",
            file=sys.stderr,
        )
        return 1
    if failure:
        world.events.append(f"k={world.step}: the world stopped early ({failure})")
    result = world.result()
    if failure:
        from dataclasses import replace

        result = replace(result, stopped_early=failure)
    if args.out:
        result.save(args.out)
    if args.record:
        from ..ros2.recording import record_result

        record_result(args.record, result)
    print(json.dumps(nan_to_none(result.summary())), flush=True)
    if signal_ is not None:
        raise signal_  # buvc's one line and status for an interrupt
    if failure:
        print(f"buvc world: error: {' '.join(failure.split())}", file=sys.stderr)
        return 1
    if result.team_lost:
        print(f"buvc world: {result.outcome()}", file=sys.stderr)
        return EXIT_TEAM_LOST
    return 0


def _with_view(progress, view):
    """``progress``, and the live view shown each step (``view.observe``)."""
    if view is None:
        return progress

    def step(world) -> None:
        view.observe(world.recorder, None, world.time)
        if progress is not None:
            progress(world)

    return step


def _transport(args, scenario):
    """The world's DDS participant, with DDS problems as one-line usage errors."""
    try:
        from cyclonedds.core import DDSException

        from ..comms.dds import DdsTransport
        from ..comms.tiles import scenario_tiling
        from ..errors import BuvcError
    except ImportError as e:
        raise UsageError(
            f"world: Cyclone DDS is not available ({e}); pip install 'buvc[dds]'"
        ) from None
    except RuntimeError as e:
        # A signal while cyclonedds loads its library comes out wrapped in RuntimeError.
        cause = e.__cause__ or e.__context__
        if isinstance(cause, KeyboardInterrupt):
            raise cause from None
        raise
    from ._common import domain_from_args

    session = os.environ.get("BUVC_SESSION")
    try:
        return DdsTransport(
            domain_from_args(args),
            args.config or None,
            topics=("control", "pose", "cmd"),
            namespace=args.namespace,
            name="buvc-world",
            secure=args.secure,
            roster=range(scenario.robots.n + len(args.join)),
            role="world",
            session=session.encode() if session else None,
            tiling=scenario_tiling(scenario, args.noise),  # per-robot pose topics if tiled
        )
    except (FileNotFoundError, ValueError, DDSException, BuvcError) as e:
        raise UsageError(f"world: {' '.join(str(e).split())}") from None


def _check_args(args, scenario) -> None:
    """Every option checked like a scenario value (one line, exit 2)."""
    for name, value, lo, strict in (
        ("noise", args.noise, 0.0, False),
        ("cmd-timeout", args.cmd_timeout, 0.0, True),
        ("resend", args.resend, 0.0, True),
        ("startup-timeout", args.startup_timeout, 0.0, True),
    ):
        if not math.isfinite(value) or value < lo or (strict and value == lo):
            raise UsageError(
                f"world: argument --{name}: must be a finite number "
                f"{'>' if strict else '>='} {lo:g}, got {value}"
            )
    if args.join_lead < 0:
        raise UsageError(f"world: argument --join-lead: must be >= 0, got {args.join_lead}")
    if args.missing_limit < 1:
        raise UsageError(f"world: argument --missing-limit: must be >= 1, got {args.missing_limit}")
    total = scenario.robots.n + len(args.join)
    if args.agents is not None and not 1 <= args.agents <= total:
        raise UsageError(f"world: argument --agents: must be in 1..{total}, got {args.agents}")
    for i, _ in args.kill:
        if i >= total:
            raise UsageError(f"world: argument --kill: no robot {i} (robots are 0..{total - 1})")
    for (x, y), _ in args.join:
        if not scenario.environment.contains([x], [y])[0]:
            raise UsageError(f"world: argument --join: ({x:g}, {y:g}) is not in the free space")
    from ..runtime.world import require_one_range

    require_one_range(scenario)
