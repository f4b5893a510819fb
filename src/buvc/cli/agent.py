"""``buvc agent --id I SCENARIO``: one robot's agent over Cyclone DDS (for its own computer)."""

from __future__ import annotations

import argparse
import math
import os
import sys

from . import UsageError
from ._common import add_scenario_arguments, load_scenario


def register(subparsers) -> None:
    """Add the ``agent`` command."""
    p = subparsers.add_parser(
        "agent", help="run one robot's agent over DDS (used by buvc swarm, or on a robot)",
        description="Answer the world's poses with safe commands: broadcast this robot's "
        "state, hear the neighbours', compute its own BUVC cell and step. Runs until a "
        "Control 'kill' arrives (or no pose for --idle-timeout seconds).",
    )
    add_scenario_arguments(p)
    p.add_argument("--id", type=int, required=True, metavar="I", help="this robot's id")
    p.add_argument("--domain", type=int, default=None, metavar="D",
                   help="DDS domain id 0..232 (default: $ROS_DOMAIN_ID or 0)")
    p.add_argument("--config", default="local", metavar="local|robots|PATH",
                   help="Cyclone DDS configuration (default local; '' for Cyclone's defaults)")
    p.add_argument("--namespace", default="buvc", help="topic namespace (default buvc)")
    p.add_argument("--radius", type=float, default=None, help="override r_i")
    p.add_argument("--uncertainty", type=float, default=None, help="override lambda_i")
    p.add_argument("--drop", type=float, default=0.0, metavar="P",
                   help="simulate losing each received neighbour state with probability P")
    p.add_argument("--delay", default="0", metavar="S|LO:HI",
                   help="simulate delaying each neighbour state by S seconds of world time")
    p.add_argument("--seed", type=int, default=0, help="seed of the simulated faults")
    p.add_argument("--noise", type=float, default=0.0, metavar="R_U",
                   help="the world's positioning-noise scale (grows neighbours by it)")
    p.add_argument("--timeout", type=float, default=None, metavar="S",
                   help="forget neighbours silent this long (world seconds; default 20 dt)")
    p.add_argument("--state-wait", type=float, default=0.2, metavar="S",
                   help="wall-clock wait for neighbours' states each step (default 0.2)")
    p.add_argument("--idle-timeout", type=float, default=300.0, metavar="S",
                   help="exit after S seconds without a pose (default 300)")
    p.add_argument("--orphan-exit", action="store_true", help="exit when the parent dies")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    from .ros import add_robot_agent_arguments

    add_robot_agent_arguments(p)
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Run the agent until it is told to stop; return the exit status."""
    from ..engine import make_engine
    from ..runtime.agent import AgentSettings, AgentState, FaultyLink, parse_delay, serve
    from ..runtime.inmemory import default_listen_steps

    scenario = load_scenario(args)
    if args.id < 0:
        raise UsageError(f"agent: argument --id: must be >= 0, got {args.id}")
    if args.ros is not None:  # on a robot: its own odom/amcl and cmd_vel topics
        from .ros import run_robot_agent

        return run_robot_agent(args, scenario)
    if not 0.0 <= args.drop <= 1.0:
        raise UsageError(f"agent: argument --drop: must be in [0, 1], got {args.drop}")
    try:
        delay = parse_delay(args.delay)
    except ValueError as e:
        raise UsageError(f"agent: argument --delay: {e}") from None
    domain = args.domain if args.domain is not None else int(os.environ.get("ROS_DOMAIN_ID", 0))
    transport = _transport(domain, args.config or None, args.namespace, args.id)
    engine = make_engine(scenario, "grid")
    state = AgentState.initial(scenario, args.id, args.radius, args.uncertainty)
    listen = default_listen_steps(args.drop, (0, math.ceil(delay[1] / scenario.controller.dt)))
    settings = AgentSettings(timeout=args.timeout, listen_steps=listen, noise=args.noise)
    link = FaultyLink(args.drop, delay, seed=args.seed)
    parent = os.getppid() if args.orphan_exit else None
    with transport:
        if not args.quiet:
            print(f"buvc agent {args.id}: domain {domain}, namespace {args.namespace}",
                  file=sys.stderr, flush=True)
        why = serve(transport, scenario, engine, state, settings, link,
                    state_wait=args.state_wait, idle_timeout=args.idle_timeout,
                    parent_pid=parent)
    if not args.quiet:
        print(f"buvc agent {args.id}: stopped ({why})", file=sys.stderr)
    return 0


def _transport(domain: int, config, namespace: str, robot_id: int):
    """A DDS transport, with DDS problems turned into one-line usage errors."""
    try:
        from cyclonedds.core import DDSException

        from ..comms.dds import DdsTransport
    except ImportError as e:
        raise UsageError(f"agent: Cyclone DDS is not available ({e}); "
                         "pip install 'buvc[dds]'") from None
    try:
        return DdsTransport(domain, config, namespace=namespace, name=f"buvc-agent-{robot_id}")
    except (FileNotFoundError, ValueError, DDSException) as e:
        raise UsageError(f"agent: {e}") from None
