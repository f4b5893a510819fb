"""The live view's messages: Foxglove schemas built from a scenario and a :class:`Frame`.

Every topic uses a schema Foxglove draws without configuration, in frame ``map``:

==================  ========================  ===============================================
topic               schema                    content
==================  ========================  ===============================================
``/buvc/world``     ``foxglove.SceneUpdate``  the region's outline, its holes, the obstacles
``/buvc/scene``     ``foxglove.SceneUpdate``  per robot (entity ``robot_<i>``): its cell
                                              (clipped to its range disc), body disc,
                                              uncertainty ring, target, trail and number
``/buvc/robots``    ``foxglove.PosesInFrame``  the true poses
``/buvc/targets``   ``foxglove.PosesInFrame``  the targets (heading: from robot to target)
``/tf``             ``foxglove.FrameTransforms``  ``map -> robot_<i>/base_footprint`` per
                                              robot (the ``--record`` file's frames)
``/buvc/metrics``   JSON (``buvc.Metrics``)   the ``buvc_msgs/msg/Metrics`` fields: plot
                                              ``/buvc/metrics.cost`` or ``.min_pair_gap``
==================  ========================  ===============================================

The functions are pure: scenario or frame in, SDK message objects out (each has
``encode()`` and ``get_schema()``, so an MCAP writer can store the same channels).

Examples
--------
>>> import buvc
>>> update = world_update(buvc.load("paper-6"), 0.0)
>>> len(update.encode()) > 100
True
"""

from __future__ import annotations

import colorsys
import json
import math
from collections.abc import Sequence

import numpy as np
import shapely
from foxglove.messages import (
    Color,
    CylinderPrimitive,
    FrameTransform,
    FrameTransforms,
    LinePrimitive,
    LinePrimitiveLineType,
    Point3,
    Pose,
    PosesInFrame,
    Quaternion,
    SceneEntity,
    SceneEntityDeletion,
    SceneEntityDeletionType,
    SceneUpdate,
    SpherePrimitive,
    TextPrimitive,
    Timestamp,
    Vector3,
)

from buvc.live.frame import METRICS, Frame

FRAME = "map"
TOPICS = {
    "world": "/buvc/world",
    "scene": "/buvc/scene",
    "robots": "/buvc/robots",
    "targets": "/buvc/targets",
    "tf": "/tf",
    "metrics": "/buvc/metrics",
}
CIRCLE = 48  # segments of a drawn circle
METRICS_SCHEMA = {
    "type": "object",
    "title": "buvc.Metrics",
    "properties": {
        "stamp": {"type": "number"},
        "iteration": {"type": "integer"},
        **{k: {"type": ["number", "null"]} for k in METRICS},
    },
}
"""The JSON schema of ``/buvc/metrics`` (``null``: not known, or infinite)."""

_LOOP = LinePrimitiveLineType.LineLoop
_STRIP = LinePrimitiveLineType.LineStrip


def stamp(t: float) -> Timestamp:
    """A Foxglove timestamp of ``t`` seconds."""
    sec = math.floor(t)
    return Timestamp(int(sec), int(round((t - sec) * 1e9)) % 1_000_000_000)


def robot_color(i: int, alpha: float = 1.0) -> Color:
    """Robot ``i``'s colour (golden-ratio hues: neighbours in number differ)."""
    r, g, b = colorsys.hsv_to_rgb((i * 0.618034) % 1.0, 0.75, 0.9)
    return Color(r=r, g=g, b=b, a=alpha)


def _points(xy: np.ndarray, z: float = 0.0) -> list[Point3]:
    return [Point3(x=float(x), y=float(y), z=z) for x, y in np.asarray(xy, float)]


def circle(center, radius: float, segments: int = CIRCLE) -> np.ndarray:
    """``(segments, 2)`` points of a circle.

    Examples
    --------
    >>> circle([1.0, 0.0], 2.0, 4).round(9).tolist()
    [[3.0, 0.0], [1.0, 2.0], [-1.0, 0.0], [1.0, -2.0]]
    """
    a = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    return np.asarray(center, float) + radius * np.column_stack([np.cos(a), np.sin(a)])


