"""The grid and stop-rule lengths of a scenario: their defaults, proportional to the
region, and the check that a grid spacing gives a grid of sensible size.

Lengths a scenario leaves out scale with its region, so that a 5 m room and a 500 m
site both run on defaults (docs/scenarios.md); a spacing too fine is refused with one
that fits.
"""

from __future__ import annotations

import math

import numpy as np

from buvc.config import checks as ck
from buvc.world.environment import Environment

__all__ = ["check_resolution", "default_resolution", "default_tolerance"]


def default_resolution(environment: Environment) -> float:
    """``grid.resolution`` when a scenario gives none: 1/1000 of the region's size.

    Two significant digits; the paper's 5 x 5 region gets its 0.005 (a 1000 x
    1000 grid), a 500 m site 0.5.

    >>> from buvc.world.environment import Environment, Polygon
    >>> default_resolution(Environment(Polygon.rectangle(0, 0, 5, 5)))
    0.005
    >>> default_resolution(Environment(Polygon.rectangle(0, 0, 500, 300)))
    0.5
    """
    return float(f"{environment.size / 1000.0:.2g}")


def default_tolerance(environment: Environment) -> float:
    """``stop.tolerance`` when a scenario gives none: 2e-4 of the region's size.

    The paper's 5 x 5 region gets 1e-3; the tolerance is a distance, so it
    scales with the region as the resolution does.

    >>> from buvc.world.environment import Environment, Polygon
    >>> default_tolerance(Environment(Polygon.rectangle(0, 0, 5, 5)))
    0.001
    """
    return float(f"{environment.size * 2e-4:.2g}")


def check_resolution(
    resolution: float,
    environment: Environment,
    *,
    ctx: ck.Ctx | None = None,
    key: str = "grid.resolution",
) -> float:
    """Check a grid spacing is positive, finite and gives a grid of sensible size."""
    ctx = ctx or ck.Ctx()
    h = ck.length(ctx, resolution, key, gt=0)
    xmin, ymin, xmax, ymax = environment.bounds
    if h >= environment.size:
        raise ctx.error(
            key,
            f"resolution {h:g} is not smaller than the region ({xmax - xmin:g} x {ymax - ymin:g})",
        )
    points = float(np.ceil((xmax - xmin) / h)) * float(np.ceil((ymax - ymin) / h))  # may be inf
    if points > ck.MAX_GRID_POINTS:
        w, d = xmax - xmin, ymax - ymin
        fit = float(f"{math.sqrt(w * d / ck.MAX_GRID_POINTS):.2g}")
        while math.ceil(w / fit) * math.ceil(d / fit) > ck.MAX_GRID_POINTS:
            fit = float(f"{fit * 1.05:.2g}") if fit * 1.05 > fit else fit * 2
        raise ctx.error(
            key,
            f"resolution {h:g} gives {points:.3g} grid points over the "
            f"{w:g} x {d:g} region; at most {ck.MAX_GRID_POINTS:.0e} are allowed: "
            f"use {fit:g} or coarser",
        )
    return h
