"""One panel of the cells: the paper's Figs. 8-13 (a)-(c).

The cells come from the grid engine's label raster, so what is drawn is what
the controller integrates: each cell in its robot's tint, free space that
belongs to no cell (the buffer strips) dark blue, obstacles solid, points a
robot cannot see (with ``cells.visibility`` on) washed out and striped. The
legend, which names only what the panel shows, is :mod:`buvc.viz.legend`.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from . import style
from .legend import hidden_shown, legend_handles

NUMBERS_UP_TO = 20
"""Robots are numbered on the map (as in the bar chart) for teams up to this size."""


def grid_engine(scenario, engine=None):
    """``engine`` if it is a grid engine (it can label points), else a new one.

    Examples
    --------
    >>> import buvc.config.load
    >>> sc = buvc.config.load.load("paper-2", ["grid.resolution=0.05"])
    >>> grid_engine(sc).nx
    100
    """
    if engine is not None and hasattr(engine, "free") and hasattr(engine, "partition"):
        return engine
    from buvc.engines.protocol import make_engine

    return make_engine(scenario, "grid")


def cell_raster(engine, scenario, positions) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The cells at ``positions`` as an image.

    Returns
    -------
    rgba
        ``(ny, nx, 4)`` uint8, row 0 at the bottom (``imshow(origin="lower")``):
        cell tints, ``BUFFER`` for unassigned free space, striped washed-out
        tints for invisible points, transparent outside the free space.
    labels
        ``(ny, nx)`` robot index or -1 (with visibility as the scenario says).
    invisible
        ``(ny, nx)`` bool: in a robot's convex cell and range, free, but hidden
        from it by an obstacle (always empty when visibility is off).
    """
    cells = scenario.cells
    robots = scenario.robots.with_positions(np.asarray(positions, float))
    labels = engine.partition(robots, cells, labels=True).labels
    if cells.visibility:
        seen = engine.partition(robots, replace(cells, visibility=False), labels=True).labels
        invisible = (seen >= 0) & (labels < 0)
    else:
        seen = labels
        invisible = np.zeros(labels.shape, dtype=bool)
    # One lookup: 0 transparent (not free), 1 buffer, 2 + i robot i's tint.
    tints = style.cell_colors(robots.n)
    lut = np.zeros((robots.n + 2, 4))
    lut[1] = [*style.rgb(style.BUFFER), 1.0]
    lut[2:, :3] = tints
    lut[2:, 3] = 1.0
    code = labels + 2
    np.copyto(code, engine.free, where=labels < 0)
    # One 4-byte word a colour: a gather of words, not of (n, 4) rows (7x faster).
    words = np.ascontiguousarray(_to_uint8(lut)).view(np.uint32).ravel()
    rgba = np.take(words, code).view(np.uint8).reshape(*labels.shape, 4)
    if invisible.any():
        rows, cols = np.nonzero(invisible)
        x = engine.x0 + (cols + 0.5) * engine.h
        y = engine.y0 + (rows + 0.5) * engine.h
        period = scenario.environment.size / 60.0
        stripe = (((x + y) / period) % 1.0) < 0.35
        washed = _to_uint8(np.c_[style.lighten(tints, style.INVISIBLE_MIX), np.ones(robots.n)])
        grey = _to_uint8(np.r_[style.rgb(style.INVISIBLE_STRIPE), 1.0])
        rgba[rows, cols] = np.where(stripe[:, None], grey, washed[seen[rows, cols]])
    return rgba, labels, invisible


def _to_uint8(values) -> np.ndarray:
    return np.round(np.asarray(values, float) * 255).astype(np.uint8)


def _ring_path(rings):
    """A compound path: the first ring counter-clockwise, the others (holes) clockwise."""
    from matplotlib.path import Path as MplPath

    verts, codes = [], []
    for k, ring in enumerate(rings):
        r = np.asarray(ring, float)
        area = 0.5 * np.sum(r[:, 0] * np.roll(r[:, 1], -1) - np.roll(r[:, 0], -1) * r[:, 1])
        if (area < 0) == (k == 0):
            r = r[::-1]
        verts.extend([*r, r[0]])
        codes.extend([MplPath.MOVETO] + [MplPath.LINETO] * (len(r) - 1) + [MplPath.CLOSEPOLY])
    return MplPath(np.array(verts), codes)


