"""``buvc ros SCENARIO --robots NS,...``: the paper's control terminal over ROS 2 topics."""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

from . import UsageError
from ._common import (
    add_dds_arguments,
    add_foxglove_argument,
    add_record_argument,
    add_scenario_arguments,
    check_record_path,
    domain_from_args,
    load_scenario,
    stop_on_signals,
)
from ._options import add_distro_argument
from .run import format_summary


def register(subparsers) -> None:
    """Add the ``ros`` command."""
    p = subparsers.add_parser(
        "ros",
        help="drive real (or simulated) TurtleBot3s over ROS 2 topics",
        description="Subscribe each robot's pose (/NS/odom or /NS/amcl_pose), run the same "
        "iteration as `buvc run` (cells, targets, safe steps, stop rule) at --rate, and "
        "publish unicycle commands within the TurtleBot3 Burger's limits on /NS/cmd_vel, "
        "plus the cells (/buvc/cells, MarkerArray) and poses (/buvc/poses, PoseArray). "
        "Robot i of the scenario is namespace NS_i. Every robot is sent zero velocity on "
        "convergence, Ctrl-C, --max-time or any error. See docs/robots.md.",
    )
    add_scenario_arguments(p)
    p.add_argument(
        "--robots",
        required=True,
        metavar="NS[,NS...]",
        help="the robots' ROS namespaces, in scenario order (e.g. tb3_0,tb3_1)",
    )
    p.add_argument(
        "--pose",
        choices=("odom", "amcl"),
        default="odom",
        help="pose source: /NS/odom placed at the scenario start (default), or "
        "/NS/amcl_pose in the map frame with lambda from its covariance",
    )
    p.add_argument(
        "--stamped",
        action="store_true",
        help="publish cmd_vel as geometry_msgs/TwistStamped (TurtleBot3 on Jazzy)",
    )
    p.add_argument(
        "--watchdog",
        action="store_true",
        help="command each robot through its `buvc watchdog NS` (/NS/buvc/cmd_vel); "
        "refuse to start while a robot has none (docs/robots.md)",
    )
    p.add_argument(
        "--rate", type=float, default=10.0, metavar="HZ", help="control rate (default 10 Hz)"
    )
    p.add_argument(
        "--max-time",
        type=float,
        default=None,
        metavar="S",
        help="stop (all robots to zero) after S seconds",
    )
    p.add_argument(
        "--pose-timeout",
        type=float,
        default=1.0,
        metavar="S",
        help="a robot not heard for S s is sent zero and avoided (default 1)",
    )
    p.add_argument(
        "--odom-drift",
        type=float,
        default=None,
        metavar="F",
        help="odometry error bound as a fraction of the distance driven (default "
        "0.05): each robot is planned with its radius grown by 0.01 m + F * path",
    )
    p.add_argument(
        "--startup-timeout",
        type=float,
        default=30.0,
        metavar="S",
        help="wait at most S s for every robot's first pose (default 30)",
    )
    add_dds_arguments(p, "ROS_DOMAIN_ID, else 0")
    add_distro_argument(p)
    p.add_argument(
        "--secure",
        metavar="KEYS",
        default=None,
        help="DDS Security as the keystore's world enclave (`buvc keys KEYS "
        "--robots N --ros NS,...`; docs/robots.md)",
    )
    p.add_argument("--out", metavar="DIR", help="write metrics.json and summary.md into DIR")
    add_record_argument(p)
    add_foxglove_argument(p)
    p.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    p.set_defaults(run=run)


def _positive(value: float | None, flag: str) -> None:
    if value is not None and not (math.isfinite(value) and value > 0):
        raise UsageError(f"{flag}: must be a finite number > 0, got {value}")


def settings_from_args(args: argparse.Namespace, n: int):
    """The :class:`~buvc.ros2.bridge.BridgeSettings` of the arguments."""
    from ..ros2.bridge import BridgeError, BridgeSettings
    from ..ros2.topics import NamespaceError, check_namespace

    for value, flag in (
        (args.rate, "--rate"),
        (args.max_time, "--max-time"),
        (args.pose_timeout, "--pose-timeout"),
        (args.startup_timeout, "--startup-timeout"),
    ):
        _positive(value, flag)
    try:
        names = tuple(check_namespace(ns) for ns in args.robots.split(","))
    except NamespaceError as e:
        raise UsageError(f"--robots: {e}") from None
    if args.odom_drift is not None and not (
        math.isfinite(args.odom_drift) and 0 <= args.odom_drift <= 1
    ):
        raise UsageError(f"--odom-drift: must be in [0, 1], got {args.odom_drift}")
    if any(not ns for ns in names):
        raise UsageError("--robots: empty namespace")
    if len(names) != n:
        raise UsageError(f"--robots: {len(names)} namespaces for the scenario's {n} robots")
    try:
        extra = {} if args.odom_drift is None else {"odom_drift": args.odom_drift}
        return BridgeSettings(
            names,
            pose=args.pose,
            stamped=args.stamped,
            watchdog=args.watchdog,
            rate=args.rate,
            max_time=args.max_time,
            pose_timeout=args.pose_timeout,
            startup_timeout=args.startup_timeout,
            **extra,
        )
    except BridgeError as e:
        raise UsageError(str(e)) from None