def _line(xy, color: Color, loop: bool, width: float = 2.0, z: float = 0.0) -> LinePrimitive:
    return LinePrimitive(
        type=_LOOP if loop else _STRIP,
        thickness=width,
        scale_invariant=True,  # pixels, whatever the zoom
        points=_points(xy, z),
        color=color,
    )


def _pose(x: float, y: float, heading: float = 0.0, z: float = 0.0) -> Pose:
    return Pose(
        position=Vector3(x=float(x), y=float(y), z=z),
        orientation=Quaternion(x=0.0, y=0.0, z=math.sin(heading / 2), w=math.cos(heading / 2)),
    )


def world_update(scenario, t: float) -> SceneUpdate:
    """The region (outline and holes) and the obstacles, entity ``world``."""
    env = scenario.environment
    grey = Color(r=0.2, g=0.2, b=0.2, a=1.0)
    lines = [_line(ring, grey, True, 3.0) for ring in env.region.rings]
    cylinders = []
    for ob in env.obstacles:
        if hasattr(ob, "center"):  # a circle: drawn filled
            lines.append(_line(circle(ob.center, ob.radius), grey, True, 3.0))
            d = 2 * float(ob.radius)
            cylinders.append(
                CylinderPrimitive(
                    pose=_pose(float(ob.center[0]), float(ob.center[1]), z=0.005),
                    size=Vector3(x=d, y=d, z=0.01),
                    bottom_scale=1.0,
                    top_scale=1.0,
                    color=Color(r=0.4, g=0.4, b=0.4, a=0.8),
                )
            )
        else:
            lines.extend(_line(ring, grey, True, 3.0) for ring in ob.rings)
    entity = SceneEntity(
        timestamp=stamp(t), frame_id=FRAME, id="world", lines=lines, cylinders=cylinders
    )
    return SceneUpdate(entities=[entity])


def clipped_cell(cell: np.ndarray | None, center, rng: float) -> np.ndarray | None:
    """A robot's convex cell as drawn: clipped to its range disc (``inf``: none).

    Examples
    --------
    >>> sq = np.array([[0, 0], [4, 0], [4, 4], [0, 4]], float)
    >>> float(shapely.Polygon(clipped_cell(sq, [2, 2], 1.0)).area) < 3.2
    True
    """
    if cell is None or len(cell) < 3:
        return None
    if not np.isfinite(rng):
        return np.asarray(cell, float)
    disc = shapely.Polygon(circle(center, rng, 96))
    part = shapely.Polygon(cell).intersection(disc)
    if part.is_empty or part.geom_type != "Polygon":
        return None
    return np.asarray(part.exterior.coords, float)[:-1]


def robots_update(frame: Frame, trails: Sequence[np.ndarray | None], t: float) -> SceneUpdate:
    """Every present robot's cell, disc, ring, target, trail and number (the previous
    frame's entities are replaced: absent robots disappear)."""
    entities = []
    ts = stamp(t)
    for i in frame.present.tolist():
        x, y = frame.positions[i]
        color = robot_color(i)
        r = float(frame.radii[i])
        rng = math.inf if frame.ranges is None else float(frame.ranges[i])
        lines = []
        cell = clipped_cell(frame.cells[i], frame.positions[i], rng)
        if cell is not None:
            lines.append(_line(cell, color, True, 2.0))
        lines.append(_line(circle((x, y), float(frame.rings[i])), robot_color(i, 0.6), True, 1.0))
        trail = trails[i] if i < len(trails) else None
        if trail is not None and len(trail) > 1:
            lines.append(_line(trail, robot_color(i, 0.8), False, 1.5))
        d = 2 * r
        tx, ty = frame.targets[i]
        size = 0.3 * d if d > 0 else 0.05
        entities.append(
            SceneEntity(
                timestamp=ts,
                frame_id=FRAME,
                id=f"robot_{i}",
                lines=lines,
                cylinders=[
                    CylinderPrimitive(
                        pose=_pose(x, y, z=0.02),
                        size=Vector3(x=d, y=d, z=0.04),
                        bottom_scale=1.0,
                        top_scale=1.0,
                        color=Color(r=0.05, g=0.05, b=0.05, a=0.9),
                    )
                ],
                spheres=[
                    SpherePrimitive(
                        pose=_pose(tx, ty, z=0.05),
                        size=Vector3(x=size, y=size, z=size),
                        color=Color(r=0.9, g=0.1, b=0.1, a=1.0),
                    )
                ],
                texts=[
                    TextPrimitive(
                        pose=_pose(x, y, z=0.1),
                        billboard=True,
                        font_size=14.0,
                        scale_invariant=True,
                        color=Color(r=1.0, g=1.0, b=1.0, a=1.0),
                        text=str(i),
                    )
                ],
            )
        )
    return SceneUpdate(
        deletions=[SceneEntityDeletion(timestamp=ts, type=SceneEntityDeletionType.All)],
        entities=entities,
    )


