"""``buvc turtlebot --namespace NS``: one simulated TurtleBot3 Burger over Cyclone DDS."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from . import UsageError
from ._common import add_dds_arguments, domain_from_args, load_scenario, stop_on_signals
from ._options import add_distro_argument
from .ros import secure_from_args


def parse_pose(text: str) -> tuple[float, float, float]:
    """``X,Y[,YAW]`` as three finite numbers (yaw 0 if omitted)."""
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise UsageError(f"--pose: expected X,Y[,YAW] numbers, got {text!r}") from None
    if len(values) not in (2, 3) or not all(math.isfinite(v) for v in values):
        raise UsageError(f"--pose: expected X,Y[,YAW] finite numbers, got {text!r}")
    return (values[0], values[1], values[2] if len(values) == 3 else 0.0)


def register(subparsers) -> None:
    """Add the ``turtlebot`` command."""
    p = subparsers.add_parser(
        "turtlebot",
        help="a simulated TurtleBot3 Burger (cmd_vel in, odom out) over DDS",
        description="Subscribe /NS/cmd_vel and publish /NS/odom (30 Hz, frame odom from the "
        "power-up pose) with the topics, types and QoS of a real TurtleBot3; a unicycle with "
        "the Burger's limits and accelerations, seeded wheel slip and odometry drift; stops "
        "when commands stop. Ends on SIGINT/SIGTERM or --max-time.",
    )
    p.add_argument("--namespace", required=True, metavar="NS", help="ROS namespace, e.g. tb3_0")
    p.add_argument(
        "--pose",
        default=None,
        metavar="X,Y[,YAW]",
        help="true start pose in the map frame (m, m, rad; default 0,0,0)",
    )
    p.add_argument(
        "--scenario",
        default=None,
        metavar="SCENARIO",
        help="instead of --pose: start at robot --id's position and heading in "
        "SCENARIO (with its --set overrides)",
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
        "--id",
        type=int,
        default=0,
        metavar="I",
        help="the robot's index in --scenario, and its enclave robot_I with --secure (default 0)",
    )
    p.add_argument(
        "--secure",
        metavar="KEYS",
        default=None,
        help="DDS Security as the keystore's enclave robot_I (`buvc keys`)",
    )
    p.add_argument(
        "--stamped",
        action="store_true",
        help="take cmd_vel as geometry_msgs/TwistStamped (TurtleBot3 on Jazzy)",
    )
    p.add_argument(
        "--amcl",
        action="store_true",
        help="also publish /NS/amcl_pose (true pose + noise, 5 Hz, map frame)",
    )
    p.add_argument(
        "--amcl-sigma",
        type=float,
        default=0.02,
        metavar="M",
        help="standard deviation of the simulated AMCL pose (default 0.02 m)",
    )
    p.add_argument("--seed", type=int, default=0, help="seed of the slip and noise")
    add_dds_arguments(p, "ROS_DOMAIN_ID, else 0")
    add_distro_argument(p)
    p.add_argument("--max-time", type=float, default=None, metavar="S", help="exit after S seconds")
    p.add_argument(
        "--truth",
        metavar="FILE.json",
        help="write the true trajectory and the commands received on exit",
    )
    p.set_defaults(run=run)


def start_pose(args: argparse.Namespace) -> tuple[float, float, float]:
    """``--pose``, or robot ``--id``'s start in ``--scenario`` (position and heading)."""
    if args.id < 0:
        raise UsageError(f"--id: must be >= 0, got {args.id}")
    if args.scenario is None:
        if args.overrides:
            raise UsageError("--set needs --scenario")
        return parse_pose(args.pose or "0,0,0")
    if args.pose is not None:
        raise UsageError("--pose and --scenario: give one of them")
    robots = load_scenario(args).robots
    if args.id >= robots.n:
        raise UsageError(f"--id {args.id}: the scenario has {robots.n} robots")
    x, y = robots.positions[args.id]
    return (float(x), float(y), float(robots.start_headings()[args.id]))


def run(args: argparse.Namespace) -> int:
    from cyclonedds.core import DDSException

    from ..comms.security import robot_enclave
    from ..ros2.topics import check_namespace
    from ..ros2.turtlebot import serve

    ns = check_namespace(args.namespace)
    if not ns:
        raise UsageError("--namespace: must not be empty")
    pose = start_pose(args)
    domain = domain_from_args(args)
    secure = secure_from_args(args, robot_enclave(args.id))
    should_stop = stop_on_signals()
    try:
        summary = serve(
            ns,
            pose,
            domain_id=domain,
            config="local" if args.local else args.config,
            secure=secure,
            enclave=robot_enclave(args.id),
            seed=args.seed,
            stamped=args.stamped,
            distro=args.distro,
            amcl=args.amcl,
            amcl_sigma=args.amcl_sigma,
            max_time=args.max_time,
            truth=Path(args.truth) if args.truth else None,
            should_stop=should_stop,
        )
    except DDSException as e:  # e.g. a topic the keystore's permissions do not grant
        raise UsageError(f"DDS: {e}") from None
    print(json.dumps({k: v for k, v in summary.items() if k != "trajectory"}), flush=True)
    return 0
