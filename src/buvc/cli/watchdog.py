"""``buvc watchdog NS``: on a robot, the only writer of ``/NS/cmd_vel`` (zero on silence)."""

from __future__ import annotations

import argparse
import json
import math
import sys

from . import UsageError
from ._common import add_dds_arguments, domain_from_args, load_scenario, stop_on_signals
from ._options import add_distro_argument
from .ros import secure_from_args


def register(subparsers) -> None:
    """Add the ``watchdog`` command."""
    p = subparsers.add_parser(
        "watchdog",
        help="on a robot: relay /NS/buvc/cmd_vel to /NS/cmd_vel, zero when commands stop",
        description="Run on each robot as the only writer of /NS/cmd_vel. It reads the "
        "commands of `buvc ros --watchdog` or `buvc agent --ros NS --watchdog` from "
        "/NS/buvc/cmd_vel (geometry_msgs/TwistStamped), clamps them to the robot's limits "
        "and writes /NS/cmd_vel at 20 Hz: the latest command while it is fresh (arrived "
        "within --timeout), else zero. It writes zero on SIGINT, SIGTERM and any error. "
        "Another writer on /NS/cmd_vel is an intrusion: zero, one line, exit status 3. "
        "A JSON summary on exit (commands relayed, zeros written, timeouts).",
    )
    p.add_argument("namespace", metavar="NS", help="the robot's ROS namespace, e.g. tb3_0")
    p.add_argument(
        "--timeout",
        type=float,
        default=0.3,
        metavar="S",
        help="a command is fresh for S seconds after it arrived (default 0.3)",
    )
    p.add_argument(
        "--stamped",
        action="store_true",
        help="the robot takes cmd_vel as geometry_msgs/TwistStamped (TurtleBot3 on Jazzy)",
    )
    p.add_argument(
        "--scenario",
        default=None,
        metavar="SCENARIO",
        help="the limits from SCENARIO's controller.max_speed and max_turn_rate",
    )
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a value of --scenario (as for `buvc run`)",
    )
    p.add_argument(
        "--max-speed",
        type=float,
        default=None,
        metavar="M_S",
        help="the robot's speed limit (default 0.22, a Burger's; or --scenario's)",
    )
    p.add_argument(
        "--max-turn-rate",
        type=float,
        default=None,
        metavar="RAD_S",
        help="the robot's turn-rate limit (default 2.84, a Burger's; or --scenario's)",
    )
    p.add_argument(
        "--max-skew",
        type=float,
        default=1.0,
        metavar="S",
        help="a command stamped further than S seconds from this clock is not fresh "
        "(default 1; the robots' clocks must agree, e.g. NTP)",
    )
    p.add_argument(
        "--id",
        type=int,
        default=0,
        metavar="I",
        help="with --secure: the robot's enclave robot_I (default 0)",
    )
    p.add_argument(
        "--secure",
        metavar="KEYS",
        default=None,
        help="DDS Security as the keystore's enclave robot_I (`buvc keys`)",
    )
    add_dds_arguments(p, "ROS_DOMAIN_ID, else 0")
    add_distro_argument(p)
    p.add_argument("--max-time", type=float, default=None, metavar="S", help="exit after S seconds")
    p.set_defaults(run=run)


def limits_from_args(args: argparse.Namespace):
    """The :class:`~buvc.ros2.watchdog.Limits`: flags, else ``--scenario``'s, else a Burger's."""
    from ..ros2.watchdog import Limits

    if args.overrides and args.scenario is None:
        raise UsageError("--set needs --scenario")
    base = Limits()
    if args.scenario is not None:
        controller = load_scenario(args).controller
        base = Limits(float(controller.max_speed), float(controller.max_turn_rate))
    speed = base.max_speed if args.max_speed is None else args.max_speed
    turn = base.max_turn_rate if args.max_turn_rate is None else args.max_turn_rate
    for flag, value in (("--max-speed", speed), ("--max-turn-rate", turn)):
        if not (math.isfinite(value) and value > 0):
            raise UsageError(f"{flag}: must be a finite number > 0, got {value}")
    return Limits(speed, turn)


def run(args: argparse.Namespace) -> int:
    from cyclonedds.core import DDSException

    from ..comms.security import robot_enclave
    from ..ros2 import watchdog
    from ..ros2.topics import check_namespace

    ns = check_namespace(args.namespace)
    if not ns:
        raise UsageError("NS: must not be empty")
    for flag, value in (("--timeout", args.timeout), ("--max-skew", args.max_skew)):
        if not (math.isfinite(value) and value > 0):
            raise UsageError(f"{flag}: must be a finite number > 0, got {value}")
    if args.id < 0:
        raise UsageError(f"--id: must be >= 0, got {args.id}")
    limits = limits_from_args(args)
    domain = domain_from_args(args)
    secure = secure_from_args(args, robot_enclave(args.id))
    should_stop = stop_on_signals()

    def log(line: str) -> None:
        print(f"buvc watchdog {ns}: {line}", file=sys.stderr, flush=True)

    try:
        summary = watchdog.run(
            ns,
            domain_id=domain,
            config="local" if args.local else args.config,
            secure=secure,
            enclave=robot_enclave(args.id),
            stamped=args.stamped,
            timeout=args.timeout,
            limits=limits,
            max_skew=args.max_skew,
            max_time=args.max_time,
            should_stop=should_stop,
            log=log,
            distro=args.distro,
        )
    except watchdog.Intrusion as e:
        print(f"buvc: error: watchdog: {e}", file=sys.stderr, flush=True)
        print(json.dumps({"namespace": ns, "intrusion": e.topic, **e.summary}), flush=True)
        return watchdog.EXIT_INTRUSION
    except DDSException as e:  # e.g. a topic the keystore's permissions do not grant
        raise UsageError(f"DDS: {e}") from None
    print(json.dumps({"namespace": ns, **summary}), flush=True)
    return 0
