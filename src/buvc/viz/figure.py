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
from .cells import draw_cells, draw_world, frame_axes, grid_engine
from .legend import hidden_shown, legend_handles

PAIRS_UP_TO = 12
"""Panel (h) draws every pair's distance for teams up to this size, else the gaps."""

TICK_LABELS_UP_TO = 16
"""Panel (g) writes lambda under every bar for teams up to this size."""

ERROR_FLOOR = 1e-6
"""Position errors are drawn no lower than this on the log axis."""

PAIRS_FOR_SWITCHES = 200
"""Neighbour-set switches are marked in (e) and (f) for teams up to this size."""

SWITCH_COLOR = "tab:purple"

FLICKER_SHARE = 0.2
"""Panel (e) explains the flicker when the cells switch in more than this share of iterations."""


def default_intermediate(iterations: int) -> int:
    """The iteration of panel (b): about a quarter of the run.

    Examples
    --------
    >>> default_intermediate(414)
    104
    """
    return int(round(iterations / 4))


def strategy_matters(scenario) -> bool:
    """Whether the obstacle strategy can change a run: obstacles, holes or a dented region.

    The two strategies' figures of one scenario must not carry the same title.

    >>> import buvc
    >>> strategy_matters(buvc.load("u-turn")), strategy_matters(buvc.load("paper-1"))
    (True, False)
    """
    env = scenario.environment
    if env.obstacles or env.region.holes:
        return True
    free = env.free_geometry
    return bool(free.convex_hull.area - free.area > 1e-9 * max(free.area, 1.0))


def _title(result, width: int) -> str:
    sc = result.scenario
    c = sc.cells
    bits = [f"{c.kind} cells", f"n = {sc.robots.n}"]
    if c.communication_range is not None:
        bits.append(f"$r_c$ = {c.communication_range:g}")
    if c.visibility:
        bits.append("visibility")
    bits.append(f"{sc.controller.type.replace('_', ' ')} controller")
    if strategy_matters(sc):
        bits.append(f"obstacles: {sc.obstacle_strategy} strategy")
    if result.converged:
        bits.append(f"converged after {result.iterations} iterations")
    elif result.stalled:
        bits.append(f"stalled after {result.iterations} iterations")
    else:
        series, what = result.stop_series()
        bits.append(
            f"NOT converged: stopped at stop.max_iterations = {result.iterations}, "
            f"{what} {float(series[-1]):.2g} "
            f"(tolerance {sc.stop.tolerance:g})"
        )
    return "\n".join(textwrap.wrap(f"{sc.name}: " + ", ".join(bits), width))


def neighbour_switches(scenario, positions) -> np.ndarray | None:
    """``(K,)`` bool: the set of linked pairs (``|p_i - p_j| <= r_c``) changed since k - 1.

    ``None`` when the range is unlimited or the team too large to list pairs.
    With a limited range, a pair crossing ``r_c`` adds or removes a half-plane
    at once: the cells, centroids and cost jump (the flicker of paper-3).

    Examples
    --------
    >>> import buvc.config.load
    >>> sc = buvc.config.load.load("paper-3")
    >>> p = np.repeat(sc.robots.positions[None], 3, axis=0)
    >>> p[2, 0] = (9.0, 9.0)
    >>> neighbour_switches(sc, p).tolist()
    [False, False, True]
    """
    cells = scenario.cells
    n = scenario.robots.n
    rc = (
        cells.link_ranges(scenario.robots)
        if hasattr(cells, "link_ranges")
        else cells.communication_range
    )
    if rc is None or n < 2 or n > PAIRS_FOR_SWITCHES:
        return None
    rc = np.broadcast_to(np.asarray(rc, float), (n,))
    i, j = np.triu_indices(n, 1)
    limit = np.minimum(rc[i], rc[j])
    if not np.isfinite(limit).any():
        return None
    p = np.asarray(positions, float)
    linked = np.hypot(*(p[:, i] - p[:, j]).transpose(2, 0, 1)) <= limit
    return np.r_[False, np.any(linked[1:] != linked[:-1], axis=1)]