def poses(frame: Frame, t: float) -> PosesInFrame:
    """The present robots' true poses, in robot order."""
    return PosesInFrame(
        timestamp=stamp(t),
        frame_id=FRAME,
        poses=[
            _pose(frame.positions[i, 0], frame.positions[i, 1], float(frame.headings[i]))
            for i in frame.present
        ],
    )


def target_poses(frame: Frame, t: float) -> PosesInFrame:
    """The present robots' targets, each pointing away from its robot."""
    out = []
    for i in frame.present:
        (x, y), (tx, ty) = frame.positions[i], frame.targets[i]
        out.append(_pose(tx, ty, math.atan2(ty - y, tx - x)))
    return PosesInFrame(timestamp=stamp(t), frame_id=FRAME, poses=out)


def robot_frame(i: int) -> str:
    """Robot ``i``'s frame: ``robot_<i>/base_footprint``, as ``--record`` names it
    (:func:`buvc.ros2.recording.robot_frame`; ``buvc ros`` uses ``<ns>/base_footprint``).

    Examples
    --------
    >>> robot_frame(3)
    'robot_3/base_footprint'
    """
    return f"robot_{i}/base_footprint"


def transforms(frame: Frame, t: float, names: Sequence[str] | None = None) -> FrameTransforms:
    """``map -> names[i]`` (default :func:`robot_frame`) for every present robot (its
    true pose)."""
    ts = stamp(t)
    out = []
    for i in frame.present:
        x, y = frame.positions[i]
        h = float(frame.headings[i])
        out.append(
            FrameTransform(
                timestamp=ts,
                parent_frame_id=FRAME,
                child_frame_id=robot_frame(i) if names is None else names[i],
                translation=Vector3(x=float(x), y=float(y), z=0.0),
                rotation=Quaternion(x=0.0, y=0.0, z=math.sin(h / 2), w=math.cos(h / 2)),
            )
        )
    return FrameTransforms(transforms=out)


def metrics(frame: Frame) -> dict:
    """The ``/buvc/metrics`` message: ``stamp`` (the run's time), ``iteration`` and
    :data:`METRICS` (``None`` where ``NaN`` or infinite: JSON has neither).

    Examples
    --------
    >>> import numpy as np
    >>> f = Frame(3, 0.75, np.zeros((1, 2)), np.zeros(1), np.ones(1), np.ones(1), (None,),
    ...           np.zeros((1, 2)), metrics={"cost": 2.0, "min_pair_gap": float("inf")})
    >>> m = metrics(f)
    >>> m["iteration"], m["cost"], m["min_pair_gap"], m["clipped"]
    (3, 2.0, None, None)
    """
    out: dict = {"stamp": float(frame.time), "iteration": int(frame.iteration)}
    for k in METRICS:
        v = frame.metrics.get(k, math.nan)
        out[k] = float(v) if v is not None and math.isfinite(v) else None
    return out


def metrics_json(frame: Frame) -> bytes:
    """:func:`metrics` encoded (strict JSON)."""
    return json.dumps(metrics(frame), allow_nan=False).encode()
