"""An animation of a run: cells, robots and trails evolving (GIF, or MP4 with ffmpeg).

Frames are drawn on one pyplot-free Agg figure: the first whole, the others by
blitting (:mod:`buvc.viz.frames`: the still parts -- axes, ticks, legends, the
plots' whole-run curves -- drawn once, the cells raster, robots, rings,
centroids, numbers, trails and the plots' new points updated in place and
drawn on them), then written with pillow (GIF,
one shared 128-colour palette, no dithering, no metadata) or piped as raw RGB
into ``ffmpeg`` (MP4, bit-exact flags, metadata stripped), so identical runs
give identical files.

At the defaults (12 x 8 inches at 100 dpi = 1200 x 800 px, at most 60 frames) a
GIF is at most ``BYTES_PER_FRAME`` a frame: 1.6-2.8 MB for the built-ins
measured (docs/scenarios.md).
"""

from __future__ import annotations

import math
import shutil
import subprocess
from pathlib import Path

import numpy as np

from ..errors import BuvcError
from . import style
from .cells import draw_cells, grid_engine
from .figure import ERROR_FLOOR, strategy_matters
from .frames import Blit, move_cells, redraw_after, redraw_only
from .legend import hidden_shown, legend_handles

FIGSIZE = (12.0, 8.0)
DPI = 100
"""Frames are ``FIGSIZE * DPI`` = 1200 x 800 pixels; the map is about 700 px square."""

BYTES_PER_FRAME = 90_000
"""Upper bound of a GIF's size per frame at the defaults (built-ins measured 28-49 kB)."""

PALETTE_COLORS = 128
HOLD_LAST_SECONDS = 1.5
"""The last frame stays this long before the GIF loops."""


def frame_indices(
    iterations: int, stride: int | None = None, max_frames: int | None = 60
) -> list[int]:
    """The iterations shown as frames: ``0, s, 2s, ...`` and always the last one.

    Parameters
    ----------
    iterations
        The run's last iteration (``result.iterations``).
    stride
        Iterations between frames. Default: the smallest stride that keeps
        the frame count at most ``max_frames``.
    max_frames
        Upper bound of the frame count (``None``: no bound). An explicit
        ``stride`` that would exceed it is raised to fit.

    Examples
    --------
    >>> len(frame_indices(300))
    51
    >>> frame_indices(10, stride=4)
    [0, 4, 8, 10]
    """
    last = max(int(iterations), 0)
    if max_frames is not None and max_frames < 2:
        raise BuvcError(f"max_frames must be at least 2, got {max_frames}")
    if stride is not None and int(stride) < 1:
        raise BuvcError(f"stride must be a positive integer, got {stride}")
    fit = 1 if max_frames is None else max(1, math.ceil(last / (max_frames - 1)))
    step = fit if stride is None else max(int(stride), fit)
    out = list(range(0, last + 1, step))
    if out[-1] != last:
        out.append(last)
    return out


def _series_axes(fig, spec, result):
    """The cost and stop-rule panels beside the map: the whole run faint, a cursor at k."""
    sc = result.scenario
    k = np.arange(len(result.costs))
    cost_ax = fig.add_subplot(spec[0])
    err_ax = fig.add_subplot(spec[1], sharex=cost_ax)
    cost_ax.plot(k, result.costs, color="0.75", linewidth=1.0)
    (cost_now,) = cost_ax.plot(
        [], [], color="black", linewidth=1.5, label="F over the cells (Eq. 2)"
    )
    lines = {"cost": cost_now}
    whole = result.coverage_costs
    if whole is not None and not np.allclose(whole, result.costs):
        cost_ax.plot(k, whole, color="0.8", linewidth=1.0, linestyle="--")
        (lines["whole"],) = cost_ax.plot(
            [], [], color="tab:blue", linewidth=1.3, linestyle="--", label="whole free space"
        )
    cost_ax.set_title("coverage cost")
    cost_ax.legend(loc="upper right", framealpha=0.85)
    series, what = result.stop_series()
    err_ax.plot(k, np.maximum(series, ERROR_FLOOR), color="0.75", linewidth=1.0)
    (lines["error"],) = err_ax.plot([], [], color="black", linewidth=1.5, label=what)
    tol = sc.stop.tolerance
    err_ax.axhline(
        tol, color=style.SAFETY, linestyle="--", linewidth=1.0, label=f"stop below {tol:g}"
    )
    err_ax.set_yscale("log")
    err_ax.set_title(f"the stop rule: {what}")
    err_ax.set_xlabel("iteration k")
    err_ax.legend(loc="upper right", framealpha=0.85)
    for ax in (cost_ax, err_ax):
        ax.grid(True, alpha=0.3)
        ax.set_xlim(0, max(k[-1], 1))
        lines[f"cursor-{id(ax)}"] = ax.axvline(0, color="tab:purple", linewidth=1.0)
    return lines


