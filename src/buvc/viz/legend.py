"""The legend of a cell panel: an entry for what the panel shows, and only that.

A buffer entry only for cells with buffers or ranges, an obstacle entry only where
there are obstacles, and, with visibility on, either the hatching of hidden points
or a line saying why none is drawn (:func:`hidden_shown`). Used by the single panel
(:func:`buvc.viz.plot_cells`), the run figure and the animation.

Examples
--------
>>> hidden_shown(np.zeros((2, 2), bool), None, None)
False
"""

from __future__ import annotations

import numpy as np

from . import style


def hidden_shown(invisible: np.ndarray, engine, environment) -> bool | None:
    """Whether a raster's hidden points show as hatching: ``False`` if there are none,
    ``None`` if there are some but less than one stripe period squared (too small to
    see), ``True`` otherwise."""
    count = int(np.count_nonzero(invisible))
    if count == 0:
        return False
    return True if count * engine.h**2 >= (environment.size / 60.0) ** 2 else None


def legend_handles(scenario, trajectories: bool = False, hidden: bool | None | str = True) -> list:
    """Legend entries for a cell panel of ``scenario`` (only what it shows)."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    c = scenario.cells
    handles: list[Patch | Line2D] = []
    if c.kind != "voronoi" or c.communication_range is not None or c.cell_range is not None:
        handles.append(
            Patch(
                facecolor=tuple(style.rgb(style.BUFFER)),
                edgecolor="none",
                label="buffer / no cell (free space)",
            )
        )
    env = scenario.environment
    if env.obstacles or env.region.holes:
        handles.append(Patch(facecolor=style.OBSTACLE, edgecolor="black", label="obstacle"))
    # ``hidden``: True hatching shown, False nothing hidden, None hidden but too small to
    # see. Say which, rather than list a hatching nobody can find (paper-5, paper-6).
    if scenario.cells.visibility and hidden is True:
        handles.append(
            Patch(
                facecolor=tuple(style.lighten(style.rgb(style.INVISIBLE_STRIPE), 0.5)),
                edgecolor=style.INVISIBLE_STRIPE,
                hatch="////",
                label="not visible (shadowed)",
            )
        )
    elif scenario.cells.visibility:
        text = "no cell point hidden here" if hidden is False else "hidden parts too small to show"
        handles.append(Patch(facecolor="none", edgecolor="none", label=f"visibility on: {text}"))
    handles.append(
        Line2D(
            [],
            [],
            linestyle="none",
            marker="o",
            markersize=8,
            color=style.ROBOT,
            markeredgecolor="white",
            label="robot (true radius r)",
        )
    )
    if scenario.cells.kind == "buvc":
        handles.append(
            Line2D(
                [],
                [],
                linestyle="none",
                marker="o",
                markersize=11,
                markerfacecolor="none",
                markeredgecolor=style.UNCERTAINTY,
                label="uncertainty ring r(1+λ)",
            )
        )
    handles.append(
        Line2D(
            [],
            [],
            linestyle="none",
            marker="x",
            markersize=7,
            markeredgewidth=1.6,
            color=style.CENTROID,
            label="centroid",
        )
    )
    if trajectories:
        handles.append(
            Line2D(
                [],
                [],
                color="0.3",
                linewidth=1.3,
                marker="o",
                markevery=[0],
                markerfacecolor="white",
                markersize=4,
                label="trajectory (from its start)",
            )
        )
    return handles
