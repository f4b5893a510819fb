"""Plots and animations: files made, valid, sized, not blank, deterministic; headless (Agg)."""

from __future__ import annotations

import subprocess
import sys
import textwrap

import numpy as np
import pytest

pytest.importorskip("matplotlib")
PIL = pytest.importorskip("PIL")
from PIL import Image  # noqa: E402

import buvc.config.load  # noqa: E402
import buvc.engines.protocol  # noqa: E402
import buvc.sim  # noqa: E402
from buvc import viz  # noqa: E402
from buvc.core.stop_rule import COST_SETTLED, STABLE_ITERATIONS  # noqa: E402
from buvc.errors import BuvcError  # noqa: E402
from buvc.viz import animation, style  # noqa: E402

SHORT = ["stop.max_iterations=20", "grid.resolution=0.02"]
MIN_STD = 10.0  # grey-level standard deviation of a non-blank image


def short_run(name: str = "paper-6", extra: tuple[str, ...] = ()):
    return buvc.sim.run(buvc.config.load.load(name, [*SHORT, *extra]))


@pytest.fixture(scope="module")
def result():
    return short_run()


def open_image(path) -> Image.Image:
    im = Image.open(path)
    im.load()
    return im


def grey_std(im: Image.Image) -> float:
    return float(np.asarray(im.convert("L"), float).std())


def test_plot_cells_writes_a_sized_nonblank_png(tmp_path, result):
    out = tmp_path / "cells.png"
    fig, art = viz.plot_cells(
        result.final_partition,
        result.scenario,
        out,
        engine=result.engine,
        trajectories=list(result.positions.transpose(1, 0, 2)),
    )
    im = open_image(out)
    assert im.format == "PNG"
    assert im.size == (round(7.6 * 120), round(5.4 * 120))
    assert grey_std(im) > MIN_STD
    team = result.scenario.robots
    assert [c.get_radius() for c in art["robots"]] == pytest.approx(team.radii.tolist())
    rings = [c.get_radius() for c in art["uncertainty"]]
    assert rings == pytest.approx((team.radii * (1 + team.uncertainties)).tolist())
    assert len(art["trajectories"]) == team.n
    assert art["legend"] is not None and art["axes"].get_aspect() == 1.0
    assert art["labels"].shape == (result.engine.ny, result.engine.nx)


def test_plot_cells_builds_an_engine_and_draws_into_given_axes():
    sc = buvc.config.load.load("paper-2", ["grid.resolution=0.05"])
    part = buvc.engines.protocol.compute_partition(sc)
    fig = style.new_figure((4, 4), 50)
    ax = fig.add_subplot()
    fig2, art = viz.plot_cells(part, sc, ax=ax, legend=False, title="mine")
    assert fig2 is fig and art["axes"] is ax and art["legend"] is None
    assert ax.get_title() == "mine"


def obstacle_pixel(path, ax, xy) -> np.ndarray:
    """The RGB of the PNG pixel under data point ``xy`` (after the figure was saved)."""
    im = np.asarray(open_image(path).convert("RGB"))
    px, py = ax.transData.transform(xy)
    return im[im.shape[0] - 1 - int(py), int(px)].astype(int)


def test_obstacle_colour_at_obstacle_centre_with_visibility(tmp_path):
    sc = buvc.config.load.load("paper-6", ["grid.resolution=0.02", "cells.visibility=true"])
    (ob,) = sc.environment.obstacles
    part = buvc.engines.protocol.compute_partition(sc)
    out = tmp_path / "vis.png"
    _, art = viz.plot_cells(part, sc, out)
    rgb = obstacle_pixel(out, art["axes"], ob.center)
    assert np.abs(rgb - style.rgb(style.OBSTACLE) * 255).max() <= 3


def test_invisible_points_are_marked():
    sc = buvc.config.load.load(
        "turtlebot-buvc-obstacle", ["grid.resolution=0.05", "cells.visibility=true"]
    )
    part = buvc.engines.protocol.compute_partition(sc)
    _, art = viz.plot_cells(part, sc)
    hidden = art["invisible_mask"]
    assert hidden.sum() > 100  # the square casts a large shadow from the corner
    assert (art["labels"][hidden] == -1).all()
    rgba = np.asarray(art["cells"].get_array())
    buffer = np.round(style.rgb(style.BUFFER) * 255)
    assert not (rgba[hidden][:, :3] == buffer).all(axis=1).any()  # not drawn as buffer
    assert any(h.get_label().startswith("not visible") for h in art["legend"].legend_handles)


def test_plot_run_eight_panels(tmp_path, result):
    out = tmp_path / "run.png"
    fig, axes = viz.plot_run(result, out)
    assert sorted(axes) == list("abcdefgh")
    im = open_image(out)
    assert im.size == (2000, 1050)
    assert grey_std(im) > MIN_STD
    assert axes["f"].get_yscale() == "log"
    assert len(axes["g"].patches) == result.scenario.robots.n
    # (h): every pair, the closest pair, and the safety line r_i + r_j.
    n = result.scenario.robots.n
    assert len(axes["h"].lines) >= n * (n - 1) // 2 + 2
    assert "k = 5" in axes["b"].get_title()  # a quarter of 20 iterations