def draw_world(ax, environment, zorder: float = 2.0) -> dict:
    """Obstacles and region holes (solid) and the region's outline on ``ax``."""
    from matplotlib.patches import Circle, PathPatch

    from buvc.world.environment import Circle as CircleShape

    patches: list[Circle | PathPatch] = []
    for ob in environment.obstacles:
        patch: Circle | PathPatch
        if isinstance(ob, CircleShape):
            patch = Circle(ob.center, ob.radius)
        else:
            patch = PathPatch(_ring_path(ob.rings))
        patches.append(patch)
    for hole in environment.region.holes:
        patches.append(PathPatch(_ring_path([hole])))
    for patch in patches:
        patch.set(facecolor=style.OBSTACLE, edgecolor="black", linewidth=0.8, zorder=zorder)
        ax.add_patch(patch)
    outline = PathPatch(
        _ring_path([environment.region.exterior]),
        fill=False,
        edgecolor=style.REGION_EDGE,
        linewidth=1.2,
        zorder=zorder + 0.5,
    )
    ax.add_patch(outline)
    return {"obstacles": patches, "region": outline}


def frame_axes(ax, environment) -> None:
    """Equal scales, the region's bounding box with a small margin, axis labels."""
    xmin, ymin, xmax, ymax = environment.bounds
    pad = 0.02 * environment.size
    ax.set_xlim(xmin - pad, xmax + pad)
    ax.set_ylim(ymin - pad, ymax + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")


def draw_cells(
    ax,
    scenario,
    engine,
    positions,
    centroids=None,
    trajectories=None,
    numbers: bool | None = None,
    *,
    world: bool = True,
    raster_step: int = 1,
    label_size: float = 7.5,
    smooth: bool = False,
) -> dict:
    """Draw cells, world, robots, uncertainty rings, centroids and trails on ``ax``.

    The building block of :func:`plot_cells`, :func:`buvc.viz.plot_run` and
    :func:`buvc.viz.animate_run`; returns the artists (see :func:`plot_cells`),
    with ``"dynamic"`` listing those that depend on the positions (an
    animation removes them and draws the next frame with ``world=False``).
    ``raster_step`` (odd) shows every k-th grid point only, for small images;
    ``smooth`` resamples the raster anti-aliased; ``label_size`` is the robots'
    numbers' font size.
    """
    from matplotlib.patches import Circle

    positions = np.asarray(positions, float)
    team = scenario.robots
    n = team.n
    env = scenario.environment
    rgba, labels, invisible = cell_raster(engine, scenario, positions)
    art: dict = {"axes": ax, "labels": labels, "invisible_mask": invisible}
    step = max(int(raster_step), 1) | 1  # odd: the kept points are the blocks' centres
    extent = engine.extent
    if step > 1:
        rgba = rgba[step // 2 :: step, step // 2 :: step]
        x0, y0, span = engine.x0, engine.y0, step * engine.h
        extent = (x0, x0 + rgba.shape[1] * span, y0, y0 + rgba.shape[0] * span)
    # ``smooth``: anti-aliased resampling, so cell edges are not stair-stepped when the
    # raster has more points than the image has pixels.
    art["cells"] = ax.imshow(
        rgba,
        origin="lower",
        extent=extent,
        zorder=0,
        interpolation="antialiased" if smooth else "nearest",
    )
    dynamic = [art["cells"]]
    if world:
        art.update(draw_world(ax, env))
    colors = style.robot_colors(n)
    art["trajectories"], art["starts"] = [], []
    if trajectories:
        import matplotlib.patheffects as pe

        # A pale halo keeps dark trails visible on the dark buffer.
        halo = [pe.Stroke(linewidth=2.8, foreground="white", alpha=0.7), pe.Normal()]
        for i, tr in enumerate(trajectories):
            tr = np.asarray(tr, float).reshape(-1, 2)
            (line,) = ax.plot(
                tr[:, 0],
                tr[:, 1],
                color=colors[i % n],
                linewidth=1.4,
                solid_capstyle="round",
                zorder=4,
                path_effects=halo,
            )
            (first,) = ax.plot(
                tr[:1, 0],
                tr[:1, 1],
                "o",
                markersize=4,
                markerfacecolor="white",
                markeredgecolor=colors[i % n],
                markeredgewidth=1.2,
                zorder=4.5,
            )
            art["trajectories"].append(line)
            art["starts"].append(first)
    art["uncertainty"] = []
    if scenario.cells.kind == "buvc":
        for i in range(n):
            rad = style.uncertainty_radius(
                float(team.radii[i]), float(team.uncertainties[i]), env.size
            )
            ring = Circle(
                positions[i], rad, fill=False, edgecolor=style.UNCERTAINTY, linewidth=1.1, zorder=5
            )
            ax.add_patch(ring)
            art["uncertainty"].append(ring)
    art["robots"] = []
    for i in range(n):
        if team.radii[i] > 0:
            body = Circle(
                positions[i],
                float(team.radii[i]),
                facecolor=style.ROBOT,
                edgecolor="white",
                linewidth=0.6,
                zorder=6,
            )
            ax.add_patch(body)
            art["robots"].append(body)
    # A dot at every centre keeps robots visible however small they are.
    (art["robot_markers"],) = ax.plot(
        positions[:, 0],
        positions[:, 1],
        "o",
        color=style.ROBOT,
        markersize=2.5,
        markeredgewidth=0.0,
        zorder=6.5,
    )
    art["centroids"] = None
    if centroids is not None:
        c = np.asarray(centroids, float)
        (art["centroids"],) = ax.plot(
            c[:, 0], c[:, 1], "x", color=style.CENTROID, markersize=6, markeredgewidth=1.6, zorder=7
        )
        dynamic.append(art["centroids"])
    art["numbers"] = []
    if numbers if numbers is not None else n <= NUMBERS_UP_TO:
        import matplotlib.patheffects as pe

        halo = [pe.withStroke(linewidth=2.0, foreground="white")]
        anchors, has, vas = number_layout(scenario, positions, centroids)
        for i in range(n):
            txt = ax.text(
                anchors[i, 0],
                anchors[i, 1],
                str(i),
                fontsize=label_size,
                color="black",
                zorder=8,
                path_effects=halo,
                ha=has[i],
                va=vas[i],
            )
            art["numbers"].append(txt)
    dynamic += [
        *art["trajectories"],
        *art["starts"],
        *art["uncertainty"],
        *art["robots"],
        art["robot_markers"],
        *art["numbers"],
    ]
    art["dynamic"] = dynamic
    if world:
        frame_axes(ax, env)
    return art


def number_layout(scenario, positions, centroids) -> tuple[np.ndarray, list[str], list[str]]:
    """Where the robots' numbers go (:func:`label_places`) and their text alignments."""
    team = scenario.robots
    size = scenario.environment.size
    if scenario.cells.kind == "buvc":
        rings = np.array(
            [
                style.uncertainty_radius(float(r), float(lam), size)
                for r, lam in zip(team.radii, team.uncertainties, strict=True)
            ]
        )
    else:
        rings = np.asarray(team.radii, float)
    anchors, dirs = label_places(positions, rings, centroids, size)
    ha = ["left" if d > 0.3 else ("right" if d < -0.3 else "center") for d in dirs[:, 0]]
    va = ["bottom" if d > 0.3 else ("top" if d < -0.3 else "center") for d in dirs[:, 1]]
    return anchors, ha, va


_DIRECTIONS = np.array(
    [[np.cos(a), np.sin(a)] for a in np.deg2rad([45, 135, -45, -135, 90, 0, 180, -90])]
)
"""Where a robot's number may go, in order of preference (upper right first)."""


def label_places(positions, rings, centroids, size: float) -> tuple[np.ndarray, np.ndarray]:
    """Anchors for the robots' numbers, each just outside its ring and clear of the others.

    Greedy: robot by robot, the direction (of eight) whose anchor is farthest
    from every other robot's ring, every centroid cross and every number
    already placed; the first direction wins ties.

    Returns
    -------
    anchors, directions
        ``(n, 2)`` each: where the text goes and the unit direction from the
        robot (for the text's alignment).

    Examples
    --------
    >>> p = np.array([[0.0, 0.0], [0.4, 0.4]])
    >>> _, d = label_places(p, np.array([0.2, 0.2]), None, 5.0)
    >>> d.round(2).tolist()  # robot 0's upper right is robot 1: it goes upper left
    [[-0.71, 0.71], [0.71, 0.71]]
    """
    p = np.asarray(positions, float).reshape(-1, 2)
    n = len(p)
    rings = np.asarray(rings, float)
    pad = 0.012 * size
    text = 0.025 * size  # about the half-size of a number, in data units
    crosses = np.zeros((0, 2)) if centroids is None else np.asarray(centroids, float)
    anchors = np.zeros((n, 2))
    dirs = np.zeros((n, 2))
    for i in range(n):
        cand = p[i] + _DIRECTIONS * (rings[i] + pad + 0.5 * text)
        others = np.delete(np.arange(n), i)
        score = np.full(len(cand), np.inf)
        if len(others):
            d = np.hypot(*(cand[:, None] - p[None, others]).transpose(2, 0, 1))
            score = np.minimum(score, (d - rings[others][None]).min(axis=1))
        if len(crosses):
            d = np.hypot(*(cand[:, None] - crosses[None]).transpose(2, 0, 1))
            score = np.minimum(score, d.min(axis=1) - 0.5 * text)
        if i:
            d = np.hypot(*(cand[:, None] - anchors[None, :i]).transpose(2, 0, 1))
            score = np.minimum(score, d.min(axis=1) - text)
        best = int(np.argmax(np.minimum(score, text)))  # clear by a label's size is enough
        anchors[i] = cand[best] - _DIRECTIONS[best] * 0.5 * text
        dirs[i] = _DIRECTIONS[best]
    return anchors, dirs


def plot_cells(
    partition,
    scenario,
    path: str | Path | None = None,
    ax=None,
    engine=None,
    trajectories=None,
    title: str | None = None,
    *,
    legend: bool = True,
    numbers: bool | None = None,
    figsize: tuple[float, float] = (7.6, 5.4),
    dpi: float = 120,
):
    """Plot one partition: cells, buffers, obstacles, robots, centroids.

    Parameters
    ----------
    partition
        A :class:`buvc.engines.partition.Partition` (either engine); its ``positions``
        and ``centroids`` are drawn. The cells themselves are recomputed as a
        label raster with the grid ``engine`` at those positions.
    scenario
        The scenario the partition belongs to (world, robots, cell settings).
    path
        Write a PNG here (exactly ``figsize * dpi`` pixels, no time stamp).
    ax
        Draw into these axes instead of a new figure.
    engine
        A :class:`buvc.engines.grid.GridEngine` for the scenario's world (e.g.
        ``result.engine``); built from the scenario when missing.
    trajectories
        Optional list of ``(K, 2)`` arrays, one per robot, drawn in the
        robots' colours.
    title
        Axes title (default: scenario name and cell kind).
    legend
        Add a legend outside the map, to its right.
    numbers
        Number the robots on the map (default: for teams up to 20).

    Returns
    -------
    fig, artists
        ``artists`` holds ``"axes"``, ``"cells"`` (the ``AxesImage``),
        ``"obstacles"``, ``"region"``, ``"robots"`` (``Circle`` patches of the
        true radii), ``"robot_markers"``, ``"uncertainty"`` (``Circle`` rings of
        radius ``r_i (1 + lambda_i)``, drawn for ``buvc`` cells only),
        ``"centroids"``, ``"trajectories"``, ``"numbers"``, ``"legend"``,
        ``"title"``, and the rasters ``"labels"`` and ``"invisible_mask"``.

    Examples
    --------
    >>> import buvc.config.load, buvc.engines.protocol
    >>> sc = buvc.config.load.load("paper-6", ["grid.resolution=0.05"])
    >>> part = buvc.engines.protocol.compute_partition(sc)
    >>> fig, art = plot_cells(part, sc)
    >>> len(art["robots"])
    9
    """
    style.require_matplotlib()
    import matplotlib

    eng = grid_engine(scenario, engine)
    with matplotlib.rc_context(style.rc()):
        own_figure = ax is None
        if ax is None:
            # "compressed": the constrained layout made for fixed-aspect axes.
            fig = style.new_figure(figsize, dpi, layout="compressed")
            # Its default pad let the y label's left edge fall 3 px outside the image.
            fig.get_layout_engine().set(w_pad=0.1)
            ax = fig.add_subplot()
        else:
            fig = ax.figure
        art = draw_cells(
            ax, scenario, eng, partition.positions, partition.centroids, trajectories, numbers
        )
        if title is None:
            title = f"{scenario.name}: {scenario.cells.kind} cells"
        art["title"] = ax.set_title(title)
        art["legend"] = None
        if legend:
            handles = legend_handles(
                scenario,
                bool(trajectories),
                hidden=hidden_shown(art["invisible_mask"], eng, scenario.environment),
            )
            if own_figure:
                # A figure legend "outside" gets its room from the constrained
                # layout; an axes legend anchored outside the axes was cut off.
                art["legend"] = fig.legend(
                    handles=handles, loc="outside right upper", frameon=False
                )
            else:
                art["legend"] = ax.legend(
                    handles=handles,
                    loc="upper left",
                    bbox_to_anchor=(1.02, 1.0),
                    borderaxespad=0.0,
                    frameon=False,
                )
        if path is not None:
            style.save_png(fig, path)
    return fig, art
