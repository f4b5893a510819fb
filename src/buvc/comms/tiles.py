"""Spatial tiles: which robots' states an agent subscribes to (``docs/runtime.md``,
"An agent hears only its neighbours").

The plane is cut into square tiles of side ``size`` (tile ``(0, 0)`` is
``[0, size) x [0, size)``). A robot writes its state on the DDS topic of the tile it is
in (:func:`tile_topic`, one topic per tile); it keeps a writer on every tile within
``hold`` of its position (:meth:`Tiling.writer_tiles`) so that a writer exists, and is
matched, before the robot enters its tile. An agent reads every tile within
``reach + hold`` of its position (:meth:`Tiling.reader_tiles`). Endpoints are dropped
only at twice the distance (hysteresis: a robot on a border does not churn).

The guarantee (the argument is in ``docs/runtime.md``): if each endpoint is matched
within a time in which a robot moves at most ``hold``, an agent hears every robot within
``reach`` of it, at every step.

Pure functions of positions; the DDS side is :mod:`buvc.comms.dds`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

Tile = tuple[int, int]

#: Control steps within which a new DDS endpoint must be matched (``hold`` in steps).
HOLD_STEPS = 3


@dataclass(frozen=True)
class Tiling:
    """The tiles of a run (every process of a run must use the same).

    Parameters
    ----------
    size
        Side of a tile (m).
    reach
        Distance (m) within which an agent hears every robot.
    hold
        How far (m) a robot can move while a new endpoint is being matched.

    Examples
    --------
    >>> t = Tiling(size=1.0, reach=2.7, hold=0.3)
    >>> t.tile_of((0.5, 1.99)), t.tile_of((-0.1, 3.0))
    ((0, 1), (-1, 3))
    >>> sorted(t.writer_tiles((0.5, 0.9)))  # within 0.3 m of the next tile up
    [(0, 0), (0, 1)]
    >>> (0, 3) in t.reader_tiles((0.5, 0.5)), (0, 4) in t.reader_tiles((0.5, 0.5))
    (True, False)
    """

    size: float
    reach: float
    hold: float

    def __post_init__(self) -> None:
        for name in ("size", "reach", "hold"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0) or (name == "size" and value == 0):
                raise ValueError(f"tiling {name} must be a finite number >= 0, got {value!r}")

    def tile_of(self, position: tuple[float, float]) -> Tile:
        """The tile that contains ``position``."""
        return (math.floor(position[0] / self.size), math.floor(position[1] / self.size))

    def writer_tiles(self, position: tuple[float, float], keep: bool = False) -> frozenset[Tile]:
        """Tiles a robot at ``position`` keeps a writer on: within ``hold`` (``keep``:
        within ``2 hold``, those not to drop yet)."""
        return tiles_within(position, self.hold * (2 if keep else 1), self.size)

    def reader_tiles(self, position: tuple[float, float], keep: bool = False) -> frozenset[Tile]:
        """Tiles an agent at ``position`` reads: within ``reach + hold`` (``keep``:
        ``reach + 2 hold``)."""
        return tiles_within(position, self.reach + self.hold * (2 if keep else 1), self.size)

    def hears(self, a: tuple[float, float], b: tuple[float, float]) -> bool:
        """Whether a robot at ``b`` is in a tile an agent at ``a`` reads (right now)."""
        return self.tile_of(b) in self.reader_tiles(a, keep=True)


def tiles_within(position: tuple[float, float], distance: float, size: float) -> frozenset[Tile]:
    """The tiles (side ``size``) whose closed square is within ``distance`` of ``position``.

    >>> sorted(tiles_within((0.5, 0.5), 0.6, 1.0))
    [(-1, 0), (0, -1), (0, 0), (0, 1), (1, 0)]
    """
    x, y = float(position[0]), float(position[1])
    out = []
    for i in range(math.floor((x - distance) / size), math.floor((x + distance) / size) + 1):
        dx = max(i * size - x, 0.0, x - (i + 1) * size)
        for j in range(math.floor((y - distance) / size), math.floor((y + distance) / size) + 1):
            dy = max(j * size - y, 0.0, y - (j + 1) * size)
            if dx * dx + dy * dy <= distance * distance:
                out.append((i, j))
    return frozenset(out)


def tile_name(tile: Tile) -> str:
    """A tile's ROS name token (``n`` for a minus sign).

    >>> tile_name((3, -12))
    'tile_3_n12'
    """
    return "tile_" + "_".join(f"n{-k}" if k < 0 else str(k) for k in tile)


def tile_topic(tile: Tile, namespace: str = "buvc") -> str:
    """The DDS topic of a tile's states (ROS 2 topic ``/<namespace>/tiles/<tile>/state``).

    >>> tile_topic((0, 2))
    'rt/buvc/tiles/tile_0_2/state'
    """
    ns = namespace.strip("/")
    return f"rt/{ns}/tiles/{tile_name(tile)}/state" if ns else f"rt/tiles/{tile_name(tile)}/state"


def robot_pose_topic(robot_id: int, namespace: str = "buvc") -> str:
    """The DDS topic of one robot's poses in a tiled run (the world writes one per robot).

    >>> robot_pose_topic(4)
    'rt/buvc/robot_4/pose'
    """
    ns = namespace.strip("/")
    return f"rt/{ns}/robot_{int(robot_id)}/pose" if ns else f"rt/robot_{int(robot_id)}/pose"


def tiling_for(
    communication_range: float | None,
    max_speed: float,
    dt: float,
    noise: float = 0.0,
    hold_steps: int = HOLD_STEPS,
) -> Tiling | None:
    """The tiling of a run: ``reach`` = the range, two steps of motion and the positioning
    noise of two robots (``noise``: the largest ``lambda R_u``); ``hold`` = ``hold_steps``
    steps at full speed; tiles of a third of ``reach + hold``. ``None`` (no tiles: every
    agent reads every state) for an unlimited range.

    >>> tiling_for(2.5, 1.0, 0.1)
    Tiling(size=1.0, reach=2.7, hold=0.3)
    >>> tiling_for(None, 1.0, 0.1) is None
    True
    """
    if communication_range is None or not math.isfinite(communication_range):
        return None
    step = float(max_speed) * float(dt)
    reach = round(float(communication_range) + 2 * step + 2 * float(noise), 9)
    hold = round(hold_steps * step, 9)
    return Tiling(size=round((reach + hold) / 3, 9), reach=reach, hold=hold)


def scenario_tiling(scenario, noise: float = 0.0) -> Tiling | None:
    """:func:`tiling_for` a scenario's range, speed and step, with positioning noise
    ``noise`` (``R_u``; the largest ``lambda`` of its team). Every process of a run calls
    this with the same arguments (``buvc world``, ``buvc agent``).

    >>> import buvc
    >>> scenario_tiling(buvc.load("paper-3"))  # range 2, v_max 1, dt 0.25
    Tiling(size=1.083333333, reach=2.5, hold=0.75)
    """
    rc = scenario.cells.communication_range
    ctrl = scenario.controller
    lam = max((float(u) for u in scenario.robots.uncertainties), default=0.0)
    return tiling_for(rc, ctrl.max_speed, ctrl.dt, noise * lam)
