"""``python -m buvc.runtime.world``: the world process of a distributed run, over DDS.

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
    """A ``progress`` callback for :func:`~buvc.runtime.swarm.serve_world`: a line on
    stderr every ``every`` steps."""
    def show(world) -> None:
        if world.step % every == 0 or world.done:
            print(f"buvc world: k={world.step} robots={len(world.live)} "
                  f"target error={world.target_error:.4g}", file=sys.stderr, flush=True)
    return show


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m buvc.runtime.world``: a world process over Cyclone DDS.

    Prints the run's summary as one JSON line on stdout; bad arguments give one error
    line on stderr and exit status 2; agents not discovered in time give status 1.
    """
    from ..config import load
    from ..errors import BuvcError
    from ..result import nan_to_none
    from ..runtime.swarm import serve_world
    from ..runtime.world import World

    parser = argparse.ArgumentParser(prog="python -m buvc.runtime.world",
                                     description="The world of a distributed buvc run.")
    parser.add_argument("scenario")
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    parser.add_argument("--domain", type=int, required=True)
    parser.add_argument("--config", default="local")
    parser.add_argument("--namespace", default="buvc")
    parser.add_argument("--agents", type=int, default=None,
                        help="agent processes to wait for (default: robots + joins)")
    parser.add_argument("--kill", action="append", default=[], type=parse_kill)
    parser.add_argument("--join", action="append", default=[], type=parse_join)
    for flag, kind, default in (("--noise", float, 0.0), ("--seed", int, 0),
                                ("--cmd-timeout", float, 1.0), ("--startup-timeout", float, 60.0),
                                ("--join-lead", int, 0)):
        parser.add_argument(flag, type=kind, default=default)
    parser.add_argument("--out", default=None)
    parser.add_argument("--record", default=None, help="write the run as MCAP (ROS 2 schemas)")
    parser.add_argument("--quiet", action="store_true")
    parser.add_argument("--orphan-exit", action="store_true")
    try:
        args = parser.parse_args(argv)
        scenario = load(args.scenario, args.overrides)
        from ..comms.dds import DdsTransport

        transport = DdsTransport(args.domain, args.config or None,
                                 topics=("control", "pose", "cmd"),
                                 namespace=args.namespace, name="buvc-world")
    except SystemExit as e:
        return int(e.code or 0)
    except (BuvcError, OSError, ValueError) as e:
        print(f"buvc world: error: {' '.join(str(e).split())}", file=sys.stderr)
        return 2
    world = World(scenario, joins=args.join, noise=args.noise, seed=args.seed,
                  join_lead=args.join_lead)
    parent = os.getppid() if args.orphan_exit else None
    with transport:
        ok = serve_world(world, transport, args.kill, agents=args.agents,
                         cmd_timeout=args.cmd_timeout, startup_timeout=args.startup_timeout,
                         progress=None if args.quiet else progress_printer(),
                         parent_pid=parent)
    if not ok:
        print("buvc world: error: agents not discovered within "
              f"{args.startup_timeout:g} s", file=sys.stderr)
        return 1
    result = world.result()
    if args.out:
        result.save(args.out)
    if args.record:
        from ..ros2.recording import record_result

        record_result(args.record, result)
    print(json.dumps(nan_to_none(result.summary())), flush=True)
    return 0
