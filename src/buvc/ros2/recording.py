"""MCAP recording with ROS 2 schemas: what ``--record FILE.mcap`` writes.

An MCAP file as ``ros2 bag record -s mcap`` writes it: profile ``ros2``, schemas as
``ros2msg`` texts with every type they use (:func:`~buvc.ros2.msgdefs.schema_text`),
messages the CDR bytes a ROS 2 node would send (the same
:func:`~buvc.ros2.msgdefs.idl_type` structs as on the wire), each channel's
``offered_qos_profiles`` and ``topic_type_hash`` and a ``rosbag2`` metadata record
(:mod:`buvc.ros2.bagmeta`), so ``ros2 bag play`` replays ``/map`` latched, and Foxglove,
RViz and ``rosbags`` read it. Topics:

=====================  ======================================  ==========================
``/map``               ``nav_msgs/msg/OccupancyGrid``          once, at the start
``/buvc/poses``        ``geometry_msgs/msg/PoseArray``         every iteration (map frame)
``/buvc/cells``        ``visualization_msgs/msg/MarkerArray``  iterations with cells kept
``/buvc/cmd``          ``buvc_msgs/msg/Command``               every iteration, per robot
``/<ns>/cmd_vel``      ``Twist`` / ``TwistStamped``            ``buvc ros``: as sent
``/<ns>/odom`` ...     as received                             ``buvc ros``: as received
``/buvc/metrics``      ``buvc_msgs/msg/Metrics``               every iteration
``/tf``                ``tf2_msgs/msg/TFMessage``              every iteration: ``map`` →
                                                               each robot's frame
=====================  ======================================  ==========================

A robot's frame is ``<ns>/base_footprint`` (``buvc ros``) or ``robot_<i>/base_footprint``
(``buvc run`` / ``buvc swarm``). The QoS recorded for a channel is that of the topic's
writers: latched (reliable, transient local, keep last 1) for ``/map``, ``/buvc/map``
and ``amcl_pose``, ``/tf`` as tf2's broadcaster (reliable, volatile, keep last 100), the
others ROS 2's default (:func:`offered_qos`).

and ``metrics.json`` (the run's :meth:`~buvc.core.result.RunResult.metrics`) as an attachment.
:func:`record_result` writes a finished ``buvc run`` / ``buvc swarm`` result after the
run, so a run without ``--record`` does no recording work at all.
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path
from typing import Any

import numpy as np

from ..closing import Closing
from ..comms.dds_qos import TopicQos
from . import bagmeta, msgs
from .msgdefs import DEFAULT_DISTRO, check_distro, schema_text, type_hash
from .topics import DEFAULT, LATCHED

_NS = 10**9
#: tf2_ros's ``DynamicBroadcasterQoS``: reliable, volatile, keep last 100.
TF_QOS = TopicQos(reliable=True, depth=100)


def offered_qos(topic: str) -> TopicQos:
    """The QoS the writers of ROS topic ``topic`` offer (what a bag records for it).

    >>> offered_qos("/map").transient_local, offered_qos("/tb3_0/odom").depth
    (True, 10)
    """
    if topic in ("/map", "/buvc/map") or topic.endswith("/amcl_pose"):
        return LATCHED
    return TF_QOS if topic == "/tf" else DEFAULT


class McapRecorder(Closing):
    """An MCAP file being written; one channel per (topic, type), made on first use.

    Parameters
    ----------
    path
        The file; written to ``path.partial`` and renamed on :meth:`close`, so a crashed
        run never leaves a truncated file under the final name.
    distro
        The ROS 2 distro whose definitions, hashes and bag metadata to write.
    """

    def __init__(self, path: str | os.PathLike[str], distro: str = DEFAULT_DISTRO) -> None:
        from mcap.writer import CompressionType, Writer

        self.distro = check_distro(distro)
        self.path = Path(path)
        self._tmp = self.path.with_name(self.path.name + ".partial")
        self._file = open(self._tmp, "wb")  # noqa: SIM115 - closed in close()
        self._writer = Writer(self._file, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library="buvc")
        self._schemas: dict[str, int] = {}
        self._channels: dict[tuple[str, str], int] = {}
        self._seq: dict[int, int] = {}
        self._topics: dict[int, dict[str, Any]] = {}
        self._span: list[int] = []
        self.counts: dict[str, int] = {}

    def _channel(self, topic: str, typename: str, qos: TopicQos | None) -> int:
        key = (topic, typename)
        if key not in self._channels:
            if typename not in self._schemas:
                self._schemas[typename] = self._writer.register_schema(
                    name=typename,
                    encoding="ros2msg",
                    data=schema_text(typename, self.distro).encode(),
                )
            qos = offered_qos(topic) if qos is None else qos
            digest = type_hash(typename, self.distro)
            channel = self._writer.register_channel(
                topic=topic,
                message_encoding="cdr",
                schema_id=self._schemas[typename],
                metadata=bagmeta.channel_metadata(qos, digest, self.distro),
            )
            self._channels[key] = channel
            self._topics[channel] = {
                "name": topic,
                "type": typename,
                "qos": qos,
                "type_hash": digest,
                "count": 0,
            }
        return self._channels[key]

    def write(
        self, topic: str, typename: str, sample: Any, t: float, qos: TopicQos | None = None
    ) -> None:
        """Record ``sample`` (a struct of ``typename``) on ``topic`` at time ``t`` (s).

        ``qos``: the QoS its writer offers, if not :func:`offered_qos` of the topic (read
        on the channel's first message only).
        """
        channel = self._channel(topic, typename, qos)
        seq = self._seq.get(channel, 0)
        self._seq[channel] = seq + 1
        self._topics[channel]["count"] += 1
        ns = int(round(t * _NS))
        self._span = [min(self._span[0], ns), max(self._span[1], ns)] if self._span else [ns, ns]
        self._writer.add_message(
            channel_id=channel, log_time=ns, publish_time=ns, data=sample.serialize(), sequence=seq
        )
        self.counts[topic] = self.counts.get(topic, 0) + 1

    def attach(self, name: str, data: bytes, media_type: str, t: float) -> None:
        """Store a file (e.g. ``metrics.json``) in the recording."""
        ns = int(round(t * _NS))
        self._writer.add_attachment(
            create_time=ns, log_time=ns, name=name, media_type=media_type, data=data
        )

    def close(self) -> None:
        """Finish the file (summary, index) and move it to its final name. Idempotent."""
        if self._file.closed:
            return
        start, end = self._span or [0, 0]
        self._writer.add_metadata(
            "rosbag2",
            bagmeta.rosbag2_record(
                self.distro,
                file_name=self.path.name,
                topics=list(self._topics.values()),
                start_ns=start,
                end_ns=end,
            ),
        )
        self._writer.finish()
        self._file.close()
        self._tmp.replace(self.path)


def environment_grid(
    env: Any, resolution: float | None = None
) -> tuple[np.ndarray, float, tuple[float, float, float]]:
    """An occupancy grid of an environment: ``(data, resolution, origin)``.

    Cells whose centre is free are 0, the others 100, row 0 at the region's lower edge
    (``nav_msgs/OccupancyGrid`` layout). ``resolution`` defaults to 1/200 of the region.
    """
    xmin, ymin, xmax, ymax = env.bounds
    res = float(resolution or env.size / 200.0)
    w, h = max(1, math.ceil((xmax - xmin) / res)), max(1, math.ceil((ymax - ymin) / res))
    xs = xmin + (np.arange(w) + 0.5) * res
    ys = ymin + (np.arange(h) + 0.5) * res
    gx, gy = np.meshgrid(xs, ys)
    free = np.asarray(env.contains(gx.ravel(), gy.ravel()), dtype=bool).reshape(h, w)
    return np.where(free, 0, 100).astype(np.int8), res, (xmin, ymin, 0.0)


def map_msg(scenario: Any, t: float = 0.0) -> Any:
    """The scenario's free space as a ``nav_msgs/OccupancyGrid`` (:func:`environment_grid`)."""
    data, res, origin = environment_grid(scenario.environment)
    return msgs.occupancy_grid(t, data, res, origin)


def write_map(rec: McapRecorder, scenario: Any, t: float = 0.0, grid: Any = None) -> None:
    """Record the scenario's map once (``grid``: an ``OccupancyGrid`` already made)."""
    rec.write(
        "/map", "nav_msgs/msg/OccupancyGrid", map_msg(scenario, t) if grid is None else grid, t
    )


def write_tf(rec: McapRecorder, t: float, frames: dict[str, tuple[float, float, float]]) -> None:
    """Record ``/tf``: ``map`` → each frame of ``frames`` (child frame → ``(x, y, heading)``
    in the map frame), one ``tf2_msgs/msg/TFMessage`` at time ``t``."""
    rec.write("/tf", "tf2_msgs/msg/TFMessage", msgs.tf_message(t, frames), t)


def robot_frame(i: int) -> str:
    """The frame of robot ``i`` of a ``buvc run`` / ``buvc swarm`` recording.

    >>> robot_frame(2)
    'robot_2/base_footprint'
    """
    return f"robot_{i}/base_footprint"


def metrics_msg(t: float, iteration: int, **values: float) -> Any:
    """A ``buvc_msgs/msg/Metrics`` sample (NaN for a value not known)."""
    fields = {
        k: (float(v) if v is not None and math.isfinite(float(v)) else math.nan)
        for k, v in values.items()
        if k != "clipped"
    }
    return msgs.new(
        "buvc_msgs/msg/Metrics",
        stamp=float(t),
        iteration=int(iteration),
        clipped=int(values.get("clipped", 0) or 0),
        **fields,
    )


def write_iteration(
    rec: McapRecorder,
    t: float,
    k: int,
    positions: np.ndarray,
    headings: np.ndarray,
    targets: np.ndarray,
    velocities: np.ndarray,
    cells: Any = None,
) -> None:
    """Record one iteration's poses (``/buvc/poses`` and ``/tf``), commands and (if given)
    cells."""
    planar = [
        (float(p[0]), float(p[1]), float(h)) for p, h in zip(positions, headings, strict=True)
    ]
    rec.write("/buvc/poses", "geometry_msgs/msg/PoseArray", msgs.pose_array(t, planar), t)
    write_tf(rec, t, {robot_frame(i): pose for i, pose in enumerate(planar)})
    for i, (target, vel) in enumerate(zip(targets, velocities, strict=True)):
        rec.write(
            "/buvc/cmd",
            "buvc_msgs/msg/Command",
            msgs.new(
                "buvc_msgs/msg/Command",
                id=i,
                target=[float(v) for v in target],
                velocity=[float(v) for v in vel],
                stamp=float(t),
                seq=k,
            ),
            t,
        )
    if cells is not None:
        rec.write(
            "/buvc/cells",
            "visualization_msgs/msg/MarkerArray",
            msgs.cell_markers(t, cells, targets),
            t,
        )


def record_result(path: str | os.PathLike[str], result: Any) -> dict[str, int]:
    """Write a finished run (:class:`~buvc.core.result.RunResult`) as an MCAP file.

    Time is the simulated time (iteration ``k`` at ``k * dt``). With the ``live`` extra,
    the live view's scene channels go beside it (:func:`record_scene`). Returns the
    message count per topic of the recording.
    """
    sc = result.scenario
    dt = float(sc.controller.dt)
    kept = dict(zip(result.partition_iterations, result.partitions, strict=True))
    positions = np.asarray(result.positions, dtype=float)
    k_last = len(positions) - 1
    with McapRecorder(path) as rec:
        write_map(rec, sc, 0.0)
        for k in range(len(positions)):
            t = k * dt
            nxt = positions[min(k + 1, k_last)]
            part = kept.get(k)
            write_iteration(
                rec,
                t,
                k,
                positions[k],
                result.headings[k],
                result.targets[k],
                (nxt - positions[k]) / dt,
                None if part is None else list(part.polygons) or None,
            )
            rec.write(
                "/buvc/metrics",
                "buvc_msgs/msg/Metrics",
                metrics_msg(
                    t,
                    k,
                    cost=result.costs[k],
                    mean_position_error=result.mean_errors[k],
                    min_pair_gap=result.pair_gaps[k],
                    min_obstacle_clearance=result.clearances[k],
                    coverage_cost=(
                        math.nan if result.coverage_costs is None else result.coverage_costs[k]
                    ),
                    clipped=result.clipped[k],
                ),
                t,
            )
        rec.attach(
            "metrics.json", json.dumps(result.metrics()).encode(), "application/json", k_last * dt
        )
        counts = dict(rec.counts)
    record_scene(path, result)
    return counts


def scene_path(path: str | os.PathLike[str]) -> Path:
    """Where :func:`record_scene` writes beside a recording ``run.mcap``: ``run.scene.mcap``.

    >>> scene_path("out/run.mcap").as_posix()
    'out/run.scene.mcap'
    """
    p = Path(path)
    return p.with_name(p.stem + ".scene" + p.suffix)


def record_scene(path: str | os.PathLike[str], result: Any) -> Path | None:
    """Write the live view's scene channels (``buvc run --foxglove``) of a finished run
    to their own MCAP file beside the recording (:func:`scene_path`).

    Opened together with the recording in Foxglove (and docs/foxglove-layout.json), the
    run looks as the live view did. A file of its own, because those channels are
    protobuf (Foxglove's schemas) and readers of ROS 2 bags (rosbags, ``ros2 bag``)
    refuse a bag that holds them. Needs the ``live`` extra (foxglove-sdk): returns
    ``None`` without it.
    """
    try:
        from buvc.live.replay import RECORDED, frames_of_result, live_messages
    except ImportError:
        return None
    from mcap.writer import CompressionType, Writer

    from ..outputs import atomic_path

    out = scene_path(path)
    with atomic_path(out) as tmp, open(tmp, "wb") as f:
        writer = Writer(f, compression=CompressionType.ZSTD)
        writer.start(profile="", library="buvc")
        schemas: dict[str, int] = {}
        channels: dict[str, int] = {}
        for seq, m in enumerate(
            live_messages(result.scenario, frames_of_result(result), skip=RECORDED)
        ):
            if m.schema_name not in schemas:
                schemas[m.schema_name] = writer.register_schema(
                    name=m.schema_name, encoding=m.schema_encoding, data=m.schema_data
                )
            if m.topic not in channels:
                channels[m.topic] = writer.register_channel(
                    topic=m.topic,
                    message_encoding=m.message_encoding,
                    schema_id=schemas[m.schema_name],
                )
            ns = int(round(m.t * _NS))
            writer.add_message(
                channel_id=channels[m.topic],
                log_time=ns,
                publish_time=ns,
                data=m.data,
                sequence=seq,
            )
        writer.finish()
    return out


def wall_time() -> float:
    """Seconds since the epoch (the stamps of live recordings)."""
    return time.time()