def _switch_rug(ax, switches) -> None:
    """Ticks along the bottom of a time panel where a pair crossed r_c."""
    if switches is None or not switches.any():
        return
    ks = np.flatnonzero(switches)
    ax.vlines(
        ks,
        0.0,
        0.04,
        transform=ax.get_xaxis_transform(),
        color=SWITCH_COLOR,
        linewidth=0.6,
        zorder=3,
        label=f"a pair crosses $r_c$: cells switch ({len(ks)}×, last k = {ks[-1]})",
    )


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
    im = ax.imshow(
        rho,
        origin="lower",
        extent=engine.extent,
        cmap="viridis",
        vmin=0.0,
        vmax=top if top > 0 else 1.0,
        interpolation="nearest",
        zorder=0,
    )
    draw_world(ax, result.scenario.environment)
    frame_axes(ax, result.scenario.environment)
    ax.figure.colorbar(im, ax=ax, shrink=0.85, label="ρ(q)")
    low = float(np.nanmin(rho)) if np.isfinite(rho).any() else 0.0
    ax.set_title(f"(d) density ρ (constant {top:g})" if low == top else "(d) density ρ")


def _cost_panel(ax, result, switches=None) -> None:
    k = np.arange(len(result.costs))
    ax.plot(k, result.costs, color="black", linewidth=1.4, label="F over the cells (Eq. 2)")
    whole = getattr(result, "coverage_costs", None)
    if whole is not None and not np.allclose(whole, result.costs):
        # With buffers or a range the cells leave points out; this one charges every point.
        ax.plot(
            k,
            whole,
            color="tab:blue",
            linestyle="--",
            linewidth=1.2,
            label="whole free space (nearest robot, capped at range)",
        )
    _switch_rug(ax, switches)
    if switches is not None and switches.mean() > FLICKER_SHARE:
        ax.text(
            0.97,
            0.45,
            f"pairs sit at $r_c$ (see h): the cells switch in\n"
            f"{int(switches.sum())} of {len(switches) - 1} steps, so F over the cells "
            "and\nthe errors jump; the whole-space cost is flat",
            transform=ax.transAxes,
            ha="right",
            va="center",
            fontsize="small",
            bbox={"facecolor": "white", "edgecolor": SWITCH_COLOR, "alpha": 0.9},
        )
    if len(ax.get_legend_handles_labels()[0]) > 1:
        ax.legend(loc="upper right", fontsize="small", framealpha=0.85)
    ax.set_xlabel("iteration k")
    ax.set_ylabel("cost")
    ax.set_title("(e) coverage cost")
    ax.grid(True, alpha=0.3)
    ax.set_xlim(0, max(k[-1], 1))


