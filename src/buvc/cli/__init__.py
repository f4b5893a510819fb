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
import contextlib
import importlib
import os
import pkgutil
import signal
import sys
import threading
import warnings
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


class Interrupted(KeyboardInterrupt):
    """Ctrl-C (SIGINT) or SIGTERM: the command stops, keeping what it finished."""

    def __init__(self, signum: int = signal.SIGINT):
        super().__init__(signum)
        self.signum = signum


def _interrupt(signum, frame):
    raise Interrupted(signum)


@contextlib.contextmanager
def _signals():
    """SIGINT and SIGTERM raise :class:`Interrupted` in the main thread."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, _interrupt) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)


def _os_error(e: OSError) -> str:
    if isinstance(e, FileNotFoundError) and not e.strerror:
        return f"{e.filename or ''}: no such file or directory".lstrip(": ")
    where = ": ".join(str(f) for f in (e.filename, e.filename2) if f)
    what = e.strerror or str(e) or type(e).__name__
    what = what[:1].lower() + what[1:]
    return f"{where}: {what}" if where else what


def _closed_stdout() -> int:
    """Output piped into ``head`` that stopped reading: end quietly, like ``cat``."""
    with contextlib.suppress(OSError):
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    return 128 + signal.SIGPIPE


def main(argv: Sequence[str] | None = None) -> int:
    """Run the ``buvc`` command line; return the exit status.

    Every failure is one line ``buvc: error: ...`` and status 2: user mistakes,
    unwritable files (any :class:`OSError`), exhausted memory, inputs nested
    too deeply. Ctrl-C and SIGTERM stop the command (status 130 / 143) with
    one line ``buvc: interrupted``. Warnings raised while a command runs are
    shown only if it succeeds, so an error is never preceded by them.

    Parameters
    ----------
    argv
        The arguments after the program name (default: ``sys.argv[1:]``).
    """
    with warnings.catch_warnings(record=True) as caught, _signals():
        warnings.simplefilter("default")
        try:
            # Inside the signal handling: the commands' modules load numpy and shapely,
            # and a Ctrl-C while they load is one line too.
            parser = build_parser()
            args = parser.parse_args(argv)
            if getattr(args, "run", None) is None:
                commands = ", ".join(_command_modules())
                raise UsageError(f"missing command; choose one of {commands} (buvc --help)")
            status = int(args.run(args) or 0)
            sys.stdout.flush()
        except SystemExit as e:  # --help and --version
            return e.code if isinstance(e.code, int) else (0 if e.code is None else _fail(e.code))
        except BuvcError as e:
            return _fail(str(e))
        except BrokenPipeError:
            return _closed_stdout()
        except OSError as e:
            return _fail(_os_error(e))
        except MemoryError:
            return _fail(
                "out of memory: the scenario needs more memory than is available "
                "(use a coarser grid.resolution or fewer robots)"
            )
        except RecursionError:
            return _fail("the input is nested too deeply")
        except KeyboardInterrupt as e:
            signum = e.signum if isinstance(e, Interrupted) else signal.SIGINT
            print("buvc: interrupted", file=sys.stderr)
            return 128 + signum
    for w in caught:
        warnings.showwarning(w.message, w.category, w.filename, w.lineno)
    return status
