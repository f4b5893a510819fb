"""Typed value checks for :mod:`buvc.config.load`: each returns a clean value or raises.

Every check takes a :class:`Ctx` (where the values came from) and the dotted
key of the value, so that errors name the file, key and line. Where the robots
start is checked in :mod:`buvc.config.placement`.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import shapely
from shapely.validation import explain_validity

from buvc.errors import ScenarioError
from buvc.world.environment import Environment
from buvc.world.robots import Robots

if TYPE_CHECKING:
    from shapely.geometry.base import BaseGeometry

    from buvc.config.scenario import CellSettings, ControllerSettings
    from buvc.world.density import Density

__all__ = [
    "Ctx",
    "MAX_COORDINATE",
    "MAX_GRID_POINTS",
    "MAX_NUMBER",
    "MAX_SEED",
    "MIN_RELATIVE_SIZE",
    "boolean",
    "check_reach",
    "choice",
    "density_array",
    "density_scale",
    "exactly_one",
    "extent",
    "integer",
    "is_number",
    "length",
    "map_environment",
    "mapping",
    "number",
    "point",
    "rectangle",
    "ring",
    "sequence",
    "shapely_polygon",
    "string",
    "suggest",
    "type_name",
    "valid",
]

MAX_GRID_POINTS = 10**8
"""Largest grid a scenario may ask for (10,000 x 10,000 points)."""
MAX_NUMBER = 1e100
"""Largest magnitude of any number in a scenario: products of a few stay finite."""
MAX_COORDINATE = 1e9
"""Largest magnitude of a coordinate or length (UTM eastings/northings are < 1e7 m)."""
MIN_RELATIVE_SIZE = 1e-8
"""Smallest region size relative to its coordinates' magnitude (float64 keeps ~1e-16)."""
MIN_DENSITY, MAX_DENSITY = 1e-100, 1e100
"""Range the largest density value over the region must fall in."""
MAX_SEED = 2**63 - 1


@dataclass(frozen=True)
class Ctx:
    """Where raw values came from, to word errors.

    Attributes
    ----------
    source
        The file name shown in errors (``None`` for a Python mapping).
    base_dir
        Folder that relative file names in the scenario are resolved against.
    lines
        ``dotted key -> line number`` in the file.
    overridden
        Key paths set by overrides; errors under them name ``"<override>"``.
    path
        The file the scenario was read from, stored in ``Scenario.source``.
    """

    source: str | None = None
    base_dir: Path | None = None
    lines: Mapping[str, int] = field(default_factory=dict)
    overridden: tuple[str, ...] = ()
    path: str | None = None

    def error(self, key: str | None, message: str, related: Sequence[str] = ()) -> ScenarioError:
        """A :class:`ScenarioError` for ``key``, with its line when known.

        The error names ``"<override>"`` as its source when ``key`` or one of the
        ``related`` keys was set by an override.
        """
        key = key or None
        for k in (key, *related):
            if k is not None and any(
                k == p or k.startswith((p + ".", p + "[")) for p in self.overridden
            ):
                return ScenarioError(message, source="<override>", key=key)
        line = self._line(key)
        return ScenarioError(f"{message} (line {line})" if line else message, self.source, key)

    def _line(self, key: str | None) -> int | None:
        while key:
            if key in self.lines:
                return self.lines[key]
            cut = max(key.rfind("."), key.rfind("["))
            key = key[:cut] if cut > 0 else ""
        return None


