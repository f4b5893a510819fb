"""A tiny progress bar for coverage runs, on stderr, without dependencies.

:class:`Progress` is the ``progress`` callback of :func:`buvc.sim.run`:
``progress(iteration, cost, mean_error)``. It redraws one line in place
(carriage return) and only when it is worth it: on a terminal, or when forced
with ``enabled=True``.

Examples
--------
>>> import io
>>> out = io.StringIO()
>>> bar = Progress(4, "demo", stream=out, enabled=True, width=8)
>>> bar(2, 1.5, 0.25)
>>> bar.close()
>>> out.getvalue().strip().split("\\r")[-1]
'demo [####....] 2/4  F=1.5  e=0.25'
"""

from __future__ import annotations

import sys
from typing import TextIO

__all__ = ["Progress"]


class Progress:
    """A one-line progress bar: iteration/total, cost, mean error and a bar.

    Parameters
    ----------
    total
        The number of iterations expected (e.g. ``scenario.stop.max_iterations``);
        a run that converges earlier simply ends before the bar is full.
    label
        Text in front of the bar (e.g. the scenario's name).
    stream
        Where to write (default: ``sys.stderr`` at the time of the call).
    enabled
        ``True`` always draws, ``False`` never (the CLI's ``--quiet``),
        ``None`` draws only when ``stream`` is a terminal.
    width
        Characters of the bar itself.

    Examples
    --------
    >>> import io
    >>> bar = Progress(10, "run", stream=io.StringIO())   # not a TTY: silent
    >>> bar.enabled
    False
    """

    def __init__(
        self,
        total: int,
        label: str = "",
        stream: TextIO | None = None,
        enabled: bool | None = None,
        width: int = 24,
    ):
        self.total = max(int(total), 1)
        self.label = str(label)
        self.stream = sys.stderr if stream is None else stream
        self.width = max(int(width), 1)
        self.enabled = _is_tty(self.stream) if enabled is None else bool(enabled)
        self._last = ""
        self._drawn = False

    def line(self, iteration: int, cost: float, mean_error: float) -> str:
        """The text of the bar at this iteration (without the carriage return)."""
        done = min(max(int(iteration), 0), self.total)
        filled = int(self.width * done / self.total)
        bar = "#" * filled + "." * (self.width - filled)
        digits = len(str(self.total))
        head = f"{self.label} " if self.label else ""
        return (
            f"{head}[{bar}] {int(iteration):>{digits}}/{self.total}"
            f"  F={cost:.5g}  e={mean_error:.3g}"
        )

    def __call__(self, iteration: int, cost: float, mean_error: float) -> None:
        """Redraw the bar (the ``progress`` callback of :func:`buvc.sim.run`)."""
        if not self.enabled:
            return
        text = self.line(iteration, cost, mean_error)
        if text == self._last:
            return
        # Pad with spaces so a shorter line fully covers the previous one.
        pad = max(len(self._last) - len(text), 0)
        self.stream.write("\r" + text + " " * pad)
        self.stream.flush()
        self._last = text
        self._drawn = True

    def clear(self) -> None:
        """Blank the bar's line, so that a message printed next starts on a clean line.

        The bar is redrawn by the next call. A terminal shows stdout and stderr
        on one screen: without this a line printed to stdout would continue
        the bar's text.

        >>> import io
        >>> out = io.StringIO()
        >>> bar = Progress(4, "demo", stream=out, enabled=True, width=4)
        >>> bar(1, 1.0, 0.5); bar.clear()
        >>> out.getvalue().rsplit(chr(13), 2)[1].strip() == ""  # a blank line, then CR
        True
        """
        if self._drawn:
            self.stream.write("\r" + " " * len(self._last) + "\r")
            self.stream.flush()
            self._drawn = False
            self._last = ""

    def close(self) -> None:
        """End the line (once; nothing is written if the bar was never drawn)."""
        if self._drawn:
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False
            self._last = ""

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def _is_tty(stream: object) -> bool:
    isatty = getattr(stream, "isatty", None)
    if isatty is None:
        return False
    try:
        return bool(isatty())
    except (ValueError, OSError):  # a closed or detached stream
        return False
