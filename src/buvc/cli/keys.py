"""``buvc keys DIR --robots N``: a DDS Security keystore for a team (SROS2 layout)."""

from __future__ import annotations

import argparse

from . import UsageError


def register(subparsers) -> None:
    """Add the ``keys`` command."""
    p = subparsers.add_parser(
        "keys",
        help="create the DDS Security keystore of a team (CA, identities, permissions)",
        description="Create (or extend) DIR: a team CA, the world/terminal identity and one "
        "X.509 identity per robot, with the signed governance and permissions documents, in "
        "ROS 2's SROS2 layout (DIR/enclaves/buvc/<name>). Then run `buvc swarm --secure DIR`, "
        "or `buvc agent --secure DIR` on each robot (copy only its enclave and the public CA). "
        "An existing CA in DIR is kept.",
    )
    p.add_argument("directory", metavar="DIR", help="the keystore folder")
    p.add_argument(
        "--robots",
        type=int,
        required=True,
        metavar="N",
        help="robot identities robot_0..robot_{N-1}",
    )
    p.add_argument(
        "--ros",
        default=None,
        metavar="NS[,NS...]",
        help="the robots' ROS 2 namespaces (one per robot): robot_i may publish "
        "/NS_i/odom and /NS_i/amcl_pose and read /NS_i/cmd_vel (`buvc ros --secure`)",
    )
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Create the keystore and list what was written."""
    from ..comms.security import make_keystore

    if args.robots < 1 or args.robots > 10000:
        raise UsageError(f"keys: argument --robots: must be in 1..10000, got {args.robots}")
    spaces: list[str] = []
    if args.ros is not None:
        from ..ros2.topics import NamespaceError, check_namespace

        try:
            spaces = [check_namespace(ns) for ns in args.ros.split(",")]
        except NamespaceError as e:
            raise UsageError(f"keys: --ros: {e}") from None
        if len(spaces) != args.robots or not all(spaces):
            raise UsageError(
                f"keys: --ros: expected {args.robots} non-empty namespaces, got {args.ros!r}"
            )
    try:
        names = make_keystore(args.directory, args.robots, ros_namespaces=spaces)
    except OSError as e:
        raise UsageError(f"keys: {args.directory}: {e.strerror or e}") from None
    print(f"wrote {args.directory}: CA public/ca.cert.pem, enclaves {', '.join(names)}")
    return 0
