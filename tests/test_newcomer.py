"""What a newcomer trips on (issue: tracebacks, unchecked memory, defaults, outputs)."""

from __future__ import annotations

import json

import pytest

import buvc
from buvc.cli import main

pytest.importorskip("matplotlib")


@pytest.mark.parametrize(
    ("suffix", "magic"), [(".svg", b"<?xml"), (".pdf", b"%PDF"), (".png", b"\x89PNG")]
)
def test_cells_plot_honours_the_suffix(tmp_path, suffix, magic, capsys):
    path = tmp_path / f"cells{suffix}"
    assert main(["cells", "paper-6", "--resolution", "0.05", "--plot", str(path)]) == 0
    assert path.read_bytes().startswith(magic)


def test_cells_plot_refuses_other_suffixes_before_work(tmp_path, capsys):
    assert main(["cells", "paper-6", "--plot", str(tmp_path / "cells.jpg")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and ".png, .svg or .pdf" in err[0]
    assert not (tmp_path / "cells.jpg").exists()


def test_cells_legend_inside_the_figure():
    from buvc.viz import plot_cells

    sc = buvc.load("paper-6", ["grid.resolution=0.05"])
    fig, art = plot_cells(buvc.partition(sc), sc)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    width, height = fig.canvas.get_width_height()
    for artist in (art["legend"], art["axes"].yaxis.label, art["axes"].xaxis.label):
        box = artist.get_window_extent(renderer)
        assert box.x0 >= 0 and box.x1 <= width and box.y0 >= 0 and box.y1 <= height


def test_summary_says_which_ranges_apply(tmp_path):
    out = tmp_path / "o"
    assert main(["run", "paper-6", "--quiet", "--max-iterations", "2", "--out", str(out)]) == 0
    text = (out / "summary.md").read_text()
    assert "None" not in text
    assert "cell range 0.8 (default r_c/2 - r_i)" in text


def test_seconds_are_two_named_clocks(capsys):
    assert main(["run", "paper-2", "--quiet", "--max-iterations", "7", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert "seconds" not in s
    dt = buvc.load("paper-2").controller.dt
    assert s["simulated_seconds"] == pytest.approx(7 * dt)
    assert 0 < s["compute_seconds"] < 60
