"""Frames drawn by blitting look like the frames and figures drawn whole.

Two comparisons: against reference images made by the viz code before blitting
(tests/data, see tests/data/make_viz_reference.py), and, independent of any
stored image, a blitted frame against a whole draw of the same figure.
Differences are allowed only at anti-aliasing level: few pixels, by little.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

matplotlib = pytest.importorskip("matplotlib")
pytest.importorskip("PIL")
from PIL import Image  # noqa: E402

import buvc.config.load  # noqa: E402
import buvc.sim  # noqa: E402
from buvc.viz import animation, style  # noqa: E402
from buvc.viz.cells import draw_cells, grid_engine  # noqa: E402
from buvc.viz.frames import Blit, move_cells, redraw_after, redraw_only  # noqa: E402

DATA = Path(__file__).parent / "data"
sys.path.insert(0, str(DATA))
import make_viz_reference as ref  # noqa: E402

SMALL = 8  # grey levels: rounding and anti-aliasing
LARGE = 48
SHARE = 0.005  # at most 0.5 % of the pixels differ by more than SMALL
REFERENCE_MATPLOTLIB = "3.11"
"""The references were drawn with matplotlib 3.11.2 (glyphs differ between versions)."""

same_matplotlib = pytest.mark.skipif(
    not matplotlib.__version__.startswith(REFERENCE_MATPLOTLIB),
    reason=f"reference images drawn with matplotlib {REFERENCE_MATPLOTLIB}",
)


def assert_looks_the_same(got: np.ndarray, want: np.ndarray) -> None:
    assert got.shape == want.shape
    d = np.abs(got.astype(int) - want.astype(int)).max(axis=2)
    assert np.mean(d > SMALL) <= SHARE, f"{np.mean(d > SMALL):.2%} of the pixels differ"
    assert d.max() <= LARGE, f"a pixel differs by {d.max()} grey levels"


def rgb(path: Path) -> np.ndarray:
    return np.asarray(Image.open(path).convert("RGB"))


@pytest.fixture(scope="module", params=list(ref.CASES))
def case(request):
    name = request.param
    return name, buvc.sim.run(buvc.config.load.load(name, ref.CASES[name]))


@same_matplotlib
def test_frames_look_as_before_blitting(case):
    name, result = case
    idx = animation.frame_indices(result.iterations)
    eng = grid_engine(result.scenario, result.engine)
    frames = animation._render_frames(result, idx, eng, ref.FRAME_SIZE, ref.FRAME_DPI)
    assert len(frames) == len(idx)
    for k in ref.shown_frames(len(idx)):
        assert_looks_the_same(frames[k], rgb(DATA / f"{name}-frame{idx[k]}.png"))


@same_matplotlib
def test_figure_looks_as_before(case, tmp_path):
    name, result = case
    result.plot(tmp_path / "figure.png", dpi=ref.FIGURE_DPI)
    assert_looks_the_same(rgb(tmp_path / "figure.png"), rgb(DATA / f"{name}-figure.png"))


def whole(fig) -> np.ndarray:
    fig.canvas.draw()
    return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()


def test_a_blitted_frame_is_a_whole_draw():
    """Moving cells, trails and curves under a half-transparent legend, blitted and
    composited, against the same figure drawn whole: no stored image involved."""
    sc = buvc.config.load.load("paper-6", ["grid.resolution=0.05"])
    eng = grid_engine(sc)
    rng = np.random.default_rng(3)
    start = sc.robots.positions
    later = start + rng.uniform(-0.15, 0.15, start.shape)
    with matplotlib.rc_context(style.rc()):
        fig = style.new_figure((6.0, 3.0), 80)
        ax, plot = fig.subplots(1, 2)
        art = draw_cells(ax, sc, eng, start, start, [start[None, i] for i in range(sc.robots.n)])
        x = np.linspace(0, 1, 50)
        plot.plot(x, x, color="0.7")
        (curve,) = plot.plot([], [], color="black", linewidth=2)
        plot.legend(["whole", "so far"], loc="upper left", framealpha=0.85)
        plot.set_xlim(0, 1)
        plot.set_ylim(0, 1)
        fig.canvas.draw()
        fig.set_layout_engine("none")
        redrawn = redraw_only(ax, [*art["dynamic"], *art["obstacles"], art["region"]])
        tail = redraw_after(plot, [curve])
        blit = Blit(fig, redrawn + tail[:1], tail[1:])
        children = len(ax.get_children())
        trails = [np.stack([start[i], later[i]]) for i in range(sc.robots.n)]
        move_cells(art, sc, eng, later, later + 0.05, trails)
        curve.set_data(x, x)  # right under the legend
        got = blit.frame()
        assert len(ax.get_children()) == children  # updated in place, nothing added
        assert_looks_the_same(got, whole(fig))
        # And the moved picture is the one draw_cells draws at the new positions.
        fresh = style.new_figure((6.0, 3.0), 80)
        ax2, plot2 = fresh.subplots(1, 2)
        fresh.set_layout_engine("none")
        for a, b in ((ax, ax2), (plot, plot2)):
            b.set_position(a.get_position())
        draw_cells(ax2, sc, eng, later, later + 0.05, trails)
        plot2.plot(x, x, color="0.7")
        plot2.plot(x, x, color="black", linewidth=2)
        plot2.legend(["whole", "so far"], loc="upper left", framealpha=0.85)
        plot2.set_xlim(0, 1)
        plot2.set_ylim(0, 1)
        assert_looks_the_same(got, whole(fresh))


def test_frames_differ_where_the_robots_move():
    """The blitted frames are not the background repeated: each shows its iteration."""
    result = buvc.sim.run(buvc.config.load.load("hole-detour", ref.CASES["hole-detour"]))
    eng = grid_engine(result.scenario, result.engine)
    frames = animation._render_frames(result, [0, 10, 20], eng, (4.0, 3.0), 60)
    for a, b in zip(frames, frames[1:], strict=False):
        assert np.mean(np.any(a != b, axis=2)) > 0.001
