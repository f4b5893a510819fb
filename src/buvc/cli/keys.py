"""``buvc keys DIR --robots N``: a DDS Security keystore for a team (SROS2 layout)."""

from __future__ import annotations

import argparse
from typing import TYPE_CHECKING

from . import UsageError

if TYPE_CHECKING:
    from ._common import Subparsers

__all__ = ["register", "run"]


def register(subparsers: Subparsers) -> None:
    """Add the ``keys`` command."""
    p = subparsers.add_parser(
        "keys",
        help="create the DDS Security keystore of a team (CA, identities, permissions)",
        description="Create DIR: an identity CA, a separate permissions CA, the world/terminal "
        "identity and one X.509 identity per robot, with the governance and permissions "
        "documents signed by the permissions CA, in ROS 2's SROS2 layout "
        "(DIR/enclaves/buvc/<name>). Then run `buvc swarm --secure DIR`, or `buvc agent "
        "--secure DIR` on each robot (copy only its enclave; DIR/private stays with you). "
        "An existing DIR is changed only with --force, which keeps its CAs and the "
        "identities still valid under them.",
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
        help="the robots' ROS 2 namespaces (one per robot): robot_i may use /NS_i/odom, "
        "/NS_i/amcl_pose and /NS_i/cmd_vel (`buvc ros --secure`), and every enclave gets "
        "what a ROS 2 node needs to start (ros_discovery_info, /rosout, parameter services "
        "and events)",
    )
    p.add_argument(
        "--force",
        action="store_true",
        help="change an existing keystore (without it, `buvc keys` says what would change "
        "and exits 2)",
    )
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Create the keystore and list what was written."""
    from ..comms.keystore import keystore_changes, make_keystore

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
        changes = keystore_changes(args.directory, args.robots, ros_namespaces=spaces)
        if changes == ():
            print(f"{args.directory}: unchanged (the keystore already is what was asked)")
            return 0
        if changes and not args.force:
            raise UsageError(f"keys: {args.directory} exists; --force would: {'; '.join(changes)}")
        names = make_keystore(args.directory, args.robots, ros_namespaces=spaces, force=True)
    except OSError as e:
        raise UsageError(f"keys: {args.directory}: {e.strerror or e}") from None
    what = "changed" if changes else "wrote"
    print(
        f"{what} {args.directory}: identity CA public/identity_ca.cert.pem, permissions CA "
        f"public/permissions_ca.cert.pem, enclaves {', '.join(names)}"
        + (f" ({'; '.join(changes)})" if changes else "")
    )
    return 0
