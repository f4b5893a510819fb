"""Planar frames: a robot's ``odom`` frame in the ``map`` frame, λ from a covariance, and
the map-frame pose estimate read from an ``Odometry`` or AMCL message (:func:`read_pose`).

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
