"""Colours, sizes and the lazy matplotlib import shared by every plot.

Nothing here touches pyplot or the global ``rcParams``: plots build their own
:class:`matplotlib.figure.Figure` on an Agg canvas (:func:`new_figure`) and
apply :func:`rc` only inside a ``matplotlib.rc_context``.

Colour roles (paper Figs. 8-13):

- each cell: a light tint of the robot's colour (:func:`cell_colors`);
  trajectories, error curves and bar edges use the full colour
  (:func:`robot_colors`);
- ``BUFFER``: free space that belongs to no cell (the buffer strips between
  cells and whatever lies outside every cell range), dark blue as the paper;
- ``OBSTACLE``: obstacles and the region's holes, solid charcoal;
- invisible (shadowed) parts of a cell: its tint washed out and striped;
- robots: black discs of their true radius; positioning uncertainty: a red
  ring; centroids: red crosses.
"""

from __future__ import annotations

import colorsys
from types import MappingProxyType

import numpy as np

from ..errors import BuvcError

BUFFER = "#1b2a4a"
OBSTACLE = "#3b3b3b"
REGION_EDGE = "#000000"
ROBOT = "#000000"
UNCERTAINTY = "#e8000b"
CENTROID = "#e8000b"
SAFETY = "#c0392b"
OUTSIDE = "#ffffff"
INVISIBLE_MIX = 0.6
"""How far an invisible pixel's tint is pulled toward white."""

INVISIBLE_STRIPE = "#8a8a8a"
"""The colour of the stripes that mark invisible (shadowed) points."""

TINT = 0.5
"""How far a cell's fill is pulled from the robot colour toward white."""

_STRONG = (
    "#1f77b4",
    "#ff7f0e",
    "#2ca02c",
    "#d62728",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#bcbd22",
    "#17becf",
    "#e6ab02",
    "#7b4173",
    "#637939",
)
"""Distinct robot colours (tab10 without its grey, plus a few); tuples are immutable."""

_RC = MappingProxyType(
    {
        "font.size": 9.0,
        "axes.titlesize": 10.0,
        "axes.labelsize": 9.0,
        "legend.fontsize": 8.0,
        "xtick.labelsize": 8.0,
        "ytick.labelsize": 8.0,
        "figure.titlesize": 12.0,
        "axes.grid": False,
        "hatch.linewidth": 0.6,
        "image.interpolation": "nearest",
        "svg.hashsalt": "buvc",
        "path.simplify": True,
    }
)


def rc() -> dict:
    """A fresh copy of the rcParams every plot uses (for ``matplotlib.rc_context``)."""
    return dict(_RC)


def require_matplotlib():
    """Import and return :mod:`matplotlib`, or raise a clear :class:`BuvcError`."""
    try:
        import matplotlib
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise BuvcError("plotting needs matplotlib and pillow: pip install 'buvc[plot]'") from exc
    return matplotlib


def new_figure(figsize: tuple[float, float], dpi: float, layout: str | None = "constrained"):
    """A pyplot-free figure on its own Agg canvas (headless, no global state).

    Examples
    --------
    >>> fig = new_figure((2, 1), 50)
    >>> fig.canvas.get_width_height()
    (100, 50)
    """
    require_matplotlib()
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=figsize, dpi=dpi, layout=layout)  # type: ignore[arg-type]  # a name
    FigureCanvasAgg(fig)
    return fig


#: The image formats a figure is written in, by file suffix.
IMAGE_FORMATS = {".png": "png", ".svg": "svg", ".pdf": "pdf"}


def image_format(path) -> str:
    """The format a figure at ``path`` is written in, from its suffix.

    A suffix other than ``.png``, ``.svg`` or ``.pdf`` is refused (a file named
    ``x.jpg`` holding PNG bytes would be a silent wrong answer).

    Examples
    --------
    >>> image_format("cells.svg"), image_format("run.PDF")
    ('svg', 'pdf')
    >>> image_format("cells.jpg")
    Traceback (most recent call last):
    ...
    ValueError: cells.jpg: an image file must end in .png, .svg or .pdf
    """
    from pathlib import Path

    fmt = IMAGE_FORMATS.get(Path(path).suffix.lower())
    if fmt is None:
        raise ValueError(f"{Path(path).name}: an image file must end in .png, .svg or .pdf")
    return fmt


def save_png(fig, path) -> None:
    """Write ``fig`` at its own dpi in the format its suffix names (PNG, SVG, PDF).

    The pixel size of a PNG is exactly ``figsize * dpi`` (no tight bounding
    box); no time stamp or software tag is written, so identical figures give
    identical bytes.
    """
    from pathlib import Path

    p = Path(path)
    fmt = image_format(p)
    p.parent.mkdir(parents=True, exist_ok=True)
    # Each backend names its reproducibility keys differently.
    meta = {"png": {"Software": None}, "svg": {"Date": None, "Creator": None}}
    meta["pdf"] = {"CreationDate": None, "Creator": None, "Producer": None}
    fig.savefig(p, format=fmt, dpi=fig.dpi, metadata=meta[fmt])


def _hex_rgb(color: str) -> np.ndarray:
    c = color.lstrip("#")
    return np.array([int(c[k : k + 2], 16) for k in (0, 2, 4)], float) / 255.0


def robot_colors(n: int) -> np.ndarray:
    """``(n, 3)`` RGB colours, one per robot: a fixed palette, then golden-angle hues.

    Examples
    --------
    >>> robot_colors(14).shape
    (14, 3)
    """
    out = [_hex_rgb(c) for c in _STRONG[:n]]
    for k in range(len(out), n):
        hue = (0.61803398875 * k) % 1.0
        sat = 0.75 if k % 2 else 0.6
        val = 0.8 if k % 3 else 0.65
        out.append(np.array(colorsys.hsv_to_rgb(hue, sat, val)))
    return np.array(out, float).reshape(n, 3)


def cell_colors(n: int) -> np.ndarray:
    """``(n, 3)`` light RGB fills of the cells (robot colours tinted toward white)."""
    return lighten(robot_colors(n), TINT)


def lighten(rgb: np.ndarray, amount: float) -> np.ndarray:
    """Blend colours toward white by ``amount`` in [0, 1]."""
    rgb = np.asarray(rgb, float)
    return rgb + (1.0 - rgb) * amount


def rgb(color: str) -> np.ndarray:
    """``"#rrggbb"`` as an RGB array in [0, 1]."""
    return _hex_rgb(color)


def uncertainty_radius(radius: float, uncertainty: float, size: float) -> float:
    """The drawn radius of a robot's positioning-uncertainty ring.

    ``r (1 + lambda)`` for a robot with a body, ``0.05 lambda size`` for a point
    robot (``r = 0``), where ``size`` is the region's larger side: the ring
    grows with lambda and coincides with the body when lambda = 0.

    Examples
    --------
    >>> uncertainty_radius(0.2, 0.5, 5.0)
    0.30000000000000004
    """
    if radius > 0:
        return radius * (1.0 + uncertainty)
    return 0.05 * uncertainty * size
