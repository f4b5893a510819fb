"""``buvc swarm SCENARIO``: a distributed run, one DDS process per robot plus a world."""

from __future__ import annotations

import argparse
import json
import math
import os
import secrets
from pathlib import Path

from . import UsageError
from ._common import (
    add_dds_arguments,
    add_foxglove_argument,
    add_record_argument,
    add_scenario_arguments,
    check_record_path,
    load_scenario,
)
from .run import format_summary

SWARM_FILES = ("metrics.json", "summary.md")
"""The files the world of ``buvc swarm --out DIR`` writes into ``DIR``."""


def register(subparsers) -> None:
    """Add the ``swarm`` command."""
    p = subparsers.add_parser(
        "swarm",
        help="run a scenario with one agent process per robot over Cyclone DDS",
        description="Start a world process and one `buvc agent` process per robot, talking "
        "Cyclone DDS, run in lock-step to convergence, stop every process, and print the "
        "same summary as `buvc run`. Times (--kill, --join, --delay) are seconds of the "
        "run's clock (step * dt).",
    )
    add_scenario_arguments(p)
    add_dds_arguments(p, "derived from this process id")
    p.add_argument(
        "--namespace",
        default=None,
        help="topic namespace (default buvc_<pid> with --local, else buvc)",
    )
    p.add_argument(
        "--drop",
        type=float,
        default=0.0,
        metavar="P",
        help="lose each agent-to-agent state with probability P",
    )
    p.add_argument(
        "--delay",
        default="0",
        metavar="S|LO:HI",
        help="delay each agent-to-agent state by S seconds (or uniform in LO:HI)",
    )
    p.add_argument(
        "--kill",
        action="append",
        default=[],
        metavar="I@T",
        help="robot I's agent crashes at time T s (repeatable)",
    )
    p.add_argument(
        "--join",
        action="append",
        default=[],
        metavar="X,Y@T",
        help="a new robot appears at (X, Y) at time T s (repeatable)",
    )
    p.add_argument(
        "--noise",
        type=float,
        default=0.0,
        metavar="R_U",
        help="positioning noise: poses off by up to lambda_i * R_U",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the simulated faults")
    p.add_argument(
        "--timeout",
        type=float,
        default=600.0,
        metavar="S",
        help="wall-clock limit of the run (default 600 s)",
    )
    p.add_argument(
        "--secure",
        metavar="KEYS",
        help="DDS Security with the keystore KEYS (made by `buvc keys KEYS --robots N`)",
    )
    p.add_argument("--out", metavar="DIR", help="write metrics.json and summary.md into DIR")
    p.add_argument(
        "--force",
        action="store_true",
        help="replace the files of an earlier run in DIR (default: refuse)",
    )
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    add_record_argument(p)
    add_foxglove_argument(p)  # the live view, served by the world process
    p.set_defaults(run=run)


def plan_from_args(args: argparse.Namespace):
    """Validate the arguments and build the :class:`~buvc.runtime.swarm.SwarmPlan`."""
    from ..runtime.swarm import SwarmPlan
    from ..runtime.world import require_one_range
    from ._options import parse_delay, parse_join, parse_kill

    scenario = load_scenario(args)
    require_one_range(scenario)
    record = check_record_path(args.record)
    try:
        kills = tuple(parse_kill(k) for k in args.kill)
        joins = tuple(parse_join(j) for j in args.join)
        delay = parse_delay(args.delay)
    except ValueError as e:
        raise UsageError(f"swarm: {e}") from None
    total = scenario.robots.n + len(joins)
    for i, _ in kills:
        if i >= total:
            raise UsageError(f"swarm: argument --kill: no robot {i} (robots are 0..{total - 1})")
    env = scenario.environment
    for (x, y), _ in joins:
        if not env.contains([x], [y])[0]:
            raise UsageError(f"swarm: argument --join: ({x:g}, {y:g}) is not in the free space")
    if not 0.0 <= args.drop <= 1.0:
        raise UsageError(f"swarm: argument --drop: must be in [0, 1], got {args.drop}")
    if args.noise < 0:
        raise UsageError(f"swarm: argument --noise: must be >= 0, got {args.noise}")
    config = "local" if args.local else args.config
    try:
        from ..comms.dds import MAX_DOMAIN_ID, config_xml, pid_domain_id
        from ..comms.dds_config import LOCAL_PARTICIPANTS

        config_xml(config)
    except ImportError as e:
        raise UsageError(
            f"swarm: Cyclone DDS is not available ({e}); pip install 'buvc[dds]'"
        ) from None
    except (FileNotFoundError, ValueError) as e:
        raise UsageError(f"swarm: argument --config: {e}") from None
    if config == "local" and total + 1 > LOCAL_PARTICIPANTS:
        raise UsageError(
            f"swarm: --local runs at most {LOCAL_PARTICIPANTS - 1} agent processes (the "
            f"local Cyclone configuration has {LOCAL_PARTICIPANTS} participant indices, "
            f"one for the world); this run has {total}"
        )
    domain = pid_domain_id() if args.domain is None else args.domain
    if not 0 <= domain <= MAX_DOMAIN_ID:
        raise UsageError(f"swarm: argument --domain: must be in 0..{MAX_DOMAIN_ID}, got {domain}")
    namespace = args.namespace or (f"buvc_{os.getpid()}" if args.local else "buvc")
    secure = None
    if args.secure:
        from ..comms.security import (
            MAX_SECURE_DOMAIN,
            WORLD,
            enclave_dir,
            plugin_dir,
            robot_enclave,
        )

        if domain > MAX_SECURE_DOMAIN:
            raise UsageError(f"swarm: argument --domain: a secure domain is 0..{MAX_SECURE_DOMAIN}")
        for name in (WORLD, *(robot_enclave(i) for i in range(scenario.robots.n + len(joins)))):
            enclave_dir(args.secure, name)  # SecurityError: one line, exit 2
        plugin_dir()
        secure = str(Path(args.secure).resolve())
    from ..runtime.inmemory import default_listen_steps

    lead = default_listen_steps(args.drop, (0, math.ceil(delay[1] / scenario.controller.dt)))
    if not math.isfinite(args.timeout) or args.timeout <= 0:
        raise UsageError(
            f"swarm: argument --timeout: must be a finite number > 0, got {args.timeout}"
        )
    if args.out:  # as `buvc run --out`: checked (and created) before any process starts
        from ..outputs import prepare_folder
        from .run import RUN_FILES

        prepare_folder(args.out, RUN_FILES, force=args.force)
    source = args.scenario
    if Path(source).exists():
        source = str(Path(source).resolve())
    return SwarmPlan(
        scenario=source,
        robots=scenario.robots.n,
        overrides=tuple(args.overrides),
        kills=kills,
        joins=joins,
        domain=domain,
        config=config,
        namespace=namespace,
        drop=args.drop,
        delay=delay,
        noise=args.noise,
        seed=args.seed,
        out=str(Path(args.out).resolve()) if args.out else None,
        quiet=args.quiet or args.json,
        join_lead=lead,
        secure=secure,
        session=secrets.token_hex(16),
        record=str(record.resolve()) if record else None,
        foxglove="{}:{}".format(*args.foxglove) if args.foxglove else None,
    )


def run(args: argparse.Namespace) -> int:
    """Run the swarm, print the summary; return the exit status."""
    from ..runtime.swarm import run_swarm

    plan = plan_from_args(args)
    summary = run_swarm(plan, timeout=args.timeout)
    if plan.out:  # --force: no file of an earlier run stays beside this one's
        from ..outputs import remove_stale
        from .run import RUN_FILES

        remove_stale(plan.out, set(RUN_FILES) - set(SWARM_FILES))
    if args.json:
        print(json.dumps(summary))
        return 0
    print(format_summary(summary))
    for event in summary.get("events", []):
        print(f"event: {event}")
    if plan.out:
        for name in SWARM_FILES:
            print(f"wrote {Path(plan.out) / name}")
    return 0