def _error_panel(ax, result, switches=None) -> None:
    """What the stop rule tests: the mean distance to the pursued targets, and the tolerance."""
    from buvc.core.stop_rule import STABLE_ITERATIONS

    k = np.arange(len(result.target_errors))
    colors = style.robot_colors(result.scenario.robots.n)
    each = np.maximum(result.target_errors, ERROR_FLOOR)
    for i in range(each.shape[1]):
        ax.plot(k, each[:, i], color=colors[i], linewidth=0.7, alpha=0.35)
    ax.plot([], [], color="0.6", linewidth=0.7, label=r"each robot $|p_i - t_i|$")
    series, what = result.stop_series()
    mean = np.maximum(series, ERROR_FLOOR)
    ax.plot(k, mean, color="black", linewidth=1.6, label=f"{what}: what the stop rule tests")
    tol = result.scenario.stop.tolerance
    ax.axhline(tol, color=style.SAFETY, linestyle="--", linewidth=1.0, label=f"tolerance {tol:g}")
    if result.converged:
        ax.axvspan(
            k[-1] - STABLE_ITERATIONS + 1 - 0.5,
            k[-1] + 0.5,
            color="tab:green",
            alpha=0.25,
            linewidth=0,
            label=f"below it {STABLE_ITERATIONS} iterations: converged",
        )
    else:
        why = "stalled" if result.stalled else "iteration limit reached"
        ax.plot(
            [k[-1]],
            [mean[-1]],
            "o",
            color=style.SAFETY,
            markersize=5,
            label=f"{why}: {float(series[-1]):.2g}",
        )
    _switch_rug(ax, switches)
    ax.set_yscale("log")
    ax.set_xlabel("iteration k")
    ax.set_ylabel(r"distance to target $|p_i - t_i|$")
    ax.set_title("(f) distance to target (the stop rule)")
    ax.grid(True, which="major", alpha=0.3)
    ax.set_xlim(0, max(k[-1], 1))
    ax.legend(loc="upper right", fontsize="small", framealpha=0.85)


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
        ax.plot(
            k,
            result.pair_gaps,
            color="black",
            linewidth=1.4,
            label=r"min$_{ij}$ $|p_i-p_j| - r_i - r_j$",
        )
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
    ax.plot(
        k,
        d.min(axis=1),
        color="black",
        linewidth=1.5,
        label=f"closest pair (smallest $|p_i - p_j| - r_i - r_j$ = {gap:.3g})",
    )
    safety = np.unique(np.round(team.radii[i] + team.radii[j], 12))
    shown = safety if len(safety) <= 3 else safety[[0, -1]]
    for s in shown:
        ax.axhline(s, color=style.SAFETY, linestyle="--", linewidth=1.0)
    lab = ", ".join(f"{s:g}" for s in shown)
    ax.plot(
        [],
        [],
        color=style.SAFETY,
        linestyle="--",
        linewidth=1.0,
        label=f"safety $r_i + r_j$ = {lab}",
    )
    rc = result.scenario.cells.communication_range
    top = float(d.max())
    if rc is not None and rc < 1.3 * top:
        ax.axhline(
            rc,
            color=SWITCH_COLOR,
            linestyle=":",
            linewidth=1.1,
            label=f"communication range $r_c$ = {rc:g}",
        )
    ax.set_ylim(0.0, 1.4 * top)  # headroom keeps the legend off the curves
    ax.set_ylabel(r"distance $|p_i - p_j|$")
    ax.set_title("(h) distances between robots")
    ax.legend(loc="upper right", frameon=True, framealpha=0.85, ncols=1)


def plot_run(
    result,
    path: str | Path | None = None,
    intermediate: int | None = None,
    *,
    layout: str = "2x4",
    dpi: float = 100,
    engine=None,
):
    """The paper-style eight-panel figure of a run, panels (a)-(h).

    Parameters
    ----------
    result
        A :class:`buvc.core.result.RunResult`.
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
    >>> import buvc.config.load, buvc.sim
    >>> sc = buvc.config.load.load("paper-2", ["stop.max_iterations=4", "grid.resolution=0.05"])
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
        drawn = [
            _cells_panel(axes["a"], result, eng, 0, "a", trails=False),
            _cells_panel(axes["b"], result, eng, mid, "b", trails=True),
            _cells_panel(axes["c"], result, eng, last, "c", trails=True),
        ]
        axes["a"].set_title("(a) initial cells, k = 0")
        axes["c"].set_title(f"(c) final cells, k = {last}")
        _density_panel(axes["d"], result, eng)
        switches = neighbour_switches(result.scenario, result.positions)
        _cost_panel(axes["e"], result, switches)
        _error_panel(axes["f"], result, switches)
        _area_panel(axes["g"], result)
        _pairs_panel(axes["h"], result)
        union = np.logical_or.reduce([a["invisible_mask"] for a in drawn])
        hidden = hidden_shown(union, eng, result.scenario.environment)
        maps.legend(
            handles=legend_handles(result.scenario, trajectories=True, hidden=hidden),
            loc="outside lower center",
            ncols=8 if wide else 4,
            frameon=False,
        )
        fig.suptitle(_title(result, 160 if wide else 80))
        if path is not None:
            style.save_png(fig, path)
    return fig, axes
