"""The paper-style figure of a whole run: panels (a)-(h) of Figs. 8-13.

(a) initial cells, (b) cells at an intermediate iteration with the
trajectories so far, (c) final cells with the full trajectories, (d) the
density, (e) the cost F against iteration, (f) each robot's position error,
(g) each robot's final cell area, (h) the distances between robots with the
safety distance.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np

from . import style
from .cells import draw_cells, draw_world, frame_axes, grid_engine, legend_handles

PAIRS_UP_TO = 12
"""Panel (h) draws every pair's distance for teams up to this size, else the gaps."""

TICK_LABELS_UP_TO = 16
"""Panel (g) writes lambda under every bar for teams up to this size."""

ERROR_FLOOR = 1e-6
"""Position errors are drawn no lower than this on the log axis."""


def default_intermediate(iterations: int) -> int:
    """The iteration of panel (b): about a quarter of the run.

    Examples
    --------
    >>> default_intermediate(414)
    104
    """
    return int(round(iterations / 4))


def _title(result, width: int) -> str:
    sc = result.scenario
    c = sc.cells
    bits = [f"{c.kind} cells", f"n = {sc.robots.n}"]
    if c.communication_range is not None:
        bits.append(f"$r_c$ = {c.communication_range:g}")
    if c.visibility:
        bits.append("visibility")
    bits.append(f"{sc.controller.type.replace('_', ' ')} controller")
    if sc.environment.obstacles or sc.environment.region.holes:
        bits.append(f"obstacles: {sc.obstacle_strategy} strategy")
    state = "converged" if result.converged else ("stalled" if result.stalled else "stopped")
    bits.append(f"{state} after {result.iterations} iterations")
    return "\n".join(textwrap.wrap(f"{sc.name}: " + ", ".join(bits), width))


def _cells_panel(ax, result, engine, k: int, label: str, trails: bool) -> dict:
    tr = None
    if trails:
        tr = [result.positions[: k + 1, i] for i in range(result.scenario.robots.n)]
    art = draw_cells(ax, result.scenario, engine, result.positions[k], result.centroids[k], tr)
    ax.set_title(f"({label}) cells at k = {k}")
    return art


def _density_panel(ax, result, engine) -> None:
    rho = np.where(engine.free, engine.rho, np.nan)
    top = float(np.nanmax(rho)) if np.isfinite(rho).any() else 1.0
    im = ax.imshow(rho, origin="lower", extent=engine.extent, cmap="viridis",
                   vmin=0.0, vmax=top if top > 0 else 1.0, interpolation="nearest", zorder=0)
    draw_world(ax, result.scenario.environment)
    frame_axes(ax, result.scenario.environment)
    ax.figure.colorbar(im, ax=ax, shrink=0.85, label="ρ(q)")
    low = float(np.nanmin(rho)) if np.isfinite(rho).any() else 0.0
    ax.set_title(f"(d) density ρ (constant {top:g})" if low == top else "(d) density ρ")


def _cost_panel(ax, result) -> None:
    k = np.arange(len(result.costs))
    ax.plot(k, result.costs, color="black", linewidth=1.4, label="F over the cells (Eq. 2)")
    whole = getattr(result, "coverage_costs", None)
    if whole is not None and not np.allclose(whole, result.costs):
        # With buffers or a range the cells leave points out; this one charges every point.
        ax.plot(k, whole, color="tab:blue", linestyle="--", linewidth=1.2,
                label="whole free space (nearest robot, capped at range)")
        ax.legend(loc="upper right", fontsize="small", framealpha=0.85)
    ax.set_xlabel("iteration k")
    ax.set_ylabel("cost")
    ax.set_title("(e) coverage cost")
    ax.grid(True, alpha=0.3)
    ax.set_xlim(0, max(k[-1], 1))


def _error_panel(ax, result) -> None:
    k = np.arange(len(result.errors))
    colors = style.robot_colors(result.scenario.robots.n)
    err = np.maximum(result.errors, ERROR_FLOOR)
    for i in range(err.shape[1]):
        ax.plot(k, err[:, i], color=colors[i], linewidth=1.0, alpha=0.9)
    tol = result.scenario.stop.tolerance
    ax.axhline(tol, color="0.3", linestyle="--", linewidth=0.9, label=f"tolerance {tol:g}")
    ax.set_yscale("log")
    ax.set_xlabel("iteration k")
    ax.set_ylabel("position error $|p_i - c_i|$")
    ax.set_title("(f) position error of each robot")
    ax.grid(True, which="major", alpha=0.3)
    ax.set_xlim(0, max(k[-1], 1))
    ax.legend(loc="upper right", frameon=False)


def _area_panel(ax, result) -> None:
    team = result.scenario.robots
    n = team.n
    areas = result.areas[-1]
    x = np.arange(n)
    ax.bar(x, areas, color=style.cell_colors(n), edgecolor=style.robot_colors(n), linewidth=1.2)
    if n <= TICK_LABELS_UP_TO:
        ax.set_xticks(x, [f"{i}\nλ={lam:g}" for i, lam in enumerate(team.uncertainties)])
        ax.tick_params(axis="x", labelsize=7)
        ax.set_xlabel("robot i and its uncertainty λ")
    else:
        ax.set_xlabel("robot i")
    ax.set_ylabel("cell area")
    ax.set_title("(g) final cell areas")
    ax.grid(True, axis="y", alpha=0.3)
    ax.set_xlim(-0.6, n - 0.4)


