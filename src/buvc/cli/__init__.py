"""The ``buvc`` command line: ``buvc <command> [options]``.

Every public module of this package is a command: it exposes
``register(subparsers)``, which adds its sub-parser and sets ``run=<function>``
as a default (``run(args) -> int``). Modules are found automatically, so a new
command is a new file; command modules import heavy dependencies lazily.

User mistakes (:class:`buvc.errors.BuvcError`, bad arguments, missing files)
print one line ``buvc: error: <message>`` on stderr and return exit status 2.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys
from collections.abc import Sequence

from ..errors import BuvcError

EXIT_USAGE = 2


class UsageError(BuvcError):
    """A bad command-line argument."""


class ArgumentParser(argparse.ArgumentParser):
    """An argument parser that raises :class:`UsageError` instead of exiting."""

    def error(self, message: str):
        command = self.prog.partition(" ")[2]
        raise UsageError(f"{command}: {message}" if command else message)


def _command_modules() -> list[str]:
    names = [m.name for m in pkgutil.iter_modules(__path__) if not m.name.startswith("_")]
    return sorted(names)


def build_parser() -> ArgumentParser:
    """The full ``buvc`` parser with every command registered."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        ver = version("buvc")
    except PackageNotFoundError:  # pragma: no cover - running from a source tree
        ver = "unknown"
    parser = ArgumentParser(
        prog="buvc",
        description="Safe multi-robot coverage control with buffered uncertain Voronoi cells.",
    )
    parser.add_argument("--version", action="version", version=f"buvc {ver}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in _command_modules():
        importlib.import_module(f"{__name__}.{name}").register(subparsers)
    return parser


def _fail(message: str) -> int:
    print(f"buvc: error: {' '.join(str(message).split())}", file=sys.stderr)
    return EXIT_USAGE


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``buvc`` command line; return the exit status.

    Parameters
    ----------
    argv
        The arguments after the program name (default: ``sys.argv[1:]``).
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
        if getattr(args, "run", None) is None:
            commands = ", ".join(_command_modules())
            raise UsageError(f"missing command; choose one of {commands} (buvc --help)")
        return int(args.run(args) or 0)
    except SystemExit as e:  # --help and --version
        return e.code if isinstance(e.code, int) else (0 if e.code is None else _fail(e.code))
    except BuvcError as e:
        return _fail(str(e))
    except FileNotFoundError as e:
        return _fail(f"{e.filename or ''}: no such file or directory".lstrip(": "))
    except KeyboardInterrupt:
        return 130
