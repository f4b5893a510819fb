"""Planar frames: a robot's ``odom`` frame in the ``map`` frame, λ from a covariance, the
map-frame pose estimate read from an ``Odometry`` or AMCL message (:func:`read_pose`), and
the pose nav2 users work with: the latest AMCL correction composed with the odometry
since (:class:`Correction`, :func:`fused_pose`, :func:`fused_error`).

A TurtleBot3's ``odom`` frame is where the robot was at power-up; ``buvc ros`` places it
in the map at the robot's scenario start ``s = (x_s, y_s, theta_s)`` (heading 0 unless
the scenario gives one), so a pose ``o`` in ``odom`` is ``s ∘ o`` in ``map``:

    x = x_s + cos(theta_s) x_o - sin(theta_s) y_o
    y = y_s + sin(theta_s) x_o + cos(theta_s) y_o
    theta = theta_s + theta_o

>>> import numpy as np
>>> start = (1.0, 2.0, np.pi / 2)
>>> np.round(odom_to_map(start, (1.0, 0.0, 0.0)), 12).tolist()
[1.0, 3.0, 1.570796326795]
>>> np.round(map_to_odom(start, odom_to_map(start, (0.3, -0.2, 1.0))), 12).tolist()
[0.3, -0.2, 1.0]

With AMCL (nav2) the robot's ``odom`` frame is not fixed in the map: AMCL publishes
``amcl_pose`` only when its filter updates (once at the initial pose, then after
``update_min_d`` = 0.25 m or ``update_min_a`` = 0.2 rad of odometry motion), and tf's
``map -> odom`` is that correction against the odometry at its stamp,

    map->odom = amcl_pose ∘ odom(stamp)⁻¹,      pose(now) = map->odom ∘ odom(now),

so the map pose moves with the odometry between corrections (30 Hz) and jumps only when
AMCL corrects it (:func:`correction_of`, :func:`fused_pose`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from . import msgs

#: The standard deviation (m) of an AMCL pose that gives the uncertainty factor λ = 1.
SIGMA_FULL = 0.1
#: Smallest position error assumed for any pose source (m).
POSE_ERROR = 0.01
#: AMCL error bound in standard deviations of its position covariance.
AMCL_SIGMAS = 3.0
#: Heading error of odometry per radian turned (rad/rad): a TurtleBot3's wheel slip in
#: turns (5 %); each metre driven after a turn is off sideways by this times the turn.
TURN_DRIFT = 0.05


def wrap(theta: float) -> float:
    """``theta`` wrapped to ``[-pi, pi)``.

    >>> wrap(3 * math.pi / 2) == -math.pi / 2
    True
    """
    return (theta + math.pi) % (2 * math.pi) - math.pi


def odom_to_map(start: Sequence[float], odom: Sequence[float]) -> tuple[float, float, float]:
    """The map-frame pose of the odom-frame pose ``odom`` (``start``: the odom origin)."""
    xs, ys, ts = (float(v) for v in start)
    xo, yo, to = (float(v) for v in odom)
    c, s = math.cos(ts), math.sin(ts)
    return (xs + c * xo - s * yo, ys + s * xo + c * yo, wrap(ts + to))


def map_to_odom(start: Sequence[float], pose: Sequence[float]) -> tuple[float, float, float]:
    """The odom-frame pose of the map-frame pose ``pose`` (inverse of :func:`odom_to_map`)."""
    xs, ys, ts = (float(v) for v in start)
    dx, dy = float(pose[0]) - xs, float(pose[1]) - ys
    c, s = math.cos(ts), math.sin(ts)
    return (c * dx + s * dy, -s * dx + c * dy, wrap(float(pose[2]) - ts))


def compose(a: Sequence[float], b: Sequence[float]) -> tuple[float, float, float]:
    """The planar transform ``a ∘ b`` (``b`` expressed in ``a``'s frame, then ``a``).

    >>> np.round(compose((1.0, 0.0, math.pi / 2), (1.0, 0.0, 0.0)), 12).tolist()
    [1.0, 1.0, 1.570796326795]
    """
    return odom_to_map(a, b)


def invert(a: Sequence[float]) -> tuple[float, float, float]:
    """The inverse transform of ``a``: ``compose(a, invert(a))`` is the identity.

    >>> a = (0.4, -1.2, 2.0)
    >>> bool(np.allclose(compose(a, invert(a)), 0.0) and np.allclose(compose(invert(a), a), 0.0))
    True
    """
    return map_to_odom(a, (0.0, 0.0, 0.0))


@dataclass(frozen=True)
class OdomMark:
    """One odometry sample: its stamp (s, the robot's clock), its odom-frame pose, and the
    path length (m) and total turn (rad) the odometry has integrated up to it."""

    stamp: float
    pose: tuple[float, float, float]
    path: float = 0.0
    turn: float = 0.0


def next_mark(last: OdomMark | None, stamp: float, pose: Sequence[float]) -> OdomMark:
    """The mark of a new odometry sample, its path and turn accumulated from ``last``.

    >>> m = next_mark(None, 0.0, (0.0, 0.0, 0.0))
    >>> m = next_mark(m, 1.0, (0.3, 0.4, 0.5))
    >>> m.path, m.turn
    (0.5, 0.5)
    """
    p = (float(pose[0]), float(pose[1]), float(pose[2]))
    if last is None:
        return OdomMark(float(stamp), p)
    d = math.hypot(p[0] - last.pose[0], p[1] - last.pose[1])
    return OdomMark(float(stamp), p, last.path + d, last.turn + abs(wrap(p[2] - last.pose[2])))


def odom_at(history: Sequence[OdomMark], stamp: float) -> OdomMark:
    """The odometry at ``stamp``, linearly between the two marks around it (``history``
    oldest first, not empty); before the first or after the last mark, that mark.

    >>> h = [OdomMark(0.0, (0.0, 0.0, 0.0)), OdomMark(1.0, (1.0, 0.0, 1.0), 1.0, 1.0)]
    >>> m = odom_at(h, 0.25)
    >>> m.pose, m.path
    ((0.25, 0.0, 0.25), 0.25)
    >>> odom_at(h, -5.0).pose, odom_at(h, 9.0).pose
    ((0.0, 0.0, 0.0), (1.0, 0.0, 1.0))
    """
    if stamp <= history[0].stamp:
        return history[0]
    if stamp >= history[-1].stamp:
        return history[-1]
    k = next(i for i in range(1, len(history)) if history[i].stamp >= stamp)
    a, b = history[k - 1], history[k]
    f = (stamp - a.stamp) / (b.stamp - a.stamp) if b.stamp > a.stamp else 1.0
    pose = (
        a.pose[0] + f * (b.pose[0] - a.pose[0]),
        a.pose[1] + f * (b.pose[1] - a.pose[1]),
        wrap(a.pose[2] + f * wrap(b.pose[2] - a.pose[2])),
    )
    return OdomMark(stamp, pose, a.path + f * (b.path - a.path), a.turn + f * (b.turn - a.turn))


@dataclass(frozen=True)
class Correction:
    """An AMCL correction: tf's ``map -> odom`` it gives, the odometry at its stamp, and
    its own error: ``error`` (m, position bound), ``heading_error`` (rad, bound) and λ."""

    map_from_odom: tuple[float, float, float]
    at: OdomMark
    error: float
    heading_error: float
    uncertainty: float


def correction_of(
    amcl: Sequence[float],
    at: OdomMark,
    error: float,
    heading_error: float = 0.0,
    uncertainty: float = 1.0,
) -> Correction:
    """The correction of an AMCL pose ``amcl`` (map frame) taken with the odometry ``at``
    its stamp: ``map -> odom = amcl ∘ odom(stamp)⁻¹``.

    >>> c = correction_of((2.0, 1.0, math.pi / 2), OdomMark(5.0, (1.0, 0.0, 0.0)), 0.05)
    >>> np.round(c.map_from_odom, 12).tolist()
    [2.0, 0.0, 1.570796326795]
    """
    return Correction(
        compose(amcl, invert(at.pose)), at, float(error), float(heading_error), uncertainty
    )


def fused_pose(c: Correction, odom: Sequence[float]) -> tuple[float, float, float]:
    """The map pose now: the correction's ``map -> odom`` composed with the odometry now.

    At the correction's own odometry it is the AMCL pose; driven on, it moves as the
    odometry did, turned into the map frame:

    >>> c = correction_of((2.0, 1.0, math.pi / 2), OdomMark(5.0, (1.0, 0.0, 0.0)), 0.05)
    >>> np.round(fused_pose(c, (1.0, 0.0, 0.0)), 12).tolist()
    [2.0, 1.0, 1.570796326795]
    >>> np.round(fused_pose(c, (1.5, 0.0, 0.0)), 12).tolist()  # 0.5 m ahead: up the map
    [2.0, 1.5, 1.570796326795]
    """
    return compose(c.map_from_odom, odom)


def fused_error(
    c: Correction, now: OdomMark, odom_drift: float, turn_drift: float = TURN_DRIFT
) -> float:
    """The position error bound (m) of :func:`fused_pose` at odometry ``now``.

    The correction's own bound, plus, for every metre driven since it, the odometry's
    drift (``odom_drift`` of the distance), the correction's heading error (each metre
    driven along a heading off by it lands that far sideways) and the heading error the
    odometry gathered in the turns since (``turn_drift`` per radian):

        e = e_amcl + d (odom_drift + heading_error + turn_drift * a)

    with ``d`` the path and ``a`` the turn since the correction. A robot that only turns
    in place keeps its bound (no part of its disc moves) until it drives.

    >>> c = correction_of((0.0, 0.0, 0.0), OdomMark(0.0, (0.0, 0.0, 0.0)), 0.05, 0.01)
    >>> fused_error(c, OdomMark(1.0, (0.0, 0.0, 0.0), 0.0, 3.0), 0.05)
    0.05
    >>> round(fused_error(c, OdomMark(1.0, (1.0, 0.0, 0.0), 1.0, 0.2), 0.05), 6)
    0.12
    """
    d = max(now.path - c.at.path, 0.0)
    a = max(now.turn - c.at.turn, 0.0)
    return c.error + d * (odom_drift + c.heading_error + turn_drift * a)


def heading_sigma(cov: Sequence[float]) -> float:
    """The yaw standard deviation (rad) of a 6×6 covariance (0 if not finite or < 0).

    >>> heading_sigma([0.0] * 35 + [0.0004])
    0.02
    """
    v = float(np.asarray(cov, dtype=float).reshape(6, 6)[5, 5])
    return math.sqrt(v) if math.isfinite(v) and v > 0 else 0.0


def position_sigma(cov: Sequence[float]) -> float:
    """The largest standard deviation (m) of the ``(x, y)`` block of a 6×6 covariance.

    >>> position_sigma([0.04, 0, 0, 0, 0, 0, 0, 0.01] + [0.0] * 28)
    0.2
    """
    c = np.asarray(cov, dtype=float).reshape(6, 6)[:2, :2]
    c = (c + c.T) / 2
    return float(math.sqrt(max(float(np.linalg.eigvalsh(c)[-1]), 0.0)))


def uncertainty_from_covariance(cov: Sequence[float], sigma_full: float = SIGMA_FULL) -> float:
    """The BUVC uncertainty factor λ in ``[0, 1]`` of an AMCL pose covariance.

    λ = min(1, σ / ``sigma_full``), σ the largest position standard deviation
    (:func:`position_sigma`): a robot AMCL is surer of gets the smaller λ, hence the
    smaller share of the gap to a less certain neighbour (docs/robots.md). A covariance
    that is not finite gives λ = 1.

    >>> uncertainty_from_covariance([0.0025] + [0.0] * 6 + [0.0025] + [0.0] * 28)
    0.5
    >>> uncertainty_from_covariance([1.0] + [0.0] * 35)
    1.0
    """
    if not np.all(np.isfinite(np.asarray(cov, dtype=float))):
        return 1.0
    return float(min(1.0, position_sigma(cov) / sigma_full))


@dataclass(frozen=True)
class PoseEstimate:
    """One robot's latest pose in the map frame, and when it came (monotonic s)."""

    x: float
    y: float
    heading: float
    speed: float
    uncertainty: float
    received: float
    error: float = POSE_ERROR


def read_pose(
    sample,
    source: str,
    start: Sequence[float],
    uncertainty: float,
    received: float,
    sigma_full: float = SIGMA_FULL,
) -> PoseEstimate | None:
    """The map-frame estimate carried by an ``Odometry`` or ``PoseWithCovarianceStamped``.

    ``None`` if any value is not finite (the sample is rejected). With ``odom`` the
    pose is placed at ``start`` (:func:`~buvc.ros2.frames.odom_to_map`) and the
    scenario's ``uncertainty`` kept; with ``amcl`` it is already in the map frame and
    λ comes from the covariance (:func:`~buvc.ros2.frames.uncertainty_from_covariance`).
    """
    x, y, th = msgs.planar(sample.pose.pose)
    if source == "odom":
        speed = sample.twist.twist.linear.x
        lam = uncertainty
        x, y, th = odom_to_map(start, (x, y, th))
    else:
        speed = 0.0
        cov = list(sample.pose.covariance)
        if not all(math.isfinite(c) for c in cov):
            return None
        lam = uncertainty_from_covariance(cov, sigma_full)
        error = POSE_ERROR + AMCL_SIGMAS * position_sigma(cov)
    if not all(math.isfinite(v) for v in (x, y, th, speed)):
        return None
    return PoseEstimate(x, y, th, speed, lam, received, error if source == "amcl" else POSE_ERROR)