def _pairs_panel(ax, result) -> None:
    team = result.scenario.robots
    n = team.n
    k = np.arange(len(result.positions))
    ax.set_xlabel("iteration k")
    ax.grid(True, alpha=0.3)
    ax.set_xlim(0, max(k[-1], 1))
    if n < 2:
        ax.set_title("(h) distances (one robot)")
        return
    if n > PAIRS_UP_TO:
        ax.plot(k, result.pair_gaps, color="black", linewidth=1.4,
                label=r"min$_{ij}$ $|p_i-p_j| - r_i - r_j$")
        ax.axhline(0.0, color=style.SAFETY, linestyle="--", linewidth=1.0, label="contact (0)")
        ax.set_ylabel("smallest gap between bodies")
        ax.set_title("(h) smallest gap between robots")
        ax.legend(loc="upper right", frameon=False)
        return
    p = result.positions
    i, j = np.triu_indices(n, 1)
    d = np.hypot(*(p[:, i] - p[:, j]).transpose(2, 0, 1))
    ax.plot(k, d, color="0.55", linewidth=0.6, alpha=0.5)
    ax.plot([], [], color="0.55", linewidth=0.6, label="each pair")
    gap = float(np.min(result.pair_gaps))
    ax.plot(k, d.min(axis=1), color="black", linewidth=1.5,
            label=f"closest pair (smallest $|p_i - p_j| - r_i - r_j$ = {gap:.3g})")
    safety = np.unique(np.round(team.radii[i] + team.radii[j], 12))
    shown = safety if len(safety) <= 3 else safety[[0, -1]]
    for s in shown:
        ax.axhline(s, color=style.SAFETY, linestyle="--", linewidth=1.0)
    lab = ", ".join(f"{s:g}" for s in shown)
    ax.plot([], [], color=style.SAFETY, linestyle="--", linewidth=1.0,
            label=f"safety $r_i + r_j$ = {lab}")
    ax.set_ylim(0.0, 1.4 * float(d.max()))  # headroom keeps the legend off the curves
    ax.set_ylabel(r"distance $|p_i - p_j|$")
    ax.set_title("(h) distances between robots")
    ax.legend(loc="upper right", frameon=True, framealpha=0.85, ncols=1)


def plot_run(result, path: str | Path | None = None, intermediate: int | None = None, *,
             layout: str = "2x4", dpi: float = 100, engine=None):
    """The paper-style eight-panel figure of a run, panels (a)-(h).

    Parameters
    ----------
    result
        A :class:`buvc.result.RunResult`.
    path
        Write a PNG here (``figsize * dpi`` pixels: 2000 x 1050 at the
        default ``"2x4"`` layout and dpi 100; 1000 x 2000 for ``"4x2"``).
    intermediate
        The iteration of panel (b) (default about a quarter of the run).
    layout
        ``"2x4"`` (two rows of four panels) or ``"4x2"``.
    dpi
        Resolution of the figure.
    engine
        A grid engine of the scenario's world (default ``result.engine``).

    Returns
    -------
    fig, axes
        ``axes`` maps ``"a"`` ... ``"h"`` to the panels' axes.

    Examples
    --------
    >>> import buvc.config, buvc.sim
    >>> sc = buvc.config.load("paper-2", ["stop.max_iterations=4", "grid.resolution=0.05"])
    >>> fig, axes = plot_run(buvc.sim.run(sc))
    >>> sorted(axes)
    ['a', 'b', 'c', 'd', 'e', 'f', 'g', 'h']
    """
    style.require_matplotlib()
    import matplotlib

    from ..errors import BuvcError

    if layout not in ("2x4", "4x2"):
        raise BuvcError(f"unknown layout {layout!r}; choose '2x4' or '4x2'")
    eng = grid_engine(result.scenario, engine if engine is not None else result.engine)
    last = int(result.iterations)
    mid = default_intermediate(last) if intermediate is None else int(intermediate)
    if not 0 <= mid <= last:
        raise BuvcError(f"intermediate iteration {mid} is outside the run (0..{last})")
    wide = layout == "2x4"
    with matplotlib.rc_context(style.rc()):
        fig = style.new_figure((20.0, 10.5) if wide else (10.0, 20.0), dpi)
        maps, plots = fig.subfigures(2, 1, height_ratios=(1.08, 1.0) if wide else (1.05, 1.0))
        axes = maps.subplot_mosaic("abcd" if wide else "ab;cd")
        axes.update(plots.subplot_mosaic("efgh" if wide else "ef;gh"))
        _cells_panel(axes["a"], result, eng, 0, "a", trails=False)
        axes["a"].set_title("(a) initial cells, k = 0")
        _cells_panel(axes["b"], result, eng, mid, "b", trails=True)
        _cells_panel(axes["c"], result, eng, last, "c", trails=True)
        axes["c"].set_title(f"(c) final cells, k = {last}")
        _density_panel(axes["d"], result, eng)
        _cost_panel(axes["e"], result)
        _error_panel(axes["f"], result)
        _area_panel(axes["g"], result)
        _pairs_panel(axes["h"], result)
        maps.legend(handles=legend_handles(result.scenario, trajectories=True),
                    loc="outside lower center", ncols=8 if wide else 4, frameon=False)
        fig.suptitle(_title(result, 160 if wide else 80))
        if path is not None:
            style.save_png(fig, path)
    return fig, axes
