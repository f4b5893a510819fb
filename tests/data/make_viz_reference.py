"""Make the reference images of tests/test_viz_pixels.py.

They were made once by the viz code of commit 0b9e7f9, before the animation was
drawn by blitting: ``PYTHONPATH=<a checkout of 0b9e7f9>/src python
tests/data/make_viz_reference.py tests/data``. Frames are 600 x 400 px (figsize
6 x 4 at 100 dpi) and figures at 40 dpi, to keep the files small.
"""

from __future__ import annotations

import sys
from pathlib import Path

CASES = {
    "paper-6": ["stop.max_iterations=20", "grid.resolution=0.02"],
    "hole-detour": ["stop.max_iterations=30", "grid.resolution=0.02"],
}
FRAME_SIZE = (6.0, 4.0)
FRAME_DPI = 100
FIGURE_DPI = 40


def shown_frames(count: int) -> list[int]:
    """Which frames are kept: the first, the middle one and the last."""
    return [0, count // 2, count - 1]


def main(out: Path) -> None:
    from PIL import Image

    import buvc.config.load
    import buvc.sim
    from buvc.viz import animation
    from buvc.viz.cells import grid_engine

    for name, over in CASES.items():
        r = buvc.sim.run(buvc.config.load.load(name, over))
        idx = animation.frame_indices(r.iterations, None, 60)
        eng = grid_engine(r.scenario, r.engine)
        frames = animation._render_frames(r, idx, eng, FRAME_SIZE, FRAME_DPI)
        for k in shown_frames(len(idx)):
            Image.fromarray(frames[k]).save(out / f"{name}-frame{idx[k]}.png", optimize=True)
        r.plot(out / f"{name}-figure.png", dpi=FIGURE_DPI)


if __name__ == "__main__":
    main(Path(sys.argv[1]))
