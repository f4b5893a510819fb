"""The live view's channels for a finished run: what a ``--record`` file needs to look
like the live view.

:func:`frames_of_result` turns a :class:`~buvc.core.result.RunResult` into one
:class:`~buvc.live.frame.Frame` per iteration; :func:`live_messages` turns frames into
the live view's messages, each with its topic, schema and encoded bytes, ready for any
MCAP writer (``register_schema(name, encoding, data)``,
``register_channel(topic, message_encoding, schema_id)``, ``add_message``). The
recording (:mod:`buvc.ros2.recording`) can write them beside its ROS 2 topics, so that
one layout (docs/foxglove-layout.json) shows a recording and the live view alike.

Examples
--------
>>> import buvc
>>> result = buvc.run(buvc.load("paper-2", ["grid.resolution=0.05", "stop.max_iterations=2"]))
>>> msgs = list(live_messages(result.scenario, frames_of_result(result)))
>>> sorted({m.topic for m in msgs})[:3], msgs[0].schema_encoding
(['/buvc/metrics', '/buvc/robots', '/buvc/scene'], 'protobuf')
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass

import numpy as np

from buvc.live import scene
from buvc.live.frame import Frame, ring_radii
from buvc.live.server import TRAIL


@dataclass(frozen=True)
class Message:
    """One encoded message of a live-view channel at time ``t`` (s)."""

    topic: str
    schema_name: str
    schema_encoding: str
    schema_data: bytes
    message_encoding: str
    data: bytes
    t: float


def frames_of_result(result) -> Iterator[Frame]:
    """One frame per recorded iteration of ``result`` (time ``k dt``; cells where kept)."""
    sc = result.scenario
    dt = float(sc.controller.dt)
    kept = dict(zip(result.partition_iterations, result.partitions, strict=True))
    team = sc.robots
    radii = np.asarray(team.radii, float)
    rings = ring_radii(radii, team.uncertainties, sc.environment.size)
    coverage = result.coverage_costs
    for k in range(len(result.positions)):
        part = kept.get(k)
        errors = np.asarray(result.errors[k], float)
        yield Frame(
            iteration=k,
            time=k * dt,
            positions=np.asarray(result.positions[k], float),
            headings=np.asarray(result.headings[k], float),
            radii=radii,
            rings=rings,
            cells=tuple(part.polygons) if part is not None else (None,) * len(radii),
            targets=np.asarray(result.targets[k], float),
            ranges=None if part is None or part.ranges is None else np.asarray(part.ranges),
            metrics={
                "cost": float(result.costs[k]),
                "coverage_cost": math.nan if coverage is None else float(coverage[k]),
                "mean_position_error": float(np.nanmean(errors)),
                "min_pair_gap": float(result.pair_gaps[k]),
                "min_obstacle_clearance": float(result.clearances[k]),
                "clipped": float(result.clipped[k]),
            },
        )


def _proto(topic: str, msg, t: float) -> Message:
    schema = type(msg).get_schema()
    return Message(
        topic, schema.name, schema.encoding, bytes(schema.data), "protobuf", msg.encode(), t
    )


RECORDED = ("/buvc/metrics", "/tf")
"""The live topics a ``--record`` file already has in its own ROS 2 types, with the
same fields (``buvc_msgs/msg/Metrics``) and frames (``tf2_msgs/msg/TFMessage``)."""


def live_messages(
    scenario, frames: Iterable[Frame], world_every: int = 0, skip: Iterable[str] = ()
) -> Iterator[Message]:
    """The live view's messages for ``frames``, in the order the server sends them.

    The world comes first (and every ``world_every`` frames if > 0); trails grow as in
    the live view (the last :data:`buvc.live.server.TRAIL` positions). Topics in
    ``skip`` are left out (a recording passes :data:`RECORDED`).
    """
    skipped = set(skip)
    for m in _all_messages(scenario, frames, world_every):
        if m.topic not in skipped:
            yield m


def _all_messages(scenario, frames: Iterable[Frame], world_every: int) -> Iterator[Message]:
    topics = scene.TOPICS
    metrics_schema = json.dumps(scene.METRICS_SCHEMA).encode()
    trails: list[list[np.ndarray]] = []
    for k, frame in enumerate(frames):
        t = float(frame.time)
        if k == 0 or (world_every > 0 and k % world_every == 0):
            yield _proto(topics["world"], scene.world_update(scenario, t), t)
        while len(trails) < len(frame.positions):
            trails.append([])
        for i in frame.present:
            trails[i] = [*trails[i][-(TRAIL - 1) :], frame.positions[i]]
        drawn = [np.array(tr) if tr else None for tr in trails]
        yield _proto(topics["tf"], scene.transforms(frame, t), t)
        yield _proto(topics["scene"], scene.robots_update(frame, drawn, t), t)
        yield _proto(topics["robots"], scene.poses(frame, t), t)
        yield _proto(topics["targets"], scene.target_poses(frame, t), t)
        yield Message(
            topics["metrics"],
            "buvc.Metrics",
            "jsonschema",
            metrics_schema,
            "json",
            scene.metrics_json(frame),
            t,
        )
