"""Frames by blitting: what does not move drawn once, what moves redrawn in place.

An animation's figure is drawn whole once (its layout then frozen); the
artists that change between frames are then hidden and the figure drawn once
more: that image, the *background*, holds the axes, ticks, legends, the
density and every other still part. Each frame restores the background and
draws, in the order ``Axes.draw`` would, only the artists that change and those
that a full draw paints over them, after updating them in place
(:func:`move_cells`). A frame costs its moving artists, not the figure.

Examples
--------
>>> import matplotlib
>>> from buvc.viz import style
>>> fig = style.new_figure((2, 1), 50, layout=None)
>>> ax = fig.add_subplot()
>>> (line,) = ax.plot([0, 1], [0, 1])
>>> frames = Blit(fig, redraw_after(ax, [line]))
>>> line.set_data([0, 1], [1, 0])
>>> frames.frame().shape
(50, 100, 3)
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence

import numpy as np

from .cells import cell_raster, number_layout


def draw_order(ax) -> list:
    """The artists of ``ax`` in the order ``Axes.draw`` draws them (stable in zorder)."""
    artists = ax.get_children()
    artists.remove(ax.patch)
    if not (ax.axison and ax.get_frame_on()):
        for spine in ax.spines.values():
            artists.remove(spine)
    if not ax.axison:
        artists.remove(ax.xaxis)
        artists.remove(ax.yaxis)
    return sorted(artists, key=lambda a: a.get_zorder())


def redraw_after(ax, moving: Iterable) -> list:
    """``moving`` and every artist ``ax`` draws after the first of them, in draw order.

    A full draw paints those later artists over the moving ones (a legend over a
    curve, the spines over a cursor at the axis), so a frame draws them again.
    """
    moving = {id(a) for a in moving}
    order = draw_order(ax)
    first = next((k for k, a in enumerate(order) if id(a) in moving), len(order))
    return order[first:]


def redraw_only(ax, artists: Iterable) -> list:
    """``artists`` in ``ax``'s draw order: for axes where the moving artists meet
    nothing else drawn after them but ``artists`` (the map: its axis, ticks and
    spines lie outside the region's raster, robots and trails)."""
    keep = {id(a) for a in artists}
    return [a for a in draw_order(ax) if id(a) in keep]


class Blit:
    """A figure's background, and frames drawn on it.

    ``redrawn`` (artists in draw order) are hidden while the background is
    drawn, and drawn again on it by :meth:`frame`. ``over`` are still artists
    that a full draw paints over the moving ones (legends, spines, titles of
    the plots): they are drawn once onto a transparent layer, which each frame
    composites over its moving artists ("over" is associative, so the pixels
    are a full draw's up to rounding). The figure's layout must be fixed
    (``fig.set_layout_engine("none")``) and the figure fully drawn once before.
    """

    def __init__(self, fig, redrawn: Sequence, over: Sequence = ()):
        from matplotlib.text import Text

        self.fig = fig
        self.redrawn = list(redrawn)
        hidden = [*self.redrawn, *over]
        shown = [a.get_visible() for a in hidden]
        # A full draw places the axes' titles from their spines and ticks; with the
        # spines hidden it would move them: keep the places of the first draw.
        texts = [(a, a.get_position()) for a in hidden if isinstance(a, Text)]
        for a in hidden:
            a.set_visible(False)
        canvas = fig.canvas
        canvas.draw()
        self.background = canvas.copy_from_bbox(fig.bbox)
        for a, v in zip(hidden, shown, strict=True):
            a.set_visible(v)
        for a, xy in texts:
            a.set_position(xy)
        self.layer: tuple[slice, slice, np.ndarray, np.ndarray] | None = None
        if over:
            renderer = canvas.get_renderer()
            renderer.clear()
            for a in over:
                a.draw(renderer)
            rgba = np.asarray(renderer.buffer_rgba())
            rows, cols = np.nonzero(rgba[..., 3])
            if len(rows):
                box = (slice(rows.min(), rows.max() + 1), slice(cols.min(), cols.max() + 1))
                part = rgba[box].astype(np.float32)
                alpha = part[..., 3:] / 255.0
                self.layer = (*box, part[..., :3] * alpha, 1.0 - alpha)
            canvas.restore_region(self.background)

    def frame(self) -> np.ndarray:
        """The figure now: the background, the redrawn artists, the layer over them.

        Returns an ``(h, w, 3)`` uint8 array.
        """
        canvas = self.fig.canvas
        canvas.restore_region(self.background)
        renderer = canvas.get_renderer()
        for a in self.redrawn:
            a.draw(renderer)  # an invisible artist draws nothing
        out = np.asarray(canvas.buffer_rgba())[..., :3].copy()
        if self.layer is not None:
            rows, cols, premultiplied, rest = self.layer
            under = out[rows, cols].astype(np.float32)
            out[rows, cols] = np.rint(premultiplied + under * rest).astype(np.uint8)
        return out


def move_cells(
    art: dict, scenario, engine, positions, centroids, trajectories, raster_step: int = 1
) -> dict:
    """Update the artists :func:`buvc.viz.cells.draw_cells` returned to new positions.

    The same picture ``draw_cells`` would draw there, without new artists: the
    raster's data, the trails' and markers' data, the rings' and bodies'
    centres and the numbers' places change in place. Returns ``art`` with the
    new ``"labels"`` and ``"invisible_mask"``.
    """
    positions = np.asarray(positions, float)
    team = scenario.robots
    rgba, labels, invisible = cell_raster(engine, scenario, positions)
    step = max(int(raster_step), 1) | 1
    if step > 1:
        rgba = rgba[step // 2 :: step, step // 2 :: step]
    art["cells"].set_data(rgba)
    art["labels"], art["invisible_mask"] = labels, invisible
    for line, tr in zip(art["trajectories"], trajectories or [], strict=False):
        tr = np.asarray(tr, float).reshape(-1, 2)
        line.set_data(tr[:, 0], tr[:, 1])
    for ring, p in zip(art["uncertainty"], positions, strict=False):
        ring.set_center(p)
    bodies = [i for i in range(team.n) if team.radii[i] > 0]
    for body, i in zip(art["robots"], bodies, strict=True):
        body.set_center(positions[i])
    art["robot_markers"].set_data(positions[:, 0], positions[:, 1])
    if art["centroids"] is not None and centroids is not None:
        c = np.asarray(centroids, float)
        art["centroids"].set_data(c[:, 0], c[:, 1])
    if art["numbers"]:
        anchors, ha, va = number_layout(scenario, positions, centroids)
        for i, txt in enumerate(art["numbers"]):
            txt.set_position(anchors[i])
            txt.set_horizontalalignment(ha[i])
            txt.set_verticalalignment(va[i])
    return art


__all__ = ["Blit", "move_cells", "redraw_after", "redraw_only"]