def secure_from_args(args: argparse.Namespace, enclave: str = "world") -> str | None:
    """``--secure KEYS``, checked before any DDS entity exists: the enclave's files, the
    security plugins and a secure domain id (one error line each)."""
    if args.secure is None:
        return None
    from ..comms.security import MAX_SECURE_DOMAIN, enclave_dir, plugin_dir

    enclave_dir(args.secure, enclave)  # SecurityError: one line, exit 2
    plugin_dir()
    if domain_from_args(args) > MAX_SECURE_DOMAIN:
        raise UsageError(f"--domain: a secure domain is 0..{MAX_SECURE_DOMAIN}")
    return str(Path(args.secure).resolve())


def run(args: argparse.Namespace) -> int:
    from cyclonedds.core import DDSException

    from ..ros2.bridge import Bridge
    from ..ros2.node import RosNode
    from ..ros2.recording import McapRecorder

    scenario = load_scenario(args)
    settings = settings_from_args(args, scenario.robots.n)
    secure = secure_from_args(args)
    record = check_record_path(args.record)
    domain = domain_from_args(args)
    out = Path(args.out) if args.out else None

    should_stop = stop_on_signals()  # the loop ends at its next iteration, robots to zero
    from .run import open_live_view

    frames = [f"{ns}/base_footprint" for ns in settings.namespaces]  # as --record's /tf
    view = open_live_view(scenario, args.foxglove, frames=frames)
    recorder = McapRecorder(record, distro=args.distro) if record is not None else None
    result, bridge = None, None
    try:
        with RosNode(
            domain,
            "local" if args.local else args.config,
            name="buvc-ros",
            secure=secure,
            distro=args.distro,
            node="/buvc_terminal",
        ) as node:
            observe = None if view is None else view.observe
            bridge = Bridge(scenario, settings, node, recorder=recorder, observe=observe)
            try:
                result = bridge.run(should_stop)
            except KeyboardInterrupt:  # interrupted while waiting for the robots
                return 130
    except DDSException as e:
        raise UsageError(f"DDS: {e}") from None
    finally:
        if view is not None:
            view.close()
        if recorder is not None:
            if result is not None:
                recorder.attach(
                    "metrics.json",
                    json.dumps(_metrics(result, bridge)).encode(),
                    "application/json",
                    time.time(),
                )
            recorder.close()
    status = 130 if bridge.reason == "interrupted" else 0
    summary = {
        **result.summary(),
        "robots": list(settings.namespaces),
        "stop": bridge.reason,
        "rejected_poses": bridge.rejected,
        "held": bridge.held.tolist(),
        "guard": bridge.guard,
        "events": bridge.events,
        "seconds": round(bridge.times[-1], 3),
    }
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        (out / "metrics.json").write_text(json.dumps(_metrics(result, bridge)))
        from buvc.core.result import summary_markdown

        (out / "summary.md").write_text(summary_markdown(result))
    if args.json:
        print(json.dumps(summary))
    else:
        print(format_summary(summary))
        print(f"{'stop:':<24}{summary['stop']}")
        print(f"{'robots:':<24}{','.join(summary['robots'])}")
        for event in summary["events"]:
            print(f"event: {event}")
        if out is not None:
            print(f"wrote {out / 'metrics.json'}")
        if record is not None:
            print(f"wrote {record}")
    return status


def _metrics(result, bridge) -> dict:
    """``metrics.json``: the ``buvc run`` layout plus the wall-clock time of each iteration."""
    m = result.metrics()
    m["series"]["time"] = [round(t, 4) for t in bridge.times]
    m["ros"] = {
        "robots": list(bridge.settings.namespaces),
        "pose": bridge.settings.pose,
        "rate": bridge.settings.rate,
        "rejected_poses": bridge.rejected,
        "held": bridge.held.tolist(),
        "events": bridge.events,
    }
    return m


