"""One robot's pose from its ROS 2 topics, as ``buvc ros`` and ``buvc agent --ros`` read it.

A :class:`PoseTrack` (frozen) holds what came from one robot: its odometry (the last
marks, :class:`~buvc.ros2.frames.OdomMark`), its latest AMCL correction
(:class:`~buvc.ros2.frames.Correction`) and the writer each topic is bound to.
:func:`take_odom` and :func:`take_amcl` return the next track and why a sample was
rejected (``None``: accepted); :func:`estimate` is the map-frame pose the planner uses.

- ``odom``: the odometry placed at the robot's scenario start, its error bound
  ``pose_error + odom_drift * path`` (the path driven since the start);
- ``amcl``: the latest AMCL correction composed with the odometry since (tf's
  ``map -> odom``), its bound :func:`~buvc.ros2.frames.fused_error`. The robot is heard
  while its odometry comes: AMCL is silent by design while the robot stands.

A sample is rejected (and counted by the caller) when

- ``not_finite``: a value is NaN or infinite;
- ``frame_id``: its header's frame is not the topic's (``odom`` or ``<prefix>/odom``
  for odometry, ``map`` for AMCL);
- ``writer``: it came from another writer than the one the topic is bound to (the
  first whose sample was accepted);
- ``jump``: it moves the robot farther than it can go: odometry more than
  ``max_speed`` times the time since the last sample (as received here) plus
  ``JUMP_MARGIN``; an AMCL pose farther from the fused pose at its stamp than the two
  error bounds plus ``JUMP_MARGIN``.

>>> from buvc.ros2 import msgs
>>> cfg = PoseConfig("amcl", (0.0, 0.0, 0.0), 0.5, 0.22)
>>> t = PoseTrack()
>>> t, why = take_odom(t, cfg, msgs.odometry(10.0, 0.0, 0.0, 0.0, 0.0, 0.0), 1, 100.0)
>>> cov = msgs.covariance(0.0004, 0.0004, 0.0001)
>>> fix = msgs.pose_with_covariance_stamped(10.0, 2.0, 1.0, 0.0, cov)
>>> t, why = take_amcl(t, cfg, fix, 2, 100.0)
>>> t, why = take_odom(t, cfg, msgs.odometry(11.0, 0.2, 0.0, 0.0, 0.2, 0.0), 1, 101.0)
>>> e = estimate(t, cfg)  # 0.01 + 3 sigma, + 0.2 m x (5 % drift + 3 sigma of heading)
>>> round(e.x, 6), round(e.y, 6), round(e.error, 4), e.received
(2.2, 1.0, 0.086, 101.0)
>>> take_odom(t, cfg, msgs.odometry(11.1, 1.2, 0.0, 0.0, 0.2, 0.0), 1, 101.1)[1]
'jump'
>>> take_odom(t, cfg, msgs.odometry(11.1, 0.2, 0.0, 0.0, 0.2, 0.0), 7, 101.1)[1]
'writer'
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

from . import msgs
from .frames import (
    AMCL_SIGMAS,
    POSE_ERROR,
    SIGMA_FULL,
    Correction,
    OdomMark,
    PoseEstimate,
    correction_of,
    fused_error,
    fused_pose,
    heading_sigma,
    next_mark,
    odom_at,
    odom_to_map,
    position_sigma,
    uncertainty_from_covariance,
)
from .topics import dds_topic

#: Slack (m) of the jump checks, for samples queued and taken together.
JUMP_MARGIN = 0.05
#: Odometry kept to place an AMCL pose at its stamp (marks; 4 s at 30 Hz).
HISTORY = 120
#: The default odometry error bound: ``POSE_ERROR`` plus this fraction of the path.
ODOM_DRIFT = 0.05


@dataclass(frozen=True)
class PoseConfig:
    """How one robot's pose is read: ``source`` (``odom`` or ``amcl``), the odom frame's
    origin in the map (``start``), the scenario's λ, the robot's speed limit, and the
    error model."""

    source: str
    start: tuple[float, float, float]
    uncertainty: float
    max_speed: float
    sigma_full: float = SIGMA_FULL
    odom_drift: float = ODOM_DRIFT
    pose_error: float = POSE_ERROR


def config_of(settings: Any, start: Sequence[float], lam: float, max_speed: float) -> PoseConfig:
    """The :class:`PoseConfig` of a robot under a terminal's or agent's ``settings``
    (:class:`~buvc.ros2.bridge.BridgeSettings`)."""
    s = (float(start[0]), float(start[1]), float(start[2]))
    return PoseConfig(
        settings.pose,
        s,
        float(lam),
        float(max_speed),
        settings.sigma_full,
        settings.odom_drift,
        settings.pose_error,
    )


@dataclass(frozen=True)
class PoseTrack:
    """What came from one robot: odometry marks (oldest first), its speed and when the
    last came (monotonic s), the latest AMCL correction, and the bound writers."""

    history: tuple[OdomMark, ...] = ()
    speed: float = 0.0
    received: float | None = None
    correction: Correction | None = None
    odom_writer: int | None = None
    amcl_writer: int | None = None


def writer_of(sample: Any) -> int:
    """The instance handle of the writer of a received sample (0 if unknown)."""
    info = getattr(sample, "sample_info", None)
    return int(getattr(info, "publication_handle", 0) or 0)


def frame_ok(frame_id: str, frame: str) -> bool:
    """Whether ``frame_id`` names ``frame`` (alone or after a tf prefix).

    >>> frame_ok("odom", "odom"), frame_ok("tb3_0/odom", "odom"), frame_ok("map", "odom")
    (True, True, False)
    """
    return frame_id.strip("/").split("/")[-1] == frame


def _finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)


def take_odom(
    track: PoseTrack, cfg: PoseConfig, sample: Any, writer: int, now: float
) -> tuple[PoseTrack, str | None]:
    """``track`` after the odometry ``sample`` from ``writer`` received at ``now``."""
    x, y, th = msgs.planar(sample.pose.pose)
    speed = float(sample.twist.twist.linear.x)
    stamp = msgs.seconds(sample.header.stamp)
    if not _finite(x, y, th, speed, stamp):
        return track, "not_finite"
    if not frame_ok(sample.header.frame_id, "odom"):
        return track, "frame_id"
    if track.odom_writer is not None and writer != track.odom_writer:
        return track, "writer"
    if track.history and track.received is not None:
        last = track.history[-1].pose
        reach = cfg.max_speed * max(now - track.received, 0.0) + JUMP_MARGIN
        if math.hypot(x - last[0], y - last[1]) > reach:
            return track, "jump"
    mark = next_mark(track.history[-1] if track.history else None, stamp, (x, y, th))
    new = replace(
        track,
        history=(*track.history[-(HISTORY - 1) :], mark),
        speed=speed,
        received=now,
        odom_writer=writer,
    )
    return settle(new), None


def take_amcl(
    track: PoseTrack, cfg: PoseConfig, sample: Any, writer: int, now: float
) -> tuple[PoseTrack, str | None]:
    """``track`` after the AMCL ``sample`` (``amcl_pose``) from ``writer``.

    Placed against the odometry at its stamp (:func:`~buvc.ros2.frames.odom_at`); one
    that comes before any odometry is placed at the first odometry (:func:`settle`).
    """
    x, y, th = msgs.planar(sample.pose.pose)
    cov = list(sample.pose.covariance)
    stamp = msgs.seconds(sample.header.stamp)
    if not _finite(x, y, th, stamp, *cov):
        return track, "not_finite"
    if not frame_ok(sample.header.frame_id, "map"):
        return track, "frame_id"
    if track.amcl_writer is not None and writer != track.amcl_writer:
        return track, "writer"
    sigma = position_sigma(cov)
    error = cfg.pose_error + AMCL_SIGMAS * sigma
    lam = uncertainty_from_covariance(cov, cfg.sigma_full)
    at = odom_at(track.history, stamp) if track.history else None
    old = track.correction
    if old is not None and at is not None and not math.isnan(old.at.stamp):
        px, py, _ = fused_pose(old, at.pose)
        allowed = fused_error(old, at, cfg.odom_drift) + error + JUMP_MARGIN
        if math.hypot(x - px, y - py) > allowed:
            return track, "jump"
    if at is None:  # placed at the first odometry mark (settle)
        at = OdomMark(math.nan, (0.0, 0.0, 0.0))
    c = correction_of((x, y, th), at, error, AMCL_SIGMAS * heading_sigma(cov), lam)
    return replace(track, correction=c, amcl_writer=writer), None


def estimate(track: PoseTrack, cfg: PoseConfig) -> PoseEstimate | None:
    """The map-frame estimate of ``track`` (``None`` until it can be placed)."""
    if not track.history or track.received is None:
        return None
    now = track.history[-1]
    if cfg.source == "odom":
        x, y, th = odom_to_map(cfg.start, now.pose)
        error = cfg.pose_error + cfg.odom_drift * now.path
        lam = cfg.uncertainty
    else:
        c = track.correction
        if c is None:
            return None
        x, y, th = fused_pose(c, now.pose)
        error = fused_error(c, now, cfg.odom_drift)
        lam = c.uncertainty
    return PoseEstimate(x, y, th, track.speed, lam, track.received, error)


def settle(track: PoseTrack) -> PoseTrack:
    """``track`` with an AMCL correction that came before any odometry placed against the
    first odometry mark (the robot stands until commanded; AMCL's initial pose is latched
    and often reaches a terminal before the robot's first odometry)."""
    c = track.correction
    if c is None or not math.isnan(c.at.stamp) or not track.history:
        return track
    placed = correction_of(
        fused_pose(c, (0.0, 0.0, 0.0)), track.history[0], c.error, c.heading_error, c.uncertainty
    )
    return replace(track, correction=placed)


def bound_writers(namespaces: Sequence[str], tracks: Sequence[PoseTrack]) -> dict[str, int]:
    """Each robot topic's bound writer (DDS topic -> the instance handle of the writer
    its samples are taken from).

    >>> bound_writers(["a"], [PoseTrack(odom_writer=5)])
    {'rt/a/odom': 5}
    """
    out = {}
    for ns, track in zip(namespaces, tracks, strict=True):
        for name, handle in (("odom", track.odom_writer), ("amcl_pose", track.amcl_writer)):
            if handle is not None:
                out[dds_topic(name, ns)] = handle
    return out


def odom_path(track: PoseTrack) -> float:
    """The path (m) the odometry integrated since the first sample."""
    return track.history[-1].path if track.history else 0.0


__all__: Sequence[str] = (
    "JUMP_MARGIN",
    "PoseConfig",
    "PoseTrack",
    "bound_writers",
    "config_of",
    "estimate",
    "frame_ok",
    "odom_path",
    "settle",
    "take_amcl",
    "take_odom",
    "writer_of",
)
