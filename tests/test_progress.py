"""The progress bar: silent when disabled or not a terminal, one redrawn line when on."""

from __future__ import annotations

import io

import buvc.config.load
import buvc.sim
from buvc.progress import Progress


class FakeTTY(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_disabled_prints_nothing():
    out = FakeTTY()
    bar = Progress(10, "run", stream=out, enabled=False)
    bar(3, 1.0, 0.1)
    bar.close()
    assert out.getvalue() == ""


def test_not_a_tty_prints_nothing_by_default():
    out = io.StringIO()
    bar = Progress(10, "run", stream=out)
    assert not bar.enabled
    bar(3, 1.0, 0.1)
    bar.close()
    assert out.getvalue() == ""


def test_tty_prints_by_default():
    out = FakeTTY()
    bar = Progress(10, "run", stream=out)
    assert bar.enabled
    bar(5, 2.5, 0.125)
    bar.close()
    text = out.getvalue()
    assert text.startswith("\rrun [") and text.endswith("\n")
    assert " 5/10" in text and "F=2.5" in text and "e=0.125" in text
    assert "#" * 12 + "." * 12 in text  # half of a 24-character bar


def test_forced_prints_on_any_stream_and_redraws_in_place():
    out = io.StringIO()
    with Progress(4, "", stream=out, enabled=True, width=4) as bar:
        bar(0, 3.0, 1.0)
        bar(0, 3.0, 1.0)  # unchanged: not redrawn
        bar(4, 1.0, 0.001)
    text = out.getvalue()
    assert text.count("\r") == 2 and text.count("\n") == 1
    assert text.endswith("[####] 4/4  F=1  e=0.001\n")


def test_close_without_drawing_writes_nothing_and_is_idempotent():
    out = io.StringIO()
    bar = Progress(3, "x", stream=out, enabled=True)
    bar.close()
    bar(1, 1.0, 1.0)
    bar.close()
    bar.close()
    assert out.getvalue().count("\n") == 1


def test_default_stream_is_stderr_at_construction(capsys):
    bar = Progress(2, "s", enabled=True)
    bar(1, 1.0, 0.5)
    bar.close()
    captured = capsys.readouterr()
    assert captured.out == "" and "1/2" in captured.err


def test_as_the_progress_callback_of_a_run():
    out = io.StringIO()
    sc = buvc.config.load.load("paper-2", ["stop.max_iterations=3", "grid.resolution=0.1"])
    bar = Progress(sc.stop.max_iterations, sc.name, stream=out, enabled=True)
    buvc.sim.run(sc, progress=bar)
    bar.close()
    last = out.getvalue().rstrip("\n").split("\r")[-1]
    assert last.startswith("paper-2 [") and "3/3" in last
