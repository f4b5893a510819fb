"""The engine protocol, one entry point to build either engine, and a conformance check.

An *engine* partitions a world's free space among robots (docs/method.md, "Cells,
weights and buffers"). Two implement :class:`Engine`: :class:`buvc.engines.grid.GridEngine`
(grid points and row prefix sums; fast) and :class:`buvc.engines.exact.ExactEngine` (polygons
and quadrature; the reference). Both return a :class:`~buvc.engines.partition.Partition` whose
every field means the same thing, so the drivers, the metrics and the plots work with
either. :func:`check_engine` checks that an implementation keeps the contract.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from buvc.config.scenario import CellSettings, Scenario
from buvc.engines.partition import Partition
from buvc.errors import BuvcError, ContractError, ResourceError
from buvc.world.environment import Environment
from buvc.world.robots import Robots

if TYPE_CHECKING:
    from buvc.engines.grid import GridEngine

__all__ = [
    "ENGINES",
    "Engine",
    "check_engine",
    "checked_grid_engine",
    "compute_partition",
    "make_engine",
]

ENGINES = ("grid", "exact")


@runtime_checkable
class Engine(Protocol):
    """What the drivers (simulation, world, agents) and the metrics need from an engine.

    An engine is built once per world (region, obstacles, density) and is immutable.
    """

    @property
    def environment(self) -> Environment:
        """The world's region and obstacles."""
        ...

    def partition(self, robots: Robots, cells: CellSettings, labels: bool = False) -> Partition:
        """Every robot's cell with its integrals.

        ``labels=True`` asks a rasterising engine for the ``labels`` raster; others
        leave it ``None``.
        """
        ...

    def cell(self, robots: Robots, i: int, cells: CellSettings) -> Partition:
        """Robot ``i``'s cell only, as a one-row partition.

        ``robots`` holds what robot ``i`` knows (itself and its neighbours); row 0 of
        the result is robot ``i``, equal to row ``i`` of :meth:`partition`.
        """
        ...

    def coverage_cost(
        self, robots: Robots, cells: CellSettings, partition: Partition | None = None
    ) -> float:
        """The whole-space coverage cost (see :func:`buvc.core.metrics.coverage_cost`).

        ``partition``, this engine's partition at ``robots``' positions, may be reused.
        """
        ...


def make_engine(
    scenario: Scenario, engine: str = "grid", resolution: float | None = None
) -> Engine:
    """Build (with its one-time set-up) the engine for a scenario's world.

    Parameters
    ----------
    scenario
        The experiment; its environment and density are used.
    engine
        ``"grid"`` or ``"exact"``.
    resolution
        Grid spacing for the grid engine (default: the scenario's).
    """
    if engine == "grid":
        from buvc.engines.grid import GridEngine

        h = scenario.resolution if resolution is None else resolution
        return GridEngine.build(scenario.environment, scenario.density, h)
    if engine == "exact":
        from buvc.engines.exact import ExactEngine

        return ExactEngine(scenario.environment, scenario.density)
    raise BuvcError(f"unknown engine {engine!r}; choose one of {', '.join(ENGINES)}")


def checked_grid_engine(scenario: Scenario) -> GridEngine:
    """A run's grid engine, built only after its memory is checked, and then its density
    (:mod:`buvc.preflight`): a clear :class:`~buvc.errors.ResourceError` otherwise."""
    from buvc.engines.grid import GridEngine
    from buvc.preflight import check_grid, check_mass

    check_grid(scenario)
    try:
        engine = GridEngine.build(scenario.environment, scenario.density, scenario.resolution)
    except MemoryError:
        raise ResourceError(
            "out of memory building the grid; use a coarser grid.resolution"
        ) from None
    check_mass(engine)
    return engine


def compute_partition(
    scenario: Scenario,
    engine: str = "grid",
    resolution: float | None = None,
    robots: Robots | None = None,
    labels: bool = False,
) -> Partition:
    """The cells of ``robots`` (default: the scenario's) in the scenario's world.

    A team passed as ``robots`` is checked as a scenario's robots are (every disc
    in the free space, no two overlapping): :class:`~buvc.errors.ScenarioError`
    otherwise, as ``buvc cells`` refuses the same team.

    Examples
    --------
    >>> import buvc
    >>> from buvc.world.robots import Robots
    >>> sc = buvc.load("paper-6")
    >>> compute_partition(sc, robots=Robots.make([[2.5, 3.0], [1.0, 1.0]]))
    Traceback (most recent call last):
    ...
    buvc.errors.ScenarioError: robots[0]: robot 0 at (2.5, 3) is inside obstacles[0]
    """
    from buvc.config.checks import Ctx
    from buvc.config.placement import check_placement

    eng = make_engine(scenario, engine, resolution)
    if robots is not None:
        check_placement(
            Ctx(), scenario.environment, robots, [f"robots[{i}]" for i in range(robots.n)]
        )
    team = scenario.robots if robots is None else robots
    return eng.partition(team, scenario.cells, labels=labels)


