"""``buvc turtlebot --namespace NS``: one simulated TurtleBot3 Burger over Cyclone DDS."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import TYPE_CHECKING

from . import UsageError
from ._common import add_dds_arguments, domain_from_args, load_scenario, stop_on_signals
from ._options import add_distro_argument
from .ros import secure_from_args

if TYPE_CHECKING:
    from ..ros2.turtlebot import Drift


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
        "power-up pose) with the topics, types and QoS of a real TurtleBot3. It behaves as "
        "the real one: it keeps its last command until the next (no timeout), truncates "
        "commands as turtlebot3_node does (whole cm/s and 0.01 rad/s, toward zero) to the "
        "OpenCR firmware's limits, and its odometry drifts (seeded scale and heading "
        "error); --amcl publishes by nav2's rule. Ends on SIGINT/SIGTERM or --max-time.",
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
        "--brake-after",
        type=float,
        default=None,
        metavar="S",
        help="brake to a stop after S seconds without a command (the old simulated robot: "
        "0.5); default: never, as a real TurtleBot3",
    )
    p.add_argument(
        "--amcl",
        action="store_true",
        help="also publish /NS/amcl_pose (map frame) as nav2's AMCL does: once at the start, "
        "then at a 5 Hz scan only after the odometry moved > 0.25 m on an axis or turned "
        "> 0.2 rad since the last update; the true pose plus a seeded error",
    )
    p.add_argument(
        "--amcl-rate",
        type=float,
        default=None,
        metavar="HZ",
        help="with --amcl: publish at HZ whatever the motion instead (the old simulated AMCL)",
    )
    p.add_argument(
        "--amcl-sigma",
        type=float,
        default=0.02,
        metavar="M",
        help="standard deviation of the AMCL position error per axis (default 0.02 m)",
    )
    p.add_argument(
        "--amcl-sigma-yaw",
        type=float,
        default=0.02,
        metavar="RAD",
        help="standard deviation of the AMCL heading error (default 0.02 rad)",
    )
    p.add_argument(
        "--slip",
        type=float,
        default=0.02,
        metavar="SIGMA",
        help="per-step relative wheel slip (standard deviation, default 0.02)",
    )
    p.add_argument(
        "--odom-scale-error",
        type=float,
        default=0.01,
        metavar="SIGMA",
        help="standard deviation of the robot's seeded constant distance scale error "
        "(default 0.01; drawn once, clipped to 2 sigma)",
    )
    p.add_argument(
        "--odom-heading-error",
        type=float,
        default=0.0005,
        metavar="RAD_S",
        help="standard deviation of the robot's seeded constant heading-rate error while "
        "moving (default 0.0005 rad/s; drawn once, clipped to 2 sigma)",
    )
    p.add_argument(
        "--no-drift",
        action="store_true",
        help="odometry equals the truth: no slip, scale or heading error",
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


def drift_from_args(args: argparse.Namespace) -> Drift:
    """The robot's :class:`~buvc.ros2.turtlebot.Drift` from ``--seed`` and the drift flags."""
    from ..ros2.turtlebot import Drift

    sizes = {
        "--slip": args.slip,
        "--odom-scale-error": args.odom_scale_error,
        "--odom-heading-error": args.odom_heading_error,
        "--amcl-sigma": args.amcl_sigma,
        "--amcl-sigma-yaw": args.amcl_sigma_yaw,
    }
    for flag, value in sizes.items():
        if not (math.isfinite(value) and 0 <= value < 1):
            raise UsageError(f"{flag}: must be in [0, 1), got {value}")
    if args.no_drift:
        return Drift()
    return Drift.seeded(args.seed, args.slip, args.odom_scale_error, args.odom_heading_error)


def run(args: argparse.Namespace) -> int:
    from cyclonedds.core import DDSException

    from ..comms.security import robot_enclave
    from ..ros2.topics import check_namespace
    from ..ros2.turtlebot import serve

    ns = check_namespace(args.namespace)
    if not ns:
        raise UsageError("--namespace: must not be empty")
    pose = start_pose(args)
    drift = drift_from_args(args)
    for name in ("brake_after", "amcl_rate"):
        value = getattr(args, name)
        if value is not None and not (math.isfinite(value) and value > 0):
            raise UsageError(f"--{name.replace('_', '-')}: must be > 0, got {value}")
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
            drift=drift,
            brake_after=args.brake_after,
            distro=args.distro,
            amcl=args.amcl,
            amcl_sigma=args.amcl_sigma,
            amcl_sigma_yaw=args.amcl_sigma_yaw,
            amcl_rate=args.amcl_rate,
            max_time=args.max_time,
            truth=Path(args.truth) if args.truth else None,
            should_stop=should_stop,
        )
    except DDSException as e:  # e.g. a topic the keystore's permissions do not grant
        raise UsageError(f"DDS: {e}") from None
    print(json.dumps({k: v for k, v in summary.items() if k != "trajectory"}), flush=True)
    return 0
