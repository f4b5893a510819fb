"""``python -m buvc.cli._world``: the world process of a distributed run, over DDS.

Started by ``buvc swarm`` (one per run), or by hand on the operator's machine; see
:mod:`buvc.runtime.swarm`. The command line is parsed here; the world itself is
:class:`buvc.runtime.world.World`.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections.abc import Sequence

from ._options import parse_join, parse_kill


def progress_printer(every: int = 50):
    """A ``progress`` callback for :func:`~buvc.runtime.world_loop.serve_world`: a line on
    stderr every ``every`` steps."""

    def show(world) -> None:
        if world.step % every == 0 or world.done:
            print(
                f"buvc world: k={world.step} robots={len(world.live)} "
                f"target error={world.target_error:.4g}",
                file=sys.stderr,
                flush=True,
            )

    return show


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m buvc.cli._world``: a world process over Cyclone DDS.

    Prints the run's summary as one JSON line on stdout; bad arguments give one error
    line on stderr and exit status 2; agents not discovered in time give status 1.
    """
    from cyclonedds.core import DDSException

    from buvc.config.load import load
    from buvc.core.result import nan_to_none

    from ..errors import BuvcError
    from ..runtime.world import World
    from ..runtime.world_loop import serve_world

    parser = argparse.ArgumentParser(
        prog="python -m buvc.cli._world", description="The world of a distributed buvc run."
    )
    parser.add_argument("scenario")
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    parser.add_argument("--domain", type=int, required=True)
    parser.add_argument("--config", default="local")
    parser.add_argument("--namespace", default="buvc")
    parser.add_argument(
        "--agents",
        type=int,
        default=None,
        help="agent processes to wait for (default: robots + joins)",
    )
    parser.add_argument("--kill", action="append", default=[], type=parse_kill)
    parser.add_argument("--join", action="append", default=[], type=parse_join)
    for flag, kind, default in (
        ("--noise", float, 0.0),
        ("--seed", int, 0),
        ("--cmd-timeout", float, 1.0),
        ("--startup-timeout", float, 60.0),
        ("--join-lead", int, 0),
        ("--missing-limit", int, 3),
        ("--resend", float, 0.2),
    ):
        parser.add_argument(flag, type=kind, default=default)
    parser.add_argument("--out", default=None)
    parser.add_argument("--record", default=None, help="write the run as MCAP (ROS 2 schemas)")
    parser.add_argument("--quiet", action="store_true")
    parser.add_argument("--orphan-exit", action="store_true")
    parser.add_argument("--secure", default=None, metavar="KEYS")
    parser.add_argument("--foxglove", default=None, metavar="[HOST:]PORT")
    view = None
    try:
        args = parser.parse_args(argv)
        scenario = load(args.scenario, args.overrides)
        _check_args(args, scenario)
        from ..comms.dds import DdsTransport

        session = os.environ.get("BUVC_SESSION")
        roster = range(scenario.robots.n + len(args.join))
        transport = DdsTransport(
            args.domain,
            args.config or None,
            topics=("control", "pose", "cmd"),
            namespace=args.namespace,
            name="buvc-world",
            secure=args.secure,
            roster=roster,
            role="world",
            session=session.encode() if session else None,
        )
        if args.foxglove:  # the live view (docs/robots.md)
            from ..cli.run import open_live_view
            from ..live import parse_address

            view = open_live_view(scenario, parse_address(args.foxglove))
    except SystemExit as e:
        return int(e.code or 0)
    except (BuvcError, OSError, ValueError, DDSException) as e:
        print(f"buvc world: error: {' '.join(str(e).split())}", file=sys.stderr)
        return 2
    _interrupt_on_sigterm()  # stopped from outside, the world still writes its results
    world = World(
        scenario,
        joins=args.join,
        noise=args.noise,
        seed=args.seed,
        join_lead=args.join_lead,
        missing_limit=args.missing_limit,
    )
    parent = os.getppid() if args.orphan_exit else None
    ok, failure = True, None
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
        except KeyboardInterrupt:
            failure = "interrupted"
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
    if failure:
        print(f"buvc world: error: {' '.join(failure.split())}", file=sys.stderr)
        return 1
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


def _interrupt_on_sigterm() -> None:
    """SIGTERM raises KeyboardInterrupt, as Ctrl-C does, so the run so far is saved."""
    import signal

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, interrupt)


def _check_args(args, scenario) -> None:
    """Every option checked like a scenario value (ValueError: one line, exit 2)."""
    import math

    for name, value, lo, strict in (
        ("noise", args.noise, 0.0, False),
        ("cmd-timeout", args.cmd_timeout, 0.0, True),
        ("resend", args.resend, 0.0, True),
        ("startup-timeout", args.startup_timeout, 0.0, True),
    ):
        if not math.isfinite(value) or value < lo or (strict and value == lo):
            raise ValueError(
                f"argument --{name}: must be a finite number "
                f"{'>' if strict else '>='} {lo:g}, got {value}"
            )
    if args.join_lead < 0:
        raise ValueError(f"argument --join-lead: must be >= 0, got {args.join_lead}")
    if args.missing_limit < 1:
        raise ValueError(f"argument --missing-limit: must be >= 1, got {args.missing_limit}")
    total = scenario.robots.n + len(args.join)
    if args.agents is not None and not 1 <= args.agents <= total:
        raise ValueError(f"argument --agents: must be in 1..{total}, got {args.agents}")
    for i, _ in args.kill:
        if i >= total:
            raise ValueError(f"argument --kill: no robot {i} (robots are 0..{total - 1})")
    for (x, y), _ in args.join:
        if not scenario.environment.contains([x], [y])[0]:
            raise ValueError(f"argument --join: ({x:g}, {y:g}) is not in the free space")


if __name__ == "__main__":
    raise SystemExit(main())