def stop_rule_iteration(result) -> int | None:
    """The stop rule written out again: mean distance to target below tolerance while the
    cost has stopped falling, for STABLE_ITERATIONS iterations in a row."""
    tol = result.scenario.stop.tolerance
    mean = result.target_errors.mean(axis=1)
    cost = result.costs
    stable = 0
    for k in range(len(mean)):
        settled = k == 0 or cost[k - 1] - cost[k] <= COST_SETTLED * abs(cost[k])
        stable = stable + 1 if mean[k] < tol and settled else 0
        if stable >= STABLE_ITERATIONS:
            return k
    return None


def test_panel_f_draws_what_the_stop_rule_tests():
    r = buvc.sim.run(
        buvc.config.load.load("paper-2", ["grid.resolution=0.05", "stop.tolerance=0.02"])
    )
    assert r.converged and stop_rule_iteration(r) == r.iterations
    _, axes = viz.plot_run(r, dpi=40)
    [mean] = [ln for ln in axes["f"].lines if "stop rule" in ln.get_label()]
    np.testing.assert_array_equal(
        mean.get_ydata(), np.maximum(r.target_errors.mean(axis=1), viz.figure.ERROR_FLOOR)
    )
    assert mean.get_ydata()[-1] < r.scenario.stop.tolerance  # the curve ends below the line
    [tol] = [ln for ln in axes["f"].lines if ln.get_label().startswith("tolerance")]
    assert tol.get_ydata()[0] == r.scenario.stop.tolerance
    assert "converged after" in fig_title(axes)


def fig_title(axes) -> str:
    return axes["a"].figure.figure.get_suptitle()  # the panels sit in a subfigure


def test_a_run_cut_off_says_how_far_and_what_to_raise(tmp_path, result):
    assert not result.converged and stop_rule_iteration(result) is None
    note = result.outcome()
    assert "stop.max_iterations = 20" in note and "raise stop.max_iterations" in note
    assert f"{result.stop_errors[-1]:.3g}" in note
    _, axes = viz.plot_run(result, dpi=40)
    assert "NOT converged" in fig_title(axes) and "stop.max_iterations" in fig_title(axes)
    result.save(tmp_path)
    assert note in (tmp_path / "summary.md").read_text()


def test_legend_lists_hidden_areas_only_when_there_are_some():
    sc = buvc.config.load.load("paper-6", ["grid.resolution=0.02"])  # visibility on
    fig, art = viz.plot_cells(buvc.engines.protocol.compute_partition(sc), sc)
    assert not art["invisible_mask"].any()
    labels = [h.get_label() for h in art["legend"].legend_handles]
    assert not any(lab.startswith("not visible") for lab in labels)
    assert "visibility on: no cell point hidden here" in labels


def test_plot_run_tall_layout_and_chosen_intermediate(tmp_path, result):
    out = tmp_path / "tall.png"
    fig, axes = result.plot(out, intermediate=7, layout="4x2", dpi=50)
    assert open_image(out).size == (500, 1000)
    assert "k = 7" in axes["b"].get_title()
    with pytest.raises(BuvcError, match="intermediate"):
        viz.plot_run(result, intermediate=999)


def test_plot_run_many_robots_draws_gaps():
    raw = {
        "domain": {"rectangle": [0, 0, 4, 4]},
        "robots": {
            "defaults": {"radius": 0.05},
            "positions": [[0.3 + 0.25 * i, 0.3 + 0.2 * (i % 3)] for i in range(14)],
        },
        "grid": {"resolution": 0.04},
        "stop": {"max_iterations": 3},
    }
    r = buvc.sim.run(buvc.config.load.load(raw))
    _, axes = viz.plot_run(r, dpi=40)
    assert len(axes["h"].lines) == 2  # the smallest gap and the zero line


def test_frame_indices():
    assert animation.frame_indices(0) == [0]
    idx = animation.frame_indices(300)
    assert idx[0] == 0 and idx[-1] == 300 and len(idx) <= 60
    assert animation.frame_indices(20, stride=3) == [0, 3, 6, 9, 12, 15, 18, 20]
    assert len(animation.frame_indices(1000, stride=1, max_frames=10)) <= 10
    assert animation.frame_indices(5, max_frames=None) == [0, 1, 2, 3, 4, 5]
    with pytest.raises(BuvcError):
        animation.frame_indices(5, stride=0)