# -- buvc agent --ros NS: one robot's decentralised agent on its own topics -------------


def add_robot_agent_arguments(p: argparse.ArgumentParser) -> None:
    """``buvc agent``'s options for running on a robot's own ROS 2 topics."""
    g = p.add_argument_group("on a robot (docs/robots.md)")
    g.add_argument(
        "--ros",
        metavar="NS",
        default=None,
        help="run on ROS namespace NS: pose from /NS/odom or /NS/amcl_pose, "
        "commands on /NS/cmd_vel, neighbours over the state topic",
    )
    g.add_argument(
        "--pose",
        choices=("odom", "amcl"),
        default="odom",
        help="pose source with --ros (default odom)",
    )
    g.add_argument("--stamped", action="store_true", help="cmd_vel as TwistStamped")
    add_distro_argument(g)
    g.add_argument(
        "--watchdog",
        action="store_true",
        help="with --ros: command the robot through its `buvc watchdog NS` "
        "(/NS/buvc/cmd_vel); refuse to start without one",
    )
    g.add_argument(
        "--rate",
        type=float,
        default=10.0,
        metavar="HZ",
        help="control rate with --ros (default 10)",
    )
    g.add_argument(
        "--heading",
        type=float,
        default=None,
        metavar="RAD",
        help="start heading in the map frame with --ros (default: the scenario's "
        "robots[i].heading, else 0)",
    )
    g.add_argument(
        "--max-time",
        type=float,
        default=None,
        metavar="S",
        help="with --ros: stop (robot to zero) after S seconds",
    )


def run_robot_agent(args: argparse.Namespace, scenario) -> int:
    """``buvc agent --ros NS``: until Ctrl-C/SIGTERM or --max-time; prints a JSON line."""
    from cyclonedds.core import DDSException

    from ..comms.dds import DdsTransport
    from ..comms.security import robot_enclave
    from ..errors import BuvcError
    from ..ros2.bridge import BridgeError, BridgeSettings
    from ..ros2.node import RosNode
    from ..ros2.robot_agent import serve_robot
    from ..ros2.topics import NamespaceError, check_namespace

    if args.id >= scenario.robots.n:
        raise UsageError(f"agent: --id {args.id}: the scenario has {scenario.robots.n} robots")
    for value, flag in ((args.rate, "--rate"), (args.max_time, "--max-time")):
        _positive(value, flag)
    try:
        ns = check_namespace(args.ros)
        settings = BridgeSettings(
            (ns,),
            pose=args.pose,
            stamped=args.stamped,
            rate=args.rate,
            max_time=args.max_time,
            watchdog=args.watchdog,
        )
    except (NamespaceError, BridgeError) as e:
        raise UsageError(f"agent: --ros: {e}") from None
    if not ns:
        raise UsageError("agent: --ros: empty namespace")
    enclave = robot_enclave(args.id)
    secure = secure_from_args(args, enclave)  # robot I's identity, from `buvc keys --ros`
    domain = domain_from_args(args)
    should_stop = stop_on_signals()
    p = scenario.robots.positions[args.id]
    heading = (
        float(scenario.robots.start_headings()[args.id]) if args.heading is None else args.heading
    )
    config = args.config or None
    try:
        with (
            RosNode(
                domain,
                config,
                name=f"buvc-agent-{ns}",
                secure=secure,
                enclave=enclave,
                distro=args.distro,
                node=f"/{ns}/buvc_agent",
            ) as node,
            DdsTransport(
                domain,
                config,
                topics=("state",),
                namespace=args.namespace,
                name=f"buvc-agent-{args.id}",
                # secure: its own state out, the team's in, on the per-robot topics
                secure=secure,
                robot_id=args.id if secure else None,
                roster=range(scenario.robots.n) if secure else (),
                role="agent" if secure else None,
            ) as transport,
        ):
            summary = serve_robot(
                scenario,
                args.id,
                ns,
                node,
                transport,
                settings,
                should_stop=should_stop,
                start=(float(p[0]), float(p[1]), heading),
            )
    except (DDSException, FileNotFoundError, ValueError, BuvcError) as e:
        why = ""
        if secure and "NOT_ALLOWED_BY_SECURITY" in str(e):
            why = (
                f" ({enclave}'s permissions grant the ROS topics of the namespace that "
                f"`buvc keys --ros` gave it, not /{ns}'s)"
            )
        raise UsageError(f"agent: {e}{why}") from None
    print(json.dumps(summary), flush=True)
    return 0