def suggest(word: str, choices: Sequence[str]) -> str:
    """``"; did you mean 'x'?"`` for the closest choice, or ``""``."""
    close = difflib.get_close_matches(str(word), list(choices), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


def type_name(value: Any) -> str:
    """A user-facing name of a value's type."""
    if value is None:
        return "null"
    return {
        dict: "mapping",
        list: "list",
        tuple: "list",
        str: "string",
        bool: "boolean",
        int: "integer",
        float: "number",
    }.get(type(value), type(value).__name__)


def is_number(value: Any) -> bool:
    return isinstance(value, int | float | np.integer | np.floating) and not isinstance(
        value, bool | np.bool_
    )


def _show(value: Any) -> str:
    text = repr(value) if isinstance(value, str) else str(value)
    return text if len(text) <= 40 else text[:37] + "..."


def number(
    ctx: Ctx,
    value: Any,
    key: str,
    *,
    gt: float | None = None,
    ge: float | None = None,
    le: float | None = None,
    limit: float = MAX_NUMBER,
) -> float:
    """A finite float, optionally bounded (``> gt``, ``>= ge``, ``<= le``).

    Magnitudes above ``limit`` are refused too, so that sums and products of a
    few scenario values cannot overflow.
    """
    if not is_number(value):
        raise ctx.error(key, f"must be a number, got {type_name(value)} {_show(value)}")
    try:
        v = float(value)
    except OverflowError:
        v = math.inf
    if not math.isfinite(v) and isinstance(value, int | np.integer):
        raise ctx.error(key, f"is too large (at most {limit:g} in magnitude)")
    if not math.isfinite(v):
        raise ctx.error(key, f"must be a finite number, got {v}")
    if gt is not None and not v > gt:
        raise ctx.error(key, f"must be > {gt:g}, got {v:g}")
    if ge is not None and not v >= ge:
        raise ctx.error(key, f"must be >= {ge:g}, got {v:g}")
    if le is not None and not v <= le:
        raise ctx.error(
            key,
            f"must be in [{ge:g}, {le:g}], got {v:g}"
            if ge is not None
            else f"must be <= {le:g}, got {v:g}",
        )
    if abs(v) > limit:
        raise ctx.error(key, f"{v:g} is too large (at most {limit:g} in magnitude)")
    return v


def length(
    ctx: Ctx, value: Any, key: str, *, gt: float | None = None, ge: float | None = None
) -> float:
    """A distance (radius, range, spacing): a number of at most :data:`MAX_COORDINATE`."""
    return number(ctx, value, key, gt=gt, ge=ge, limit=MAX_COORDINATE)


def integer(ctx: Ctx, value: Any, key: str, *, ge: int | None = None, le: int | None = None) -> int:
    """An integer (integral floats such as ``1e3`` accepted), optionally in ``[ge, le]``."""
    if isinstance(value, int | np.integer) and not isinstance(value, bool | np.bool_):
        v = int(value)
    elif is_number(value) and float(value).is_integer():
        v = int(value)
    else:
        raise ctx.error(key, f"must be an integer, got {type_name(value)} {_show(value)}")
    if ge is not None and v < ge:
        raise ctx.error(key, f"must be >= {ge}, got {_show(v)}")
    if le is not None and v > le:
        raise ctx.error(key, f"must be <= {le}, got {_show(v)}")
    return v


def string(ctx: Ctx, value: Any, key: str, *, allow_empty: bool = False) -> str:
    if not isinstance(value, str) or not (allow_empty or value.strip()):
        raise ctx.error(key, f"must be a non-empty string, got {type_name(value)} {_show(value)}")
    return value


def boolean(ctx: Ctx, value: Any, key: str) -> bool:
    if not isinstance(value, bool | np.bool_):
        raise ctx.error(key, f"must be true or false, got {type_name(value)} {_show(value)}")
    return bool(value)


def choice(ctx: Ctx, value: Any, key: str, choices: Sequence[str], what: str) -> str:
    """One of ``choices``, suggesting the closest on a typo."""
    if not isinstance(value, str):
        raise ctx.error(
            key, f"must be one of {', '.join(choices)}, got {type_name(value)} {_show(value)}"
        )
    if value not in choices:
        raise ctx.error(
            key,
            f"unknown {what} {value!r}{suggest(value, choices)} (choose one of "
            f"{', '.join(choices)})",
        )
    return value


def _sub(key: str, k: Any) -> str:
    return f"{key}.{k}" if key else str(k)


def mapping(
    ctx: Ctx, value: Any, key: str, allowed: Sequence[str], required: Sequence[str] = ()
) -> dict:
    """A mapping whose keys are all in ``allowed`` and include ``required``."""
    if value is None and not required:
        return {}
    if not isinstance(value, Mapping):
        raise ctx.error(
            key or None,
            f"must be a mapping with keys {', '.join(allowed)}, got "
            f"{type_name(value)} {_show(value)}",
        )
    for k in value:
        if k not in allowed:
            hint = suggest(k, allowed) or f"; valid keys here: {', '.join(allowed)}"
            raise ctx.error(_sub(key, k), f"unknown key {str(k)!r}{hint}")
    for k in required:
        if k not in value:
            raise ctx.error(key or None, f"missing required key {k!r}")
    return dict(value)


def exactly_one(ctx: Ctx, d: Mapping, key: str, kinds: Sequence[str]) -> str:
    """The one key of ``kinds`` present in ``d``."""
    present = [k for k in kinds if k in d]
    if len(present) != 1:
        got = f"got {' and '.join(map(repr, present))}" if present else "got none"
        raise ctx.error(key, f"give exactly one of {', '.join(map(repr, kinds))} ({got})")
    return present[0]


def sequence(ctx: Ctx, value: Any, key: str, *, nonempty: bool = False) -> list:
    """A list (numpy arrays and tuples accepted)."""
    if isinstance(value, np.ndarray):
        value = list(value)
    if not isinstance(value, list | tuple):
        raise ctx.error(key, f"must be a list, got {type_name(value)} {_show(value)}")
    if nonempty and not value:
        raise ctx.error(key, "must not be empty")
    return list(value)


def point(ctx: Ctx, value: Any, key: str) -> tuple[float, float]:
    """A finite ``[x, y]``."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, list | tuple) or len(value) != 2:
        raise ctx.error(key, f"must be a point [x, y], got {type_name(value)} {_show(value)}")
    return (
        number(ctx, value[0], f"{key}[0]", limit=MAX_COORDINATE),
        number(ctx, value[1], f"{key}[1]", limit=MAX_COORDINATE),
    )


def rectangle(ctx: Ctx, value: Any, key: str) -> tuple[float, float, float, float]:
    """``[xmin, ymin, xmax, ymax]`` with a positive width and height."""
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if not isinstance(value, list | tuple) or len(value) != 4:
        raise ctx.error(
            key, f"must be [xmin, ymin, xmax, ymax], got {type_name(value)} {_show(value)}"
        )
    x0, y0, x1, y1 = (
        number(ctx, v, f"{key}[{i}]", limit=MAX_COORDINATE) for i, v in enumerate(value)
    )
    if not (x0 < x1 and y0 < y1):
        raise ctx.error(
            key,
            f"must be [xmin, ymin, xmax, ymax] with xmin < xmax and "
            f"ymin < ymax, got {[x0, y0, x1, y1]}",
        )
    return x0, y0, x1, y1


def shapely_polygon(ring: np.ndarray) -> BaseGeometry:
    return shapely.Polygon(ring)


def valid(ctx: Ctx, geom: BaseGeometry, key: str, what: str) -> None:
    """Raise unless a shapely geometry is valid, explaining why."""
    if not geom.is_valid:
        raise ctx.error(key, f"{what} do not form a valid polygon: {explain_validity(geom)}")


def ring(ctx: Ctx, value: Any, key: str) -> np.ndarray:
    """A simple polygon outline ``[[x, y], ...]`` of at least 3 distinct vertices."""
    pts = [point(ctx, p, f"{key}[{i}]") for i, p in enumerate(sequence(ctx, value, key))]
    if len(pts) > 1 and pts[0] == pts[-1]:
        pts = pts[:-1]
    if len(pts) < 3:
        raise ctx.error(key, f"a polygon needs at least 3 vertices, got {len(pts)}")
    arr = np.array(pts, float)
    geom = shapely.Polygon(arr)
    if not geom.exterior.is_simple or not geom.is_valid or geom.area <= 0:
        raise ctx.error(key, f"not a simple polygon: {explain_validity(geom)}")
    return arr


def density_array(ctx: Ctx, value: Any, key: str) -> np.ndarray:
    """The ``(ny, nx)`` samples of ``density.array`` (``file:`` or ``values:``)."""
    d = mapping(ctx, value, key, ("file", "values"))
    kind = exactly_one(ctx, d, key, ("file", "values"))
    if kind == "file":
        name = string(ctx, d["file"], f"{key}.file")
        path = Path(name) if Path(name).is_absolute() else (ctx.base_dir or Path.cwd()) / name
        if not path.is_file():
            raise ctx.error(f"{key}.file", f"no such file: {path}")
        try:
            if path.suffix in (".csv", ".txt"):
                arr = np.loadtxt(path, delimiter="," if path.suffix == ".csv" else None, ndmin=2)
            else:
                arr = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as e:
            raise ctx.error(f"{key}.file", f"cannot read {path}: {e}") from None
    else:
        try:
            arr = np.array(d["values"], dtype=float)
        except (TypeError, ValueError):
            raise ctx.error(f"{key}.values", "must be a 2-D array of numbers") from None
    k = f"{key}.{kind}"
    if not isinstance(arr, np.ndarray) or arr.ndim != 2 or arr.size == 0:
        raise ctx.error(k, f"must hold a non-empty 2-D array, got shape {np.shape(arr)}")
    arr = arr.astype(float)
    if not np.all(np.isfinite(arr)):
        raise ctx.error(k, "the density array holds NaN or infinite values")
    if np.any(arr < 0) or not np.any(arr > 0):
        raise ctx.error(k, "density values must be >= 0 and not all zero")
    return arr


def extent(ctx: Ctx, bounds: Sequence[float], key: str) -> None:
    """The region is large enough, relative to its coordinates, for float64 geometry."""
    xmin, ymin, xmax, ymax = bounds
    size = min(xmax - xmin, ymax - ymin)
    scale = max(1.0, *(abs(float(b)) for b in bounds))
    if size < MIN_RELATIVE_SIZE * scale:
        raise ctx.error(
            key,
            f"the region ({xmax - xmin:g} x {ymax - ymin:g}) is too small for "
            f"coordinates of magnitude {scale:g} (at least {MIN_RELATIVE_SIZE:g} "
            "of it)",
        )


def density_scale(
    ctx: Ctx,
    density: Density,
    region: BaseGeometry,
    probes: Sequence[Sequence[float]],
    key: str,
) -> None:
    """The density's largest value over the region is finite and neither over- nor underflows.

    Samples a 65 x 65 lattice over the region's bounding box plus ``probes``
    (e.g. the points of the region closest to each Gaussian's centre).
    """
    xmin, ymin, xmax, ymax = region.bounds
    gx, gy = np.meshgrid(np.linspace(xmin, xmax, 65), np.linspace(ymin, ymax, 65))
    xs = np.concatenate([gx.ravel(), [p[0] for p in probes]])
    ys = np.concatenate([gy.ravel(), [p[1] for p in probes]])
    inside = shapely.intersects_xy(region, xs, ys)
    with np.errstate(all="ignore"):
        values = np.asarray(density(xs[inside], ys[inside]), float)
    top = float(values.max()) if values.size else 0.0
    if not np.all(np.isfinite(values)) or top > MAX_DENSITY:
        raise ctx.error(
            key, f"the density is too large on the region (up to {top:g}; at most {MAX_DENSITY:g})"
        )
    if top < MIN_DENSITY:
        raise ctx.error(
            key,
            f"the density is zero or underflows on the whole region (at most "
            f"{top:g} there, needs {MIN_DENSITY:g}): is its centre far "
            "outside the region?",
        )


def check_reach(
    ctx: Ctx, cells: CellSettings, controller: ControllerSettings, robots: Robots
) -> None:
    """Refuse settings under which robots out of communication range can collide.

    Two robots farther apart than the communication range ``r_c`` do not see
    each other; in one step each moves at most ``min(rho_i, max_speed dt)``
    (its cell range, and every controller's speed cap). They stay apart if
    these reaches plus both radii are at most ``r_c`` (docs/method.md, Safety
    argument). The safe default ``rho_i = r_c / 2 - r_i`` always satisfies it;
    the paper's ``r_c / 2`` does only with a small enough step.
    """
    links = cells.link_ranges(robots)
    ranges = cells.ranges(robots)
    if links is None or ranges is None or robots.n < 2:
        return
    rc = float(np.min(links))  # the team's smallest range bounds every pair's
    if not np.isfinite(rc):
        return
    step = controller.max_speed * controller.dt
    reach = np.minimum(ranges, step) + robots.radii
    if np.sort(reach)[-2:].sum() <= rc * (1 + 1e-12):
        return
    r = float(robots.radii.max())
    raise ctx.error(
        "cells.cell_range",
        f"unsafe: robots just beyond the communication range {rc:g} can collide, because "
        f"each may move min(cell range {float(ranges.max()):g}, max_speed x dt = {step:g}) "
        f"toward the other in one step; use cells.cell_range <= {rc / 2 - r:g} (r_c/2 - r, "
        f"the default) or controller.max_speed <= {(rc / 2 - r) / controller.dt:g}",
        related=("controller.max_speed", "controller.dt", "controller", "cells"),
    )


def map_environment(ctx: Ctx, value: Any, key: str, positions: np.ndarray) -> Environment:
    """The free space of a nav2 map file (path relative to the scenario) holding the robots."""
    from buvc.config.maps import map_environment as environment_of
    from buvc.config.maps import read_map
    from buvc.errors import MapError

    name = string(ctx, value, key)
    path = Path(name) if Path(name).is_absolute() else (ctx.base_dir or Path.cwd()) / name
    try:
        return environment_of(read_map(path), positions)
    except MapError as e:
        raise ctx.error(key, f"map {name}: {e.message}") from None


# Gains a controller type does not read (docs/scenarios.md, "controller").
UNUSED_GAINS = {"unicycle": ("kp", "kd"), "single_integrator": ("kp", "kd")}


def unused_gains(ctx: Ctx, controller: Mapping, kind: str) -> None:
    """Raise for a gain the ``kind`` controller never reads, set in the same file.

    A file that names the type and such a gain gets an error rather than a silent
    no-op; an override of the type (``--set controller.type=...``) keeps the file's
    other gains, for switching controllers.
    """
    if "controller.type" in ctx.overridden or "controller" in ctx.overridden:
        return
    for k in UNUSED_GAINS.get(kind, ()):
        if k in controller:
            raise ctx.error(
                f"controller.{k}",
                f"not used by a {kind} controller (its gain is controller.k); remove it",
            )
