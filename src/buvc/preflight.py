"""Resource checks before long work: memory for grids and quadrature, the density's mass.

A scenario that would exhaust memory is refused with a clear
:class:`buvc.errors.ResourceError` naming a setting that fits, before any
array is allocated. The budget is the memory this process may still use:
the smaller of the system's available memory and the process limits
(``ulimit -v``), or ``BUVC_MEMORY_LIMIT`` (bytes, or with a K/M/G suffix)
when set.

Examples
--------
>>> import buvc.config.load
>>> sc = buvc.config.load.load("paper-1")
>>> round(grid_bytes(sc.environment, 0.005) / 2**20)
57
>>> check_grid(sc, 5e-4, budget=2**30)  # doctest: +ELLIPSIS
Traceback (most recent call last):
...
buvc.errors.ResourceError: grid.resolution 0.0005 needs about ... GB for the grid, ... or coarser
"""

from __future__ import annotations

import math
import os
import resource

import numpy as np

from buvc.config.scenario import Scenario
from buvc.world.environment import Environment

from .errors import ResourceError

GRID_BYTES_PER_POINT = 48
"""Grid engine: free mask, float32 density and five float64 prefix sums per point
(measured: 46-48 bytes over 6e6-2.5e7 points), plus the set-up's row blocks."""
GRID_BLOCK_ROWS = 128
EXACT_BYTES_PER_TRIANGLE = 2048
"""Exact engine's adaptive quadrature: corners plus both rules' points and values."""
_BASE_BYTES = 64 * 2**20  # the interpreter, numpy, shapely
TEAM_BYTES_PER_ROBOT = 6 * 2**10
"""A robot's share of one iteration's working set: its padded convex cell, neighbour
tables, the certificate, row sums, targets and the safe step (measured 3.6-5.1 KB a
robot at 10^4-10^5 robots; docs/benchmarks.md, "Memory per robot")."""
RECORD_BYTES_PER_ROBOT_ITERATION = 128
"""The run's record of one robot in one iteration: position, estimate, target,
centroid, area, mass, errors, flags (measured 104-129 bytes)."""


def _parse_size(text: str) -> int:
    text = text.strip().upper().removesuffix("B")
    scale = {"K": 2**10, "M": 2**20, "G": 2**30, "T": 2**40}.get(text[-1:], 1)
    return int(float(text[:-1] if scale > 1 else text) * scale)


def memory_budget() -> int:
    """Bytes this process may still allocate (see the module's docstring)."""
    env = os.environ.get("BUVC_MEMORY_LIMIT")
    if env:
        try:
            return _parse_size(env)
        except ValueError:
            raise ResourceError(f"BUVC_MEMORY_LIMIT={env!r}: expected bytes, e.g. 2G") from None
    limits = []
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    limits.append(int(line.split()[1]) * 1024)
    except OSError:
        pass
    for which in ("RLIMIT_AS", "RLIMIT_DATA"):
        soft = resource.getrlimit(getattr(resource, which))[0]
        if soft != resource.RLIM_INFINITY:
            limits.append(soft - _used_bytes())
    return max(min(limits), 0) if limits else 2**62


def _used_bytes() -> int:
    try:
        with open("/proc/self/statm", encoding="ascii") as f:
            return int(f.read().split()[0]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError):
        return _BASE_BYTES


def _show(nbytes: float) -> str:
    """Bytes for a person: two significant digits, never an exponent.

    >>> _show(113 * 2**20), _show(1.5 * 2**30), _show(2048)
    ('113 MB', '1.5 GB', '2 KB')
    """
    for unit, scale in (("GB", 2**30), ("MB", 2**20), ("KB", 2**10)):
        if nbytes >= scale or unit == "KB":
            v = nbytes / scale
            return f"{v:.0f} {unit}" if v >= 10 else f"{v:.2g} {unit}"
    raise AssertionError  # pragma: no cover


def grid_bytes(environment: Environment, resolution: float) -> float:
    """Estimated peak bytes of a grid engine at ``resolution`` over ``environment``."""
    xmin, ymin, xmax, ymax = environment.bounds
    nx = math.ceil((xmax - xmin) / resolution)
    ny = math.ceil((ymax - ymin) / resolution)
    block = 12 * 8 * nx * min(ny, GRID_BLOCK_ROWS)  # meshgrid, mask, density, products
    return float(nx) * ny * GRID_BYTES_PER_POINT + block


def team_bytes(robots: int, iterations: int) -> float:
    """Estimated peak bytes a team of ``robots`` costs a run of ``iterations`` (no grid).

    >>> round(team_bytes(100_000, 3) / 2**20)
    623
    """
    return float(robots) * (TEAM_BYTES_PER_ROBOT + RECORD_BYTES_PER_ROBOT_ITERATION * iterations)


