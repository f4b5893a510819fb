"""Writing output files safely: atomic replacement, the policy for existing output.

Every output file is written to a temporary file in the same folder and moved
over its name with :func:`os.replace`, so a reader (or an interrupted run)
sees the old file or the new one, never a half-written one.

Policy for existing output (``docs/scenarios.md``): a command refuses, before
any work, to write into a folder that already holds one of the files it
writes, unless it is given ``--force``; with ``--force`` it replaces those
files and removes the outputs of an earlier run that this run does not
produce (so a folder never mixes two runs).

Examples
--------
>>> import tempfile
>>> folder = Path(tempfile.mkdtemp())
>>> write_text(folder / "a.txt", "one")
>>> prepare_folder(folder, ["a.txt"], force=False)
Traceback (most recent call last):
...
buvc.errors.OutputError: ... already holds a.txt from an earlier run; ...
>>> prepare_folder(folder, ["a.txt"], force=True) == folder
True
>>> safe_name("../../etc/passwd"), safe_name("/abs/path"), safe_name("paper-3")
('etc_passwd', 'abs_path', 'paper-3')
"""

from __future__ import annotations

import contextlib
import os
import re
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

from .errors import OutputError

_UNSAFE = re.compile(r"[^A-Za-z0-9._-]+")


def safe_name(name: str, default: str = "scenario") -> str:
    """``name`` as one file name: no folders, no leading dots, at most 100 characters."""
    text = _UNSAFE.sub("_", str(name)).strip("._")
    text = re.sub(r"_+", "_", text)[:100].strip("._")
    return text or default


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """A temporary path beside ``path`` (same suffix) that replaces it on success.

    Use it for writers that take a file name (matplotlib, Pillow, ffmpeg). On
    any exception, Ctrl-C included, the temporary file is removed and
    ``path`` is left as it was.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(
        prefix=f".{path.name}.", suffix=f".tmp{path.suffix}", dir=path.parent
    )
    os.close(fd)
    try:
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes it private; outputs are not
        yield Path(tmp)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def write_bytes(path: str | Path, data: bytes) -> None:
    """Write ``data`` to ``path`` atomically (flushed to disk before the rename)."""
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


def write_text(path: str | Path, text: str) -> None:
    """Write UTF-8 ``text`` to ``path`` atomically."""
    write_bytes(path, text.encode("utf-8"))


def prepare_folder(
    folder: str | Path, produces: Iterable[str], *, force: bool, option: str = "--out"
) -> Path:
    """Check and create an output folder before any long work.

    Parameters
    ----------
    folder
        The folder to write into (created with its parents if missing).
    produces
        Names (files or sub-folders) the command may write there; any of them
        already present is a conflict.
    force
        Allow replacing them.
    option
        The flag named in errors.

    Raises
    ------
    OutputError
        If a part of the path is a file, the folder cannot be created or
        written, or it holds earlier output and ``force`` is false.
    """
    folder = Path(folder)
    for part in (folder, *folder.parents):
        if part.exists() and not part.is_dir():
            what = "is a file" if part == folder else f"cannot be created: {part} is a file"
            raise OutputError(f"{option} {folder}: {what}, not a folder")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".buvc-write-test.", dir=folder)
        os.close(fd)
        os.unlink(probe)
    except OSError as e:
        raise OutputError(f"{option} {folder}: cannot write there: {e.strerror or e}") from None
    if not force:
        found = sorted(name for name in set(produces) if (folder / name).exists())
        if found:
            shown = ", ".join(found[:3]) + (", ..." if len(found) > 3 else "")
            raise OutputError(
                f"{option} {folder}: already holds {shown} from an earlier run; "
                "add --force to replace it, or choose another folder"
            )
    return folder


def remove_stale(folder: str | Path, names: Iterable[str]) -> None:
    """Remove earlier outputs ``names`` from ``folder`` (missing ones are skipped)."""
    for name in names:
        with contextlib.suppress(FileNotFoundError):
            (Path(folder) / name).unlink()


__all__ = [
    "atomic_path",
    "prepare_folder",
    "remove_stale",
    "safe_name",
    "write_bytes",
    "write_text",
]
