"""Plots of partitions and runs (needs matplotlib and pillow: ``pip install 'buvc[plot]'``).

Importing this package does not import matplotlib; each function does, on its
own Agg canvas, without pyplot or changes to the global ``rcParams``.

- :func:`plot_cells`: one panel of cells, buffers, obstacles, robots, centroids;
- :func:`plot_run`: the paper's eight-panel figure (a)-(h) of a whole run;
- :func:`animate_run`: a GIF (or MP4 with ffmpeg) of a run.
"""

from __future__ import annotations

from .animation import animate_run, frame_indices
from .cells import plot_cells
from .figure import plot_run

__all__ = ["animate_run", "frame_indices", "plot_cells", "plot_run"]