def check_team(scenario: Scenario, *, budget: int | None = None) -> None:
    """Refuse a team whose run, grid included, would not fit in memory.

    The record is counted for ``stop.max_iterations`` (a run may need them all); the
    error names the largest team that fits and the iteration limit that would.

    >>> import buvc
    >>> sc = buvc.load("paper-2", ["stop.max_iterations=100000"])
    >>> check_team(sc, budget=2**30)
    >>> check_team(sc, budget=100 * 2**20)  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    buvc.errors.ResourceError: a team of 9 robots needs about 110 MB for 100000 iterations, ...
    """
    budget = memory_budget() if budget is None else budget
    n, its = scenario.robots.n, scenario.stop.max_iterations
    grid = grid_bytes(scenario.environment, scenario.resolution)
    team = team_bytes(n, its)
    if grid + team <= budget:
        return
    room = budget - grid
    if room <= 0:
        raise ResourceError(
            f"the grid alone needs about {_show(grid)} ({scenario.resolution:g} spacing), "
            f"more than the {_show(budget)} available; use a coarser grid.resolution"
        )
    fit = int(room // (TEAM_BYTES_PER_ROBOT + RECORD_BYTES_PER_ROBOT_ITERATION * its))
    iters = int((room - n * TEAM_BYTES_PER_ROBOT) // (n * RECORD_BYTES_PER_ROBOT_ITERATION))
    other = f", or stop.max_iterations {iters} for this team" if iters >= 1 else ""
    raise ResourceError(
        f"a team of {n} robots needs about {_show(team)} for {its} iterations, plus "
        f"{_show(grid)} for the grid: more than the {_show(budget)} available; at most "
        f"{fit} robots fit{other}"
    )


def _nice_up(x: float) -> float:
    """The smallest of 1, 1.2, 1.6, 2, 2.5, 3, 4, 5, 6, 8 (x 10^k) at least ``x``."""
    k = math.floor(math.log10(x))
    for m in (1, 1.2, 1.6, 2, 2.5, 3, 4, 5, 6, 8, 10):
        if m * 10**k >= x * (1 - 1e-12):
            return m * 10**k
    return 10.0 ** (k + 1)  # pragma: no cover


def check_grid(
    scenario: Scenario,
    resolution: float | None = None,
    *,
    key: str = "grid.resolution",
    budget: int | None = None,
) -> None:
    """Refuse a grid that would not fit in memory, naming a resolution that fits."""
    h = scenario.resolution if resolution is None else float(resolution)
    budget = memory_budget() if budget is None else budget
    need = grid_bytes(scenario.environment, h)
    if need <= budget:
        return
    fit = _nice_up(h * math.sqrt(need / max(budget, 1.0)))
    while grid_bytes(scenario.environment, fit) > budget and fit < scenario.environment.size:
        fit = _nice_up(fit * 1.01)
    raise ResourceError(
        f"{key} {h:g} needs about {_show(need)} for the grid, more than the "
        f"{_show(budget)} available; use {fit:.2g} or coarser"
    )


def check_exact(scenario: Scenario, *, budget: int | None = None) -> None:
    """Refuse the exact engine when its quadrature would not fit in memory.

    Non-polynomial densities are integrated on triangles first refined to the
    density's length scale ``s``: about ``4 A / s^2`` of them over area ``A``.
    :class:`buvc.engines.exact.ExactEngine` runs this check when it is built, so
    every command and library call that uses it refuses before the work.
    """
    check_exact_world(scenario.environment, scenario.density, budget=budget)


def check_exact_world(environment: Environment, density, *, budget: int | None = None) -> None:
    """:func:`check_exact` for an environment and a density (no scenario needed)."""
    s = getattr(density, "length_scale", None)
    if s is None or getattr(density, "polynomial_degree", None) is not None:
        return
    budget = memory_budget() if budget is None else budget
    area = environment.region.to_shapely().area
    triangles = 4.0 * area / max(float(s), 1e-300) ** 2
    need = triangles * EXACT_BYTES_PER_TRIANGLE
    if need > budget:
        raise ResourceError(
            f"the exact engine would integrate the density (length scale {s:.3g}) "
            f"on about {triangles:.2g} triangles, {_show(need)}, more than the "
            f"{_show(budget)} available; use --engine grid"
        )


def check_mass(engine) -> None:
    """The density has a positive, finite mass on the grid's free points."""
    rows = engine.prefix.reshape(engine.ny, engine.nx + 1, 5)[:, -1, 1]
    with np.errstate(all="ignore"):
        mass = float(rows.sum()) * engine.h * engine.h
    if not np.isfinite(mass):
        raise ResourceError(
            "the density's mass over the free space overflows; scale the density down"
        )
    if mass <= 0.0:
        raise ResourceError(
            "the density is zero at every free grid point (it underflows, or "
            "its peaks lie inside obstacles or between grid points); use a "
            "finer grid.resolution or a wider density"
        )


__all__ = [
    "check_exact",
    "check_exact_world",
    "check_grid",
    "check_team",
    "check_mass",
    "grid_bytes",
    "memory_budget",
]
