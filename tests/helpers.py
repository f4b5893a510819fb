"""Random but valid teams and worlds for property tests (seeded, no global RNG)."""

from __future__ import annotations

import numpy as np

from buvc.world.environment import Circle, Environment, Polygon
from buvc.world.robots import Robots


def random_team(
    seed: int,
    n: int,
    env: Environment,
    r_max: float = 0.2,
    lam_max: float = 1.0,
    gap: float = 0.02,
) -> Robots:
    """``n`` robots placed by rejection: inside the free space, clear of each other."""
    rng = np.random.default_rng(seed)
    xmin, ymin, xmax, ymax = env.bounds
    radii = rng.uniform(0.0, r_max, n)
    lams = rng.uniform(0.0, lam_max, n)
    pts: list[np.ndarray] = []
    for i in range(n):
        for _ in range(10_000):
            p = rng.uniform([xmin, ymin], [xmax, ymax])
            if env.clearance(p[None])[0] < radii[i] + gap:
                continue
            if all(np.hypot(*(p - q)) >= radii[i] + radii[j] + gap for j, q in enumerate(pts)):
                pts.append(p)
                break
        else:  # pragma: no cover - the worlds below are roomy enough
            raise RuntimeError("could not place robots")
    return Robots(np.array(pts), radii, lams)


SQUARE = Environment(Polygon.rectangle(0, 0, 5, 5))
WITH_OBSTACLES = Environment(
    Polygon.rectangle(0, 0, 5, 5),
    (Circle((2.5, 3.0), 0.6), Polygon(np.array([[3.8, 0.5], [4.6, 0.5], [4.2, 1.4]]))),
)
WITH_HOLE = Environment(
    Polygon(
        np.array([[0, 0], [5, 0], [5, 5], [0, 5]], float),
        (np.array([[2, 2], [3, 2], [3, 3], [2, 3]], float),),
    )
)
# An edge dent: a U-shaped region (the notch comes in from the top edge).
U_SHAPE = Environment(
    Polygon(np.array([[0, 0], [5, 0], [5, 5], [3, 5], [3, 1.5], [2, 1.5], [2, 5], [0, 5]], float))
)
WORLDS = {"square": SQUARE, "obstacles": WITH_OBSTACLES, "hole": WITH_HOLE, "u": U_SHAPE}
