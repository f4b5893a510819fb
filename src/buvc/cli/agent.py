"""``buvc agent --id I SCENARIO``: one robot's agent over Cyclone DDS (for its own computer)."""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
from dataclasses import replace

from . import UsageError
from ._common import add_scenario_arguments, load_scenario


def register(subparsers) -> None:
    """Add the ``agent`` command."""
    p = subparsers.add_parser(
        "agent",
        help="run one robot's agent over DDS (used by buvc swarm, or on a robot)",
        description="Answer the world's poses with safe commands: broadcast this robot's "
        "state, hear the neighbours', compute its own BUVC cell and step. Runs until a "
        "Control 'kill' arrives, or its world is gone (--world-grace), or no pose came "
        "for --idle-timeout seconds.",
    )
    add_scenario_arguments(p)
    p.add_argument("--id", type=int, required=True, metavar="I", help="this robot's id")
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
    p.add_argument("--radius", type=float, default=None, help="override r_i")
    p.add_argument("--uncertainty", type=float, default=None, help="override lambda_i")
    p.add_argument(
        "--drop",
        type=float,
        default=0.0,
        metavar="P",
        help="simulate losing each received neighbour state with probability P",
    )
    p.add_argument(
        "--delay",
        default="0",
        metavar="S|LO:HI",
        help="simulate delaying each neighbour state by S seconds of world time",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the simulated faults")
    p.add_argument(
        "--noise",
        type=float,
        default=0.0,
        metavar="R_U",
        help="the world's positioning-noise scale (grows neighbours by it)",
    )
    p.add_argument(
        "--timeout",
        type=float,
        default=None,
        metavar="S",
        help="forget neighbours silent this long (world seconds; default 20 dt)",
    )
    p.add_argument(
        "--state-wait",
        type=float,
        default=0.2,
        metavar="S",
        help="wall-clock wait for neighbours' states each step (default 0.2)",
    )
    p.add_argument(
        "--idle-timeout",
        type=float,
        default=300.0,
        metavar="S",
        help="exit after S seconds without any pose (default 300)",
    )
    p.add_argument(
        "--world-grace",
        type=float,
        default=1.5,
        metavar="S",
        help="exit when DDS has matched no writer of our poses (the world) for S seconds, "
        "once it had one (default 1.5; a killed world is unmatched when its 3 s lease "
        "runs out)",
    )
    p.add_argument(
        "--world-timeout",
        type=float,
        default=30.0,
        metavar="S",
        help="fallback: exit S seconds after the last pose, even if the world still "
        "seems matched (default 30)",
    )
    p.add_argument(
        "--roster",
        type=int,
        default=None,
        metavar="N",
        help="robots in the run, joiners included (default: the scenario's team)",
    )
    p.add_argument(
        "--secure",
        default=None,
        metavar="DIR",
        help="use DDS Security with the keystore DIR (made by `buvc keys`)",
    )
    p.add_argument("--orphan-exit", action="store_true", help="exit when the parent dies")
    p.add_argument("--quiet", action="store_true", help="print nothing on success")
    from .ros import add_robot_agent_arguments

    add_robot_agent_arguments(p)
    p.set_defaults(run=run)


def _check(
    name: str, value: float | None, lo: float, hi: float = math.inf, open_lo: bool = False
) -> None:
    """Reject a numeric option like a scenario value: finite and within [lo, hi]."""
    if value is None:
        return
    ok = math.isfinite(value) and (value > lo if open_lo else value >= lo) and value <= hi
    if not ok:
        bound = f"> {lo:g}" if open_lo else f">= {lo:g}"
        rng = f"{bound} and <= {hi:g}" if math.isfinite(hi) else bound
        raise UsageError(f"agent: argument --{name}: must be a finite number {rng}, got {value}")


def run(args: argparse.Namespace) -> int:
    """Run the agent until it is told to stop; return the exit status."""
    from buvc.engines.protocol import make_engine

    from ..comms.tiles import scenario_tiling
    from ..runtime.agent import AgentSettings, AgentState
    from ..runtime.agent_loop import AgentReport, FaultyLink, serve
    from ..runtime.inmemory import default_listen_steps
    from ..runtime.validate import Limits
    from ._options import parse_delay

    scenario = load_scenario(args)
    team = scenario.robots.n
    roster = team if args.roster is None else args.roster
    if roster < team:
        raise UsageError(
            f"agent: argument --roster: must be >= the team's {team} robots, got {roster}"
        )
    if not 0 <= args.id < roster:
        raise UsageError(f"agent: argument --id: must be in 0..{roster - 1}, got {args.id}")
    _check("drop", args.drop, 0.0, 1.0)
    _check("radius", args.radius, 0.0, open_lo=True)
    _check("uncertainty", args.uncertainty, 0.0, 1.0)
    _check("noise", args.noise, 0.0)
    _check("timeout", args.timeout, 0.0, open_lo=True)
    _check("state-wait", args.state_wait, 0.0, 60.0)
    _check("idle-timeout", args.idle_timeout, 0.0, open_lo=True)
    _check("world-timeout", args.world_timeout, 0.0, open_lo=True)
    _check("world-grace", args.world_grace, 0.0, open_lo=True)
    if args.id < team:
        for name, given, declared in (
            ("radius", args.radius, scenario.robots.radii[args.id]),
            ("uncertainty", args.uncertainty, scenario.robots.uncertainties[args.id]),
        ):
            if given is not None and given != float(declared):
                raise UsageError(
                    f"agent: argument --{name}: robot {args.id} is declared with "
                    f"{float(declared):g} by the scenario (its neighbours would "
                    f"reject {given:g}); an override is only for joiners"
                )
    if args.ros is not None:  # on a robot: its own odom/amcl and cmd_vel topics
        from .ros import run_robot_agent

        return run_robot_agent(args, scenario)
    try:
        delay = parse_delay(args.delay)
    except ValueError as e:
        raise UsageError(f"agent: argument --delay: {e}") from None
    domain = args.domain if args.domain is not None else _env_domain()
    session = os.environ.get("BUVC_SESSION")
    transport = _transport(
        domain,
        args.config or None,
        args.namespace,
        args.id,
        secure=args.secure,
        roster=range(roster),
        session=session.encode() if session else None,
        tiling=scenario_tiling(scenario, args.noise),
    )
    if args.id < team:  # its tiles' endpoints, matched while the world starts
        transport.place(tuple(float(v) for v in scenario.robots.positions[args.id]))
    engine = make_engine(scenario, "grid")
    state = AgentState.initial(scenario, args.id, args.radius, args.uncertainty)
    listen = default_listen_steps(args.drop, (0, math.ceil(delay[1] / scenario.controller.dt)))
    settings = AgentSettings(timeout=args.timeout, listen_steps=listen, noise=args.noise)
    link = FaultyLink(args.drop, delay, seed=args.seed)
    parent = os.getppid() if args.orphan_exit else None
    limits = Limits.from_scenario(scenario, joiners=roster - team)
    if args.noise > 0:  # the world's noise moves a reported position by up to 2 lambda R_u
        lam = float(max(scenario.robots.uncertainties, default=0.0))
        limits = replace(limits, jump=max(limits.jump, 2.0 * args.noise * lam + 1e-6))
    report = AgentReport()
    with transport:
        if not args.quiet:
            print(
                f"buvc agent {args.id}: domain {domain}, namespace {args.namespace}",
                file=sys.stderr,
                flush=True,
            )
        try:
            serve(
                transport,
                scenario,
                engine,
                state,
                settings,
                link,
                state_wait=args.state_wait,
                idle_timeout=args.idle_timeout,
                parent_pid=parent,
                limits=limits,
                world_timeout=args.world_timeout,
                world_grace=args.world_grace,
                report=report,
                tiling=getattr(transport, "tiling", None),
            )
        except KeyboardInterrupt:
            report.why = "interrupted"
        tiles = getattr(transport, "tile_counts", None)  # before the transport closes
    out = report.as_dict(args.id)
    if tiles:
        out.update(tiles)  # far: states taken from outside the tiles read (none expected)
    out["rejected"] = {
        **out["rejected"],
        **{f"transport_{k}": v for k, v in transport.rejections.items()},
    }
    print(json.dumps(out), flush=True)
    if not args.quiet:
        print(f"buvc agent {args.id}: stopped ({report.why})", file=sys.stderr)
    return 0


def _env_domain() -> int:
    text = os.environ.get("ROS_DOMAIN_ID", "0")
    try:
        return int(text)
    except ValueError:
        raise UsageError(f"agent: ROS_DOMAIN_ID must be an integer, got {text!r}") from None


def _transport(
    domain: int,
    config,
    namespace: str,
    robot_id: int,
    *,
    secure=None,
    roster=(),
    session=None,
    tiling=None,
):
    """A DDS transport, with DDS problems turned into one-line usage errors."""
    try:
        from cyclonedds.core import DDSException

        from ..comms.dds import DdsTransport
        from ..errors import BuvcError
    except ImportError as e:
        raise UsageError(
            f"agent: Cyclone DDS is not available ({e}); pip install 'buvc[dds]'"
        ) from None
    except RuntimeError as e:
        # A signal while cyclonedds loads its library comes out wrapped in RuntimeError.
        cause = e.__cause__ or e.__context__
        if isinstance(cause, KeyboardInterrupt):
            raise cause from None
        raise
    try:
        return DdsTransport(
            domain,
            config,
            namespace=namespace,
            name=f"buvc-agent-{robot_id}",
            secure=secure,
            robot_id=robot_id,
            roster=roster,
            session=session,
            role="agent",
            tiling=tiling,
        )
    except (FileNotFoundError, ValueError, DDSException, BuvcError) as e:
        raise UsageError(f"agent: {e}") from None
