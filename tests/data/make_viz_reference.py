"""Reference images made by the pre-change viz code (commit 0b9e7f9)."""
import sys
from pathlib import Path
import numpy as np
from PIL import Image
import buvc.config.load, buvc.sim
from buvc.viz import animation
from buvc.viz.cells import grid_engine

CASES = {
    "paper-6": ["stop.max_iterations=20", "grid.resolution=0.02"],
    "hole-detour": ["stop.max_iterations=30", "grid.resolution=0.02"],
}
out = Path(sys.argv[1])
for name, over in CASES.items():
    r = buvc.sim.run(buvc.config.load.load(name, over))
    idx = animation.frame_indices(r.iterations, None, 60)
    frames = animation._render_frames(r, idx, grid_engine(r.scenario, r.engine), (6.0, 4.0), 100)
    for k in (0, len(idx) // 2, len(idx) - 1):
        Image.fromarray(frames[k]).save(out / f"{name}-frame{idx[k]}.png", optimize=True)
    r.plot(out / f"{name}-figure.png", dpi=40)
    print(name, r.iterations, idx)
