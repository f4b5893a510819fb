"""``buvc scenarios``: list (or show) the built-in scenarios."""

from __future__ import annotations

import argparse
import json
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from ._common import Subparsers

__all__ = ["register", "run"]


def register(subparsers: Subparsers) -> None:
    """Add the ``scenarios`` command."""
    p = subparsers.add_parser(
        "scenarios",
        help="list the built-in scenarios",
        description="List the built-in scenarios, usable by name wherever SCENARIO is asked.",
    )
    p.add_argument(
        "--json", action="store_true", help="print a JSON list of {name, description, path}"
    )
    p.add_argument(
        "--show",
        metavar="NAME",
        help="print one built-in scenario's YAML (a starting point for your own)",
    )
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    """Print the list, or one scenario's file; return the exit status."""
    from buvc.config import builtins

    if args.show:
        print(builtins.builtin_path(args.show).read_text(encoding="utf-8"), end="")
        return 0
    rows = [
        (n, builtins.builtin_description(n), str(builtins.builtin_path(n)))
        for n in builtins.builtin_names()
    ]
    if args.json:
        print(json.dumps([{"name": n, "description": d, "path": p} for n, d, p in rows]))
    else:
        width = max(len(n) for n, _, _ in rows)
        print("\n".join(f"{n:<{width}}  {d}" for n, d, _ in rows))
    return 0
