"""``python -m buvc.cli._dds echo``: a process that sends back every message it receives.

Used by the DDS tests and ``benchmarks/dds_latency.py``; the transport is
:mod:`buvc.comms.dds`, the loop :func:`buvc.comms.echo.echo`; the command line is parsed
here.
"""

from __future__ import annotations

import argparse
import os
import sys
from typing import TextIO


def main(argv: list[str] | None = None, out: TextIO | None = None) -> int:
    """Entry point of ``python -m buvc.cli._dds``."""
    from cyclonedds.core import DDSException

    from ..comms import dds

    out = sys.stdout if out is None else out
    parser = argparse.ArgumentParser(
        prog="python -m buvc.cli._dds",
        description=dds.__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", required=True)
    cmd = sub.add_parser("echo", help="send back every message received (for tests)")
    cmd.add_argument("--domain", type=int, required=True, help="DDS domain id (0..231)")
    cmd.add_argument("--config", default="local", help="local | robots | PATH (default local)")
    cmd.add_argument("--namespace", default="buvc")
    cmd.add_argument("--count", type=int, default=None, help="stop after N messages")
    cmd.add_argument("--lifetime", type=float, default=30.0, help="stop after S seconds")
    cmd.add_argument("--reliable", action="store_true", help="make every topic reliable")
    cmd.add_argument(
        "--orphan-exit", action="store_true", help="exit as soon as the parent process dies"
    )
    args = parser.parse_args(argv)
    qos = {t: dds.TopicQos(reliable=True, depth=q.depth) for t, q in dds.DEFAULT_QOS.items()}
    parent = os.getppid() if args.orphan_exit else None
    try:
        transport = dds.DdsTransport(
            args.domain,
            args.config,
            namespace=args.namespace,
            qos=qos if args.reliable else None,
            name="buvc-echo",
        )
    except (OSError, ValueError, DDSException) as exc:
        print(f"buvc.comms.dds: error: {exc}", file=sys.stderr)
        return 2
    with transport:
        print(f"ready domain={args.domain} pid={os.getpid()}", file=out, flush=True)
        n = dds.echo(transport, count=args.count, lifetime=args.lifetime, parent_pid=parent)
        print(f"echoed {n}", file=out, flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