def check_engine(
    engine: Engine, robots: Robots, cells: CellSettings, rtol: float = 1e-9
) -> Partition:
    """Check that ``engine`` keeps the :class:`Engine` contract on one team; return its partition.

    In the spirit of Gymnasium's ``check_env``: the partition has one row per robot
    with the documented shapes; masses and areas are not negative; a massless cell
    has its robot as centroid; ``polygons`` are counter-clockwise convex vertex arrays
    (the pre-obstacle cell, without the range disc) that contain their robot when it
    is not overlapping anyone; ``ranges`` are ``cells.ranges`` (``inf`` when
    unlimited); ``neighbors`` are sorted indices of other robots; :meth:`Engine.cell`
    equals the matching row (``rtol``); the coverage cost is finite.

    Raises
    ------
    buvc.errors.ContractError
        Naming the first rule that does not hold.

    Examples
    --------
    >>> from buvc.world.environment import Polygon
    >>> from buvc.world.density import ConstantDensity
    >>> from buvc.engines.grid import GridEngine
    >>> eng = GridEngine.build(Environment(Polygon.rectangle(0, 0, 2, 1)), ConstantDensity(), 0.1)
    >>> check_engine(eng, Robots.make([[0.5, 0.5], [1.5, 0.5]]), CellSettings()).n
    2
    """
    name = type(engine).__name__

    def need(ok: bool | np.bool_, rule: str) -> None:
        if not ok:
            raise ContractError(f"{name}: {rule}")

    need(isinstance(engine, Engine), "is not an Engine (missing methods)")
    n = robots.n
    part = engine.partition(robots, cells)
    need(isinstance(part, Partition), "partition() must return a Partition")
    need(part.engine in ENGINES, f"unknown Partition.engine {part.engine!r}")
    for field, shape in (
        ("positions", (n, 2)),
        ("areas", (n,)),
        ("masses", (n,)),
        ("centroids", (n, 2)),
        ("costs", (n,)),
        ("ranges", (n,)),
    ):
        value = getattr(part, field)
        need(value is not None and np.shape(value) == shape, f"{field} must have shape {shape}")
    need(
        len(part.neighbors) == n and len(part.polygons) == n,
        "one polygon, one neighbour tuple per robot",
    )
    need(np.all(part.areas >= 0) and np.all(part.masses >= 0), "negative area or mass")
    empty = part.masses == 0
    need(
        np.array_equal(part.centroids[empty], part.positions[empty]),
        "a massless cell must have its robot as centroid",
    )
    want = cells.ranges(robots)
    want = np.full(n, np.inf) if want is None else want
    need(
        np.array_equal(np.asarray(part.ranges), want),
        "ranges must be cells.ranges (inf when unlimited)",
    )
    gaps = _pair_gaps(robots.positions, cells.effective_radii(robots))
    for i in range(n):
        nb = tuple(part.neighbors[i])
        need(
            list(nb) == sorted(set(nb)) and all(0 <= j < n and j != i for j in nb),
            f"neighbors[{i}] must be sorted indices of other robots",
        )
        poly = np.asarray(part.polygons[i], float)
        if len(poly):
            need(
                poly.ndim == 2 and poly.shape[1] == 2 and len(poly) >= 3,
                f"polygons[{i}] must be a (k, 2) vertex array, k >= 3",
            )
            edge = np.roll(poly, -1, axis=0) - poly
            turn = edge[:, 0] * np.roll(edge[:, 1], -1) - edge[:, 1] * np.roll(edge[:, 0], -1)
            scale = float(np.abs(poly).max(initial=1.0)) ** 2
            need(np.all(turn >= -1e-9 * scale), f"polygons[{i}] must be convex and CCW")
            if gaps[i] > 1e-9:
                rel = poly - robots.positions[i]
                side = rel[:, 0] * edge[:, 1] - rel[:, 1] * edge[:, 0]
                need(np.all(side >= -1e-9 * scale), f"polygons[{i}] must contain robot {i}")
        one = engine.cell(robots, i, cells)
        need(isinstance(one, Partition) and one.n == 1, "cell() must return a one-row Partition")
        need(
            np.allclose(one.areas[0], part.areas[i], rtol=rtol, atol=0)
            and np.allclose(one.centroids[0], part.centroids[i], rtol=rtol, atol=rtol),
            f"cell(robots, {i}) differs from row {i} of partition()",
        )
        need(tuple(one.neighbors[0]) == nb, f"cell(robots, {i}) has other neighbours")
    cost = engine.coverage_cost(robots, cells)
    need(np.isfinite(cost) and cost >= 0, "coverage_cost must be finite and >= 0")
    return part


def _pair_gaps(positions: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """Per robot, the smallest ``|p_i - p_j| - r_i - r_j`` (``inf`` alone)."""
    p = np.asarray(positions, float)
    d = np.hypot(*(p[:, None] - p[None]).transpose(2, 0, 1)) - radii[:, None] - radii[None]
    np.fill_diagonal(d, np.inf)
    return d.min(axis=1, initial=np.inf)