def test_animate_gif_frames_size_and_content(tmp_path, result):
    out = result.animate(tmp_path / "run.gif", max_frames=6)
    im = Image.open(out)
    assert im.format == "GIF"
    # as documented in animate_run: FIGSIZE * DPI pixels, frames by frame_indices, the bytes
    assert im.size == (1200, 800) == tuple(int(v * animation.DPI) for v in animation.FIGSIZE)
    assert im.n_frames == len(animation.frame_indices(result.iterations, max_frames=6))
    im.seek(im.n_frames // 2)
    assert grey_std(im.convert("RGB")) > MIN_STD
    assert out.stat().st_size < im.n_frames * animation.BYTES_PER_FRAME


def test_identical_runs_give_identical_bytes(tmp_path):
    a, b = short_run(), short_run()
    for tag, r in (("a", a), ("b", b)):
        viz.plot_run(r, tmp_path / f"{tag}.png", dpi=40)
        viz.animate_run(r, tmp_path / f"{tag}.gif", max_frames=3, dpi=30)
    assert (tmp_path / "a.png").read_bytes() == (tmp_path / "b.png").read_bytes()
    assert (tmp_path / "a.gif").read_bytes() == (tmp_path / "b.gif").read_bytes()
    assert b"Software" not in (tmp_path / "a.png").read_bytes()


def test_mp4_needs_ffmpeg(tmp_path, result, monkeypatch):
    monkeypatch.setattr(animation, "find_ffmpeg", lambda: None)
    with pytest.raises(BuvcError, match="ffmpeg"):
        viz.animate_run(result, tmp_path / "run.mp4")
    with pytest.raises(BuvcError, match=r"\.gif or \.mp4"):
        viz.animate_run(result, tmp_path / "run.avi")


@pytest.mark.skipif(sys.platform == "win32", reason="shell-script stand-in for ffmpeg")
def test_mp4_pipes_raw_frames_to_ffmpeg(tmp_path, result, monkeypatch):
    fake = tmp_path / "ffmpeg"
    fake.write_text('#!/bin/sh\nfor last; do :; done\ncat > "$last"\n')
    fake.chmod(0o755)
    monkeypatch.setattr(animation, "find_ffmpeg", lambda: str(fake))
    out = viz.animate_run(result, tmp_path / "run.mp4", max_frames=3, dpi=40)
    frames = len(animation.frame_indices(result.iterations, max_frames=3))
    assert out.stat().st_size == frames * 480 * 320 * 3


@pytest.mark.skipif(animation.find_ffmpeg() is None, reason="no ffmpeg (imageio-ffmpeg)")
def test_mp4_with_real_ffmpeg(tmp_path, result):
    """A real H.264 file: ffmpeg itself reads it back with the right frame count and size."""
    out = viz.animate_run(result, tmp_path / "run.mp4", max_frames=5, dpi=40)
    probe = subprocess.run(
        [animation.find_ffmpeg(), "-v", "error", "-i", str(out), "-f", "null", "-"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert probe.returncode == 0, probe.stderr
    decoded = subprocess.run(
        [
            animation.find_ffmpeg(),
            "-v",
            "error",
            "-i",
            str(out),
            "-f",
            "rawvideo",
            "-pix_fmt",
            "rgb24",
            "-",
        ],
        capture_output=True,
        timeout=60,
    ).stdout
    frames = len(animation.frame_indices(result.iterations, max_frames=5))
    assert len(decoded) == frames * 480 * 320 * 3


def test_no_global_matplotlib_state(result):
    import matplotlib

    before = dict(matplotlib.rcParams)
    viz.plot_run(result, dpi=30)
    assert dict(matplotlib.rcParams) == before


def test_core_and_viz_import_without_matplotlib():
    code = textwrap.dedent("""
        import sys
        sys.modules["matplotlib"] = None   # any import of it fails
        import buvc.config.load, buvc.sim, buvc.viz
        from buvc.errors import BuvcError
        r = buvc.sim.run(buvc.config.load.load("paper-2", ["stop.max_iterations=2",
                                                      "grid.resolution=0.1"]))
        try:
            r.plot()
        except BuvcError as exc:
            print("refused:", exc)
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "refused:" in proc.stdout and "matplotlib" in proc.stdout


def test_plotting_does_not_load_pyplot():
    code = textwrap.dedent("""
        import sys
        import buvc.config.load, buvc.sim
        r = buvc.sim.run(buvc.config.load.load("paper-2", ["stop.max_iterations=2",
                                                      "grid.resolution=0.1"]))
        r.plot(dpi=20)
        print("pyplot" if "matplotlib.pyplot" in sys.modules else "clean")
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "clean"


def test_panel_f_follows_the_paper_stop_rule():
    r = buvc.sim.run(
        buvc.config.load.load(
            "paper-2", ["grid.resolution=0.05", "stop.rule=paper", "stop.max_iterations=4"]
        )
    )
    series, what = r.stop_series()
    np.testing.assert_array_equal(series, r.errors.max(axis=1))  # every robot within tol
    _, axes = viz.plot_run(r, dpi=30)
    [line] = [ln for ln in axes["f"].lines if "stop rule" in ln.get_label()]
    assert line.get_label().startswith(what)
    np.testing.assert_array_equal(line.get_ydata(), np.maximum(series, viz.figure.ERROR_FLOOR))