def _update_series(lines, result, k: int) -> None:
    upto = np.arange(k + 1)
    lines["cost"].set_data(upto, result.costs[: k + 1])
    if "whole" in lines:
        lines["whole"].set_data(upto, result.coverage_costs[: k + 1])
    lines["error"].set_data(upto, np.maximum(result.stop_errors[: k + 1], ERROR_FLOOR))
    for key, line in lines.items():
        if key.startswith("cursor"):
            line.set_xdata([k, k])


def _render_frames(result, indices, engine, figsize, dpi) -> list[np.ndarray]:
    """Every frame as an ``(h, w, 3)`` uint8 array."""
    import matplotlib

    sc = result.scenario
    n = sc.robots.n
    with matplotlib.rc_context(style.rc()):
        fig = style.new_figure(figsize, dpi)
        spec = fig.add_gridspec(2, 2, width_ratios=(1.35, 1.0))
        ax = fig.add_subplot(spec[:, 0])
        lines = _series_axes(fig, [spec[0, 1], spec[1, 1]], result)

        def legend(hidden: bool | None):
            return fig.legend(
                handles=legend_handles(sc, trajectories=True, hidden=hidden),
                loc="outside lower center",
                ncols=4,
                frameon=False,
                fontsize=9,
                handlelength=1.5,
                columnspacing=1.2,
            )

        first_legend = legend(True)
        width_px = figsize[0] * dpi * 0.55
        step = max(1, int(max(engine.nx, engine.ny) / (1.5 * width_px)))
        strategy = f" ({sc.obstacle_strategy} strategy)" if strategy_matters(sc) else ""

        def trails(k: int) -> list[np.ndarray]:
            return [result.positions[: k + 1, i] for i in range(n)]

        def show(k: int, art: dict, hidden: bool | None) -> bool | None:
            ax.set_title(f"{sc.name}{strategy}: k = {k} / {result.iterations}", fontsize=11)
            _update_series(lines, result, k)
            shown = hidden_shown(art["invisible_mask"], engine, sc.environment)
            return True if True in (hidden, shown) else (None if None in (hidden, shown) else False)

        k = indices[0]
        art = draw_cells(
            ax,
            sc,
            engine,
            result.positions[k],
            result.centroids[k],
            trails(k),
            world=True,
            raster_step=step,
            label_size=9,
            smooth=True,
        )
        hidden = show(k, art, False)
        ax.set_xlabel("")
        fig.canvas.draw()
        # Freeze the layout found for the first frame: no jitter between frames.
        fig.set_layout_engine("none")
        frames = [np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()]
        if len(indices) > 1:
            # The map's axis, ticks and spines lie outside the region: only the
            # world, drawn over the raster, is drawn again with what moves.
            redrawn = redraw_only(ax, [*art["dynamic"], *art["obstacles"], art["region"], ax.title])
            moving = {id(line) for line in lines.values()}
            over = []
            for plot in {id(line.axes): line.axes for line in lines.values()}.values():
                tail = redraw_after(plot, [ln for ln in lines.values() if ln.axes is plot])
                # Still artists after the last moving one go on the layer over them.
                last = max(k for k, a in enumerate(tail) if id(a) in moving)
                redrawn += tail[: last + 1]
                over += tail[last + 1 :]
            blit = Blit(fig, redrawn, over)
            for k in indices[1:]:
                move_cells(
                    art, sc, engine, result.positions[k], result.centroids[k], trails(k), step
                )
                hidden = show(k, art, hidden)
                frames.append(blit.frame())
        if sc.cells.visibility and hidden is not True:
            # No frame hides anything: say so in the legend rather than list a hatching
            # nobody can find. The legend sits alone in the bottom margin, so its new
            # pixels replace the old ones in every frame.
            box = first_legend.get_window_extent()
            first_legend.remove()
            box = type(box).union([box, legend(hidden).get_window_extent()])
            fig.canvas.draw()
            image = np.asarray(fig.canvas.buffer_rgba())[..., :3]
            h = image.shape[0]
            rows = slice(max(int(h - box.y1) - 2, 0), min(int(h - box.y0) + 2, h))
            cols = slice(max(int(box.x0) - 2, 0), int(box.x1) + 2)
            for f in frames:
                f[rows, cols] = image[rows, cols]
    return frames


