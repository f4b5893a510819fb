"""``buvc turtlebot --namespace NS``: one simulated TurtleBot3 Burger over Cyclone DDS."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

from . import UsageError
from ._common import add_dds_arguments, domain_from_args, stop_on_signals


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
        "turtlebot", help="a simulated TurtleBot3 Burger (cmd_vel in, odom out) over DDS",
        description="Subscribe /NS/cmd_vel and publish /NS/odom (30 Hz, frame odom from the "
        "power-up pose) with the topics, types and QoS of a real TurtleBot3; a unicycle with "
        "the Burger's limits and accelerations, seeded wheel slip and odometry drift; stops "
        "when commands stop. Ends on SIGINT/SIGTERM or --max-time.",
    )
    p.add_argument("--namespace", required=True, metavar="NS", help="ROS namespace, e.g. tb3_0")
    p.add_argument("--pose", default="0,0,0", metavar="X,Y[,YAW]",
                   help="true start pose in the map frame (m, m, rad; default 0,0,0)")
    p.add_argument("--stamped", action="store_true",
                   help="take cmd_vel as geometry_msgs/TwistStamped (TurtleBot3 on Jazzy)")
    p.add_argument("--amcl", action="store_true",
                   help="also publish /NS/amcl_pose (true pose + noise, 5 Hz, map frame)")
    p.add_argument("--amcl-sigma", type=float, default=0.02, metavar="M",
                   help="standard deviation of the simulated AMCL pose (default 0.02 m)")
    p.add_argument("--seed", type=int, default=0, help="seed of the slip and noise")
    add_dds_arguments(p, "ROS_DOMAIN_ID, else 0")
    p.add_argument("--max-time", type=float, default=None, metavar="S",
                   help="exit after S seconds")
    p.add_argument("--truth", metavar="FILE.json",
                   help="write the true trajectory and the commands received on exit")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from ..ros2.topics import check_namespace
    from ..ros2.turtlebot import serve

    ns = check_namespace(args.namespace)
    if not ns:
        raise UsageError("--namespace: must not be empty")
    pose = parse_pose(args.pose)
    domain = domain_from_args(args)
    should_stop = stop_on_signals()
    summary = serve(ns, pose, domain_id=domain, config="local" if args.local else args.config,
                    seed=args.seed, stamped=args.stamped, amcl=args.amcl,
                    amcl_sigma=args.amcl_sigma, max_time=args.max_time,
                    truth=Path(args.truth) if args.truth else None,
                    should_stop=should_stop)
    print(json.dumps({k: v for k, v in summary.items() if k != "trajectory"}), flush=True)
    return 0
