"""Load and validate scenarios from YAML files, built-in names or Python dicts.

The file format is docs/scenarios.md. Every mistake raises
:class:`buvc.errors.ScenarioError` naming the file (or ``"<override>"``), the
dotted key (``robots.positions[3]``) and what is wrong, with the line number
when the value came from a file.

Examples
--------
>>> sc = load("paper-3", ["cells.kind=buffered"])
>>> sc.cells.kind, sc.robots.n, sc.cells.communication_range
('buffered', 9, 2.0)
>>> load({"domain": {"rectangle": [0, 0, 1, 1]}, "robots": {"positions": [[0.5, 0.5]]}}).name
'scenario'
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import shapely

from buvc.config import checks as ck
from buvc.config.builtins import builtin_names, builtin_path
from buvc.config.cell_kinds import CELL_KINDS
from buvc.config.grid import check_resolution, default_resolution, default_tolerance
from buvc.config.overrides import apply_overrides_paths
from buvc.config.placement import check_placement
from buvc.config.safe_yaml import parse_yaml
from buvc.config.scenario import (
    CONTROLLER_TYPES,
    OBSTACLE_STRATEGIES,
    STOP_RULES,
    CellSettings,
    ControllerSettings,
    Scenario,
    StopSettings,
)
from buvc.errors import ScenarioError
from buvc.world.density import (
    ArrayDensity,
    ConstantDensity,
    Density,
    GaussianDensity,
    LinearDensity,
    MixtureComponent,
    MixtureDensity,
)
from buvc.world.environment import Circle, Environment, Polygon
from buvc.world.localization import MODELS as LOCALIZATION_MODELS
from buvc.world.localization import LocalizationSettings
from buvc.world.robots import Robots

TOP_KEYS = (
    "name",
    "description",
    "seed",
    "domain",
    "obstacles",
    "density",
    "robots",
    "cells",
    "grid",
    "controller",
    "obstacle_strategy",
    "obstacle_step",
    "stop",
    "localization",
)
DENSITY_KINDS = ("constant", "gaussian", "mixture", "linear", "array")
OBSTACLE_KINDS = ("circle", "rectangle", "polygon")
MAX_ITERATIONS = 10**8


def _read(source: str | Path | Mapping, base_dir: str | Path | None) -> tuple[dict, ck.Ctx, str]:
    """The raw mapping of a source, its error context and its default name."""
    if isinstance(source, Mapping):
        base = Path(base_dir) if base_dir is not None else Path.cwd()
        return copy.deepcopy(dict(source)), ck.Ctx(base_dir=base), "scenario"
    if not isinstance(source, str | Path):
        raise ScenarioError(
            f"a scenario is a file path, a built-in name or a dict, not {type(source).__name__}"
        )
    path, name, label = Path(source), Path(source).stem, str(source)
    if not path.exists() and isinstance(source, str) and source in builtin_names():
        path, name, label = builtin_path(source), source, source
    elif not path.exists():
        hint = ""
        if isinstance(source, str) and path.suffix not in (".yaml", ".yml") and "/" not in source:
            hint = (
                ck.suggest(source, builtin_names())
                or "; `buvc scenarios` lists the built-in scenarios"
            )
            raise ScenarioError(f"no such file or built-in scenario{hint}", source=label)
        raise ScenarioError("no such file", source=label)
    elif path.is_dir():
        raise ScenarioError("is a directory, not a scenario file", source=label)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as e:
        raise ScenarioError(f"cannot read the file: {e}", source=label) from None
    raw, lines = parse_yaml(text, label)
    if raw is None:
        raise ScenarioError("the scenario file is empty", source=label)
    if not isinstance(raw, dict):
        raise ScenarioError(
            "a scenario file must be a mapping of keys (domain, robots, ...), "
            f"not a {ck.type_name(raw)}",
            source=label,
        )
    ctx = ck.Ctx(source=label, base_dir=path.resolve().parent, lines=lines, path=str(path))
    return raw, ctx, name


# --------------------------------------------------------------------------- loading


def load(
    source: str | Path | Mapping,
    overrides: list[str] | Mapping | None = None,
    *,
    base_dir: str | Path | None = None,
) -> Scenario:
    """Load and validate a scenario.

    Parameters
    ----------
    source
        A YAML file path, a built-in scenario name (:func:`builtin_names`) or a
        mapping in the file format (numpy arrays allowed, e.g.
        ``{"density": {"array": {"values": arr}}}``).
    overrides
        ``key.path=value`` strings or a mapping, see :func:`apply_overrides`.
    base_dir
        For mapping sources: the folder relative ``density.array.file`` paths
        are resolved against (default: the working directory).

    Raises
    ------
    ScenarioError
        For any invalid value, with ``source`` and ``key`` set.
    """
    raw, ctx, name = _read(source, base_dir)
    raw, paths = apply_overrides_paths(raw, overrides)
    return build(raw, replace(ctx, overridden=paths), default_name=name)


def build(raw: Mapping, ctx: ck.Ctx | None = None, default_name: str = "scenario") -> Scenario:
    """Validate a raw scenario mapping and build the :class:`Scenario`."""
    ctx = ctx or ck.Ctx(base_dir=Path.cwd())
    raw = ck.mapping(ctx, raw, "", TOP_KEYS, required=("domain", "robots"))
    name = ck.string(ctx, raw.get("name", default_name), "name")
    description = ""
    if "description" in raw:
        description = ck.string(ctx, raw["description"], "description", allow_empty=True)
    robots, keys = _robots(ctx, raw["robots"])
    region, walls = _domain(ctx, raw["domain"], robots.positions)
    env = Environment(region, walls + _obstacles(ctx, raw.get("obstacles"), region))
    check_placement(ctx, env, robots, keys)
    grid = ck.mapping(ctx, raw.get("grid", {}), "grid", ("resolution",))
    resolution = default_resolution(env)
    if grid.get("resolution") is not None:
        resolution = ck.length(ctx, grid["resolution"], "grid.resolution", gt=0)
    check_resolution(resolution, env, ctx=ctx)
    density = _density(ctx, raw.get("density"), env.bounds)
    ck.density_scale(ctx, density, region.to_shapely(), _density_probes(density, region), "density")
    cells = _cells(ctx, raw.get("cells", {}))
    controller = _controller(ctx, raw.get("controller", {}))
    ck.check_reach(ctx, cells, controller, robots)
    return Scenario(
        name=name,
        description=description,
        environment=env,
        robots=robots,
        density=density,
        cells=cells,
        resolution=resolution,
        controller=controller,
        obstacle_strategy=ck.choice(
            ctx,
            raw.get("obstacle_strategy", "project"),
            "obstacle_strategy",
            OBSTACLE_STRATEGIES,
            "strategy",
        ),
        obstacle_step=(
            None
            if raw.get("obstacle_step") is None
            else ck.length(ctx, raw["obstacle_step"], "obstacle_step", gt=0)
        ),
        stop=_stop(ctx, raw.get("stop", {}), env),
        localization=_localization(ctx, raw.get("localization", {})),
        seed=ck.integer(ctx, raw.get("seed", 0), "seed", ge=0, le=ck.MAX_SEED),
        source=ctx.path,
    )


def _domain(
    ctx: ck.Ctx, raw: Any, positions: np.ndarray
) -> tuple[Polygon, tuple[Circle | Polygon, ...]]:
    """The region and, for a ``map`` domain, the obstacles the map holds."""
    if isinstance(raw, Mapping) and "map" in raw:
        ck.mapping(ctx, raw, "domain", ("map",))
        env = ck.map_environment(ctx, raw["map"], "domain.map", positions)
        return env.region, env.obstacles
    return _region(ctx, raw), ()


def _region(ctx: ck.Ctx, raw: Any) -> Polygon:
    d = ck.mapping(ctx, raw, "domain", ("rectangle", "polygon", "holes", "map"))
    kind = ck.exactly_one(ctx, d, "domain", ("rectangle", "polygon"))
    if kind == "rectangle":
        ext = Polygon.rectangle(*ck.rectangle(ctx, d["rectangle"], "domain.rectangle")).exterior
    else:
        ext = ck.ring(ctx, d["polygon"], "domain.polygon")
    shell = ck.shapely_polygon(ext)
    holes = []
    for i, h in enumerate(ck.sequence(ctx, d.get("holes", []), "domain.holes")):
        ring = ck.ring(ctx, h, f"domain.holes[{i}]")
        if not shell.contains(ck.shapely_polygon(ring)):
            raise ctx.error(f"domain.holes[{i}]", "the hole is not inside the region's outline")
        holes.append(ring)
    region = Polygon(ext, tuple(holes))
    ck.extent(ctx, region.to_shapely().bounds, "domain")
    ck.valid(ctx, region.to_shapely(), "domain.holes", "the holes")
    return region


def _obstacles(ctx: ck.Ctx, raw: Any, region: Polygon) -> tuple[Circle | Polygon, ...]:
    out: list[Circle | Polygon] = []
    circles: list[int] = []  # checked against the region all at once, below
    area = region.to_shapely()
    for i, item in enumerate(ck.sequence(ctx, raw if raw is not None else [], "obstacles")):
        key = f"obstacles[{i}]"
        d = ck.mapping(ctx, item, key, OBSTACLE_KINDS)
        kind = ck.exactly_one(ctx, d, key, OBSTACLE_KINDS)
        key = f"{key}.{kind}"
        shape: Circle | Polygon
        if kind == "circle":
            c = ck.mapping(ctx, d[kind], key, ("center", "radius"), required=("center", "radius"))
            shape = Circle(
                ck.point(ctx, c["center"], f"{key}.center"),
                ck.length(ctx, c["radius"], f"{key}.radius", gt=0),
            )
        elif kind == "rectangle":
            shape = Polygon.rectangle(*ck.rectangle(ctx, d[kind], key))
        else:
            shape = Polygon(ck.ring(ctx, d[kind], key))
        if isinstance(shape, Circle):
            circles.append(i)
        elif shape.to_shapely().intersection(area).area <= 0:
            raise ctx.error(key, "the obstacle lies entirely outside the region")
        out.append(shape)
    if circles:
        # A disc misses the region iff its centre is at least its radius away
        # from it (one vectorised distance, not a polygon per circle).
        discs = [o for o in out if isinstance(o, Circle)]
        centres = np.array([d.center for d in discs], dtype=float)
        radii = np.array([d.radius for d in discs], dtype=float)
        gap = shapely.distance(area, shapely.points(centres))
        outside = np.flatnonzero(gap >= radii)
        if len(outside):
            key = f"obstacles[{circles[int(outside[0])]}].circle"
            raise ctx.error(key, "the obstacle lies entirely outside the region")
    return tuple(out)


def _density(ctx: ck.Ctx, raw: Any, bounds: tuple[float, float, float, float]) -> Density:
    if raw is None:
        return ConstantDensity()
    if ck.is_number(raw):
        return ConstantDensity(ck.number(ctx, raw, "density", gt=0))
    d = ck.mapping(ctx, raw, "density", DENSITY_KINDS)
    kind = ck.exactly_one(ctx, d, "density", DENSITY_KINDS)
    key, v = f"density.{kind}", d[kind]
    if kind == "constant":
        return ConstantDensity(ck.number(ctx, v, key, gt=0))
    if kind == "gaussian":
        g = ck.mapping(ctx, v, key, ("center", "a", "b", "delta"), required=("center",))
        a, b, delta = (
            ck.number(ctx, g.get(k, 1.0), f"{key}.{k}", gt=0) for k in ("a", "b", "delta")
        )
        return GaussianDensity(ck.point(ctx, g["center"], f"{key}.center"), a, b, delta)
    if kind == "mixture":
        comps = []
        for i, c in enumerate(ck.sequence(ctx, v, key, nonempty=True)):
            k = f"{key}[{i}]"
            c = ck.mapping(ctx, c, k, ("center", "sigma", "weight"), required=("center", "sigma"))
            comps.append(
                MixtureComponent(
                    ck.point(ctx, c["center"], f"{k}.center"),
                    ck.number(ctx, c["sigma"], f"{k}.sigma", gt=0),
                    ck.number(ctx, c.get("weight", 1.0), f"{k}.weight", ge=0),
                )
            )
        if not any(c.weight > 0 for c in comps):
            raise ctx.error(key, "every component has weight 0: the density is zero everywhere")
        return MixtureDensity(tuple(comps))
    if kind == "linear":
        g = ck.mapping(ctx, v, key, ("gradient", "offset"))
        rho = LinearDensity(
            ck.point(ctx, g.get("gradient", [0.0, 0.0]), f"{key}.gradient"),
            ck.number(ctx, g.get("offset", 1.0), f"{key}.offset"),
        )
        xmin, ymin, xmax, ymax = bounds
        if np.max(rho(np.array([xmin, xmax, xmin, xmax]), np.array([ymin, ymin, ymax, ymax]))) <= 0:
            raise ctx.error(key, "the linear density is zero on the whole region")
        return rho
    return ArrayDensity(ck.density_array(ctx, v, key), bounds)


def _density_probes(density: Density, region: Polygon) -> list[tuple[float, float]]:
    """Points of the region closest to each Gaussian centre (where the density peaks)."""
    import shapely.ops

    centres = (
        [density.center]
        if isinstance(density, GaussianDensity)
        else [c.center for c in density.components]
        if isinstance(density, MixtureDensity)
        else []
    )
    geom = region.to_shapely()
    out = []
    for c in centres:
        near = shapely.ops.nearest_points(geom, shapely.Point(c))[0]
        out.append((near.x, near.y))
    return out


def _robots(ctx: ck.Ctx, raw: Any) -> tuple[Robots, list[str]]:
    d = ck.mapping(ctx, raw, "robots", ("defaults", "positions", "list"))
    defaults = ck.mapping(
        ctx,
        d.get("defaults", {}),
        "robots.defaults",
        ("radius", "uncertainty", "communication_range", "heading"),
    )
    r0 = ck.length(ctx, defaults.get("radius", 0.0), "robots.defaults.radius", ge=0)
    lam0 = ck.number(
        ctx, defaults.get("uncertainty", 0.0), "robots.defaults.uncertainty", ge=0, le=1
    )
    rc0 = _range(ctx, defaults.get("communication_range"), "robots.defaults.communication_range")
    h0 = _heading(ctx, defaults.get("heading"), "robots.defaults.heading")
    kind = ck.exactly_one(ctx, d, "robots", ("positions", "list"))
    items = ck.sequence(ctx, d[kind], f"robots.{kind}")
    if not items:
        raise ctx.error(f"robots.{kind}", "the robot list is empty")
    keys = [f"robots.{kind}[{i}]" for i in range(len(items))]
    if kind == "positions":
        pos = [ck.point(ctx, p, k) for p, k in zip(items, keys, strict=True)]
        team = Robots.make(pos, r0, lam0)
        return Robots(
            team.positions,
            team.radii,
            team.uncertainties,
            None if rc0 is None else np.full(team.n, rc0),
            None if h0 is None else np.full(team.n, h0),
        ), keys
    pos, radii, lams, rcs, hs = [], [], [], [], []
    for item, k in zip(items, keys, strict=True):
        m = ck.mapping(
            ctx,
            item,
            k,
            ("position", "radius", "uncertainty", "communication_range", "heading"),
            required=("position",),
        )
        pos.append(ck.point(ctx, m["position"], f"{k}.position"))
        radii.append(ck.length(ctx, m.get("radius", r0), f"{k}.radius", ge=0))
        lams.append(ck.number(ctx, m.get("uncertainty", lam0), f"{k}.uncertainty", ge=0, le=1))
        rcs.append(_range(ctx, m.get("communication_range"), f"{k}.communication_range"))
        hs.append(_heading(ctx, m.get("heading", h0), f"{k}.heading"))
    # Per-robot ranges r_c,i (docs/method.md, Range): a robot without one takes the
    # default, else (NaN here) the cells' communication_range, else unlimited.
    rc: np.ndarray | None = None
    if rc0 is not None or any(x is not None for x in rcs):
        fill = np.nan if rc0 is None else rc0
        rc = np.array([fill if x is None else x for x in rcs], float)
    headings = None if all(h is None for h in hs) else np.array([h or 0.0 for h in hs])
    return Robots(np.array(pos), np.array(radii), np.array(lams), rc, headings), keys


def _heading(ctx: ck.Ctx, value: Any, key: str) -> float | None:
    """A start heading (rad, map frame, from +x counter-clockwise): ``None`` if not given."""
    return None if value is None else ck.number(ctx, value, key, ge=-math.tau, le=math.tau)


def _range(ctx: ck.Ctx, value: Any, key: str) -> float | None:
    """A per-robot communication range: ``None`` (not given) or a number > 0."""
    return None if value is None else ck.length(ctx, value, key, gt=0)


def _cells(ctx: ck.Ctx, raw: Any) -> CellSettings:
    keys = ("kind", "communication_range", "cell_range", "visibility")
    d = ck.mapping(ctx, raw, "cells", keys)
    kw: dict[str, Any] = {}
    if "kind" in d:
        kw["kind"] = ck.choice(ctx, d["kind"], "cells.kind", CELL_KINDS, "cell kind")
    for k in ("communication_range", "cell_range"):
        if d.get(k) is not None:
            kw[k] = ck.length(ctx, d[k], f"cells.{k}", gt=0)
    if "visibility" in d:
        kw["visibility"] = ck.boolean(ctx, d["visibility"], "cells.visibility")
    return CellSettings(**kw)


_CONTROLLER_BOUNDS = {
    "kp": {"gt": 0},
    "kd": {"ge": 0},
    "k": {"gt": 0},
    "dt": {"gt": 0},
    "max_speed": {"gt": 0},
    "max_accel": {"gt": 0},
    "max_turn_rate": {"gt": 0},
}


def _controller(ctx: ck.Ctx, raw: Any) -> ControllerSettings:
    d = ck.mapping(ctx, raw, "controller", ("type", *_CONTROLLER_BOUNDS))
    kw: dict[str, Any] = {}
    if "type" in d:
        kw["type"] = ck.choice(
            ctx, d["type"], "controller.type", CONTROLLER_TYPES, "controller type"
        )
    for k, bound in _CONTROLLER_BOUNDS.items():
        if k in d and not (k == "max_accel" and d[k] is None):
            kw[k] = ck.number(ctx, d[k], f"controller.{k}", **bound)
    ck.unused_gains(ctx, d, kw.get("type", ControllerSettings().type))
    return ControllerSettings(**kw)


def _stop(ctx: ck.Ctx, raw: Any, env: Environment) -> StopSettings:
    d = ck.mapping(ctx, raw, "stop", ("tolerance", "max_iterations", "rule"))
    kw: dict[str, Any] = {"tolerance": default_tolerance(env)}
    if "rule" in d:
        kw["rule"] = ck.choice(ctx, d["rule"], "stop.rule", STOP_RULES, "stop rule")
    if d.get("tolerance") is not None:
        kw["tolerance"] = ck.number(ctx, d["tolerance"], "stop.tolerance", gt=0)
    if "max_iterations" in d:
        kw["max_iterations"] = ck.integer(
            ctx, d["max_iterations"], "stop.max_iterations", ge=1, le=MAX_ITERATIONS
        )
    return StopSettings(**kw)


def _localization(ctx: ck.Ctx, raw: Any) -> LocalizationSettings:
    keys = ("model", "bound", "sigma", "scale_by_uncertainty", "delta", "drift", "period", "seed")
    d = ck.mapping(ctx, raw, "localization", keys)
    kw: dict[str, Any] = {}
    if "model" in d:
        kw["model"] = ck.choice(
            ctx, d["model"], "localization.model", LOCALIZATION_MODELS, "localization model"
        )
    for k in ("bound", "sigma", "drift"):
        if k in d:
            kw[k] = ck.number(ctx, d[k], f"localization.{k}", ge=0)
    if "delta" in d:
        kw["delta"] = ck.number(ctx, d["delta"], "localization.delta", gt=0, le=0.5)
    if "period" in d:
        kw["period"] = ck.integer(ctx, d["period"], "localization.period", ge=1)
    if "scale_by_uncertainty" in d:
        kw["scale_by_uncertainty"] = ck.boolean(
            ctx, d["scale_by_uncertainty"], "localization.scale_by_uncertainty"
        )
    if d.get("seed") is not None:
        kw["seed"] = ck.integer(ctx, d["seed"], "localization.seed", ge=0)
    return LocalizationSettings(**kw)


__all__ = [
    "DENSITY_KINDS",
    "MAX_ITERATIONS",
    "OBSTACLE_KINDS",
    "TOP_KEYS",
    "build",
    "load",
]