def _write_gif(frames: list[np.ndarray], path: Path, fps: float) -> None:
    from PIL import Image

    sample = np.concatenate([frames[0], frames[len(frames) // 2], frames[-1]], axis=0)
    palette = Image.fromarray(sample).quantize(
        colors=PALETTE_COLORS, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE
    )
    images = [
        Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE) for f in frames
    ]
    step = int(round(1000.0 / fps))
    durations = [step] * len(images)
    durations[-1] = max(step, int(HOLD_LAST_SECONDS * 1000))
    images[0].save(
        path,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=durations,
        loop=0,
        optimize=False,
    )


def find_ffmpeg() -> str | None:
    """An ffmpeg executable: the one on the ``PATH``, else imageio-ffmpeg's bundled one."""
    found = shutil.which("ffmpeg")
    if found is None:
        try:
            import imageio_ffmpeg
        except ImportError:
            return None
        found = imageio_ffmpeg.get_ffmpeg_exe()
    return found


def _write_mp4(frames: list[np.ndarray], path: Path, fps: float, ffmpeg: str) -> None:
    h, w = frames[0].shape[:2]
    cmd = [
        ffmpeg,
        "-y",
        "-loglevel",
        "error",
        "-f",
        "rawvideo",
        "-pix_fmt",
        "rgb24",
        "-s",
        f"{w}x{h}",
        "-r",
        f"{fps:g}",
        "-i",
        "-",
        "-an",
        "-vf",
        "pad=ceil(iw/2)*2:ceil(ih/2)*2",
        "-c:v",
        "libx264",
        "-pix_fmt",
        "yuv420p",
        "-threads",
        "1",
        "-map_metadata",
        "-1",
        "-fflags",
        "+bitexact",
        "-flags:v",
        "+bitexact",
        str(path),
    ]
    data = b"".join(np.ascontiguousarray(f).tobytes() for f in frames)
    proc = subprocess.run(cmd, input=data, capture_output=True, check=False)
    if proc.returncode != 0:
        msg = proc.stderr.decode(errors="replace").strip().splitlines()
        raise BuvcError(f"ffmpeg failed writing {path}: {msg[-1] if msg else proc.returncode}")


def animate_run(
    result,
    path: str | Path,
    stride: int | None = None,
    fps: float = 10,
    max_frames: int | None = 60,
    *,
    figsize: tuple[float, float] = FIGSIZE,
    dpi: float = DPI,
    engine=None,
) -> Path:
    """Animate a run: the cells, robots and trails at every ``stride``-th iteration.

    Parameters
    ----------
    result
        A :class:`buvc.core.result.RunResult`.
    path
        ``.gif`` (pillow) or ``.mp4`` (needs ``ffmpeg`` on the ``PATH``).
    stride
        Iterations between frames (default: fit ``max_frames``); the last
        iteration is always a frame. See :func:`frame_indices`.
    fps
        Frames per second (the last GIF frame is held 1.5 s).
    max_frames
        Upper bound of the number of frames (``None``: unbounded).
    figsize, dpi
        Frame size: ``figsize * dpi`` pixels (default 1200 x 800).
    engine
        A grid engine of the scenario's world (default ``result.engine``).

    Returns
    -------
    Path
        The file written.

    Raises
    ------
    BuvcError
        For another file type, or ``.mp4`` without ffmpeg.

    Examples
    --------
    >>> import buvc.config.load, buvc.sim, tempfile, pathlib
    >>> sc = buvc.config.load.load("paper-2", ["stop.max_iterations=4", "grid.resolution=0.05"])
    >>> out = pathlib.Path(tempfile.mkdtemp()) / "run.gif"
    >>> animate_run(buvc.sim.run(sc), out).suffix
    '.gif'
    """
    style.require_matplotlib()
    path = Path(path)
    kind = path.suffix.lower()
    if kind not in (".gif", ".mp4"):
        raise BuvcError(f"cannot animate to {path.name!r}: use a .gif or .mp4 file name")
    ffmpeg = None
    if kind == ".mp4":
        ffmpeg = find_ffmpeg()
        if ffmpeg is None:
            raise BuvcError(
                f"cannot write {path}: MP4 needs ffmpeg on the PATH (or pip install "
                "imageio-ffmpeg); install it or use a .gif"
            )
    if fps <= 0:
        raise BuvcError(f"fps must be positive, got {fps}")
    eng = grid_engine(result.scenario, engine if engine is not None else result.engine)
    indices = frame_indices(result.iterations, stride, max_frames)
    frames = _render_frames(result, indices, eng, figsize, dpi)
    path.parent.mkdir(parents=True, exist_ok=True)
    if kind == ".gif":
        _write_gif(frames, path, fps)
    elif ffmpeg is not None:  # found above, or an error was raised
        _write_mp4(frames, path, fps, ffmpeg)
    return path
