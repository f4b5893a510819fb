"""A robot's pose from its topics: AMCL corrections composed with the odometry since (as
tf's map -> odom), checked against homogeneous matrices; the error bound; the checks
that reject samples (frame, writer, jump, non-finite)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from buvc.ros2 import msgs
from buvc.ros2.frames import OdomMark, correction_of, fused_error, fused_pose, odom_at
from buvc.ros2.pose_input import PoseConfig, PoseTrack, estimate, take_amcl, take_odom

coord = st.floats(-20, 20)
angle = st.floats(-math.pi, math.pi)
pose = st.tuples(coord, coord, angle)


def matrix(p) -> np.ndarray:
    c, s = math.cos(p[2]), math.sin(p[2])
    return np.array([[c, -s, p[0]], [s, c, p[1]], [0, 0, 1.0]])


@settings(max_examples=200, deadline=None)
@given(amcl=pose, odom_then=pose, odom_now=pose)
def test_fused_pose_is_map_to_odom_times_odom(amcl, odom_then, odom_now):
    """pose(now) = amcl · odom(stamp)^-1 · odom(now), as homogeneous matrices."""
    c = correction_of(amcl, OdomMark(0.0, odom_then), 0.05)
    want = matrix(amcl) @ np.linalg.inv(matrix(odom_then)) @ matrix(odom_now)
    x, y, th = fused_pose(c, odom_now)
    assert np.allclose([x, y], want[:2, 2], atol=1e-9)
    assert np.allclose(matrix((x, y, th)), want, atol=1e-9)


@settings(max_examples=100, deadline=None)
@given(
    d1=st.floats(0, 5),
    d2=st.floats(0, 5),
    a1=st.floats(0, 6),
    a2=st.floats(0, 6),
    h=st.floats(0, 0.1),
)
def test_error_bound_grows_with_distance_and_turn(d1, d2, a1, a2, h):
    c = correction_of((0, 0, 0), OdomMark(0.0, (0, 0, 0), 1.0, 2.0), 0.04, h)
    e1 = fused_error(c, OdomMark(1.0, (0, 0, 0), 1.0 + d1, 2.0 + a1), 0.05)
    e2 = fused_error(c, OdomMark(1.0, (0, 0, 0), 1.0 + d1 + d2, 2.0 + a1 + a2), 0.05)
    assert 0.04 <= e1 <= e2
    assert e1 >= 0.04 + 0.05 * d1 - 1e-12


def test_amcl_placed_at_the_odometry_of_its_stamp():
    """An AMCL pose stamped 1 s ago is taken against the odometry of 1 s ago: the
    motion since is kept (a pose taken against the newest odometry would lose it)."""
    cfg = PoseConfig("amcl", (0.0, 0.0, 0.0), 0.5, 0.22)
    track = PoseTrack()
    for k in range(31):  # 0.2 m/s along x for 1 s, 30 Hz
        t = 100.0 + k / 30
        track, why = take_odom(track, cfg, msgs.odometry(t, 0.2 * k / 30, 0, 0, 0.2, 0), 1, t)
        assert why is None
    assert math.isclose(odom_at(track.history, 100.5).pose[0], 0.1)
    fix = msgs.pose_with_covariance_stamped(
        100.0, 3.0, 1.0, math.pi / 2, msgs.covariance(1e-4, 1e-4, 1e-4)
    )
    track, why = take_amcl(track, cfg, fix, 2, 101.0)
    assert why is None
    e = estimate(track, cfg)
    assert math.isclose(e.x, 3.0, abs_tol=1e-9) and math.isclose(e.y, 1.2, abs_tol=1e-9)
    # the bound: 0.01 + 3 x 0.01, + 0.2 m x (5 % + 3 x 0.01 rad)
    assert math.isclose(e.error, 0.04 + 0.2 * 0.08, abs_tol=1e-9)


def test_quiet_amcl_is_not_silence_and_the_bound_grows():
    """nav2's AMCL says nothing while the robot drives less than 0.25 m: the estimate
    follows the odometry (received at each odometry sample), its bound growing."""
    cfg = PoseConfig("amcl", (0.0, 0.0, 0.0), 0.5, 0.22)
    fix = msgs.pose_with_covariance_stamped(0.0, 1.0, 1.0, 0.0, msgs.covariance(4e-4, 4e-4, 0))
    track, _ = take_amcl(PoseTrack(), cfg, fix, 2, 0.0)  # latched: before any odometry
    assert estimate(track, cfg) is None
    bounds = []
    for k in range(60):
        t = k / 30
        track, why = take_odom(track, cfg, msgs.odometry(t, 0.1 * t, 0, 0, 0.1, 0), 1, t)
        assert why is None
        e = estimate(track, cfg)
        bounds.append(e.error)
        assert e.received == t and math.isclose(e.x, 1.0 + 0.1 * t)
    assert bounds[0] == 0.01 + 3 * 0.02 and np.all(np.diff(bounds) >= 0) and bounds[-1] > bounds[0]


def test_rejections():
    cfg = PoseConfig("odom", (0.0, 0.0, 0.0), 0.5, 0.22)
    track, why = take_odom(PoseTrack(), cfg, msgs.odometry(0.0, 0, 0, 0, 0, 0), 1, 0.0)
    assert why is None
    echo = msgs.odometry(0.0, 2.0, 0, 0, 0, 0, frame_id="map")
    assert take_odom(track, cfg, echo, 1, 0.1)[1] == "frame_id"
    assert take_odom(track, cfg, msgs.odometry(0.1, 0.01, 0, 0, 0, 0), 9, 0.1)[1] == "writer"
    assert take_odom(track, cfg, msgs.odometry(0.1, 0.4, 0, 0, 0, 0), 1, 0.1)[1] == "jump"
    nan = msgs.odometry(0.1, math.nan, 0, 0, 0, 0)
    assert take_odom(track, cfg, nan, 1, 0.1)[1] == "not_finite"
    # 0.3 m after 2 s is within 0.22 m/s
    ok = msgs.odometry(2.0, 0.3, 0, 0, 0.15, 0, frame_id="tb3_0/odom")
    assert take_odom(track, cfg, ok, 1, 2.0)[1] is None
    acfg = PoseConfig("amcl", (0.0, 0.0, 0.0), 0.5, 0.22)
    track, _ = take_odom(PoseTrack(), acfg, msgs.odometry(0.0, 0, 0, 0, 0, 0), 1, 0.0)
    cov = msgs.covariance(1e-4, 1e-4, 1e-4)
    track, why = take_amcl(
        track, acfg, msgs.pose_with_covariance_stamped(0.0, 1, 1, 0, cov), 2, 0.0
    )
    assert why is None
    far = msgs.pose_with_covariance_stamped(0.0, 1.5, 1, 0, cov)  # 0.5 m off a 0.04 m bound
    assert take_amcl(track, acfg, far, 2, 0.1)[1] == "jump"
    odom_frame = msgs.pose_with_covariance_stamped(0.0, 1, 1, 0, cov, frame_id="odom")
    assert take_amcl(track, acfg, odom_frame, 2, 0.1)[1] == "frame_id"
    assert (
        take_amcl(track, acfg, msgs.pose_with_covariance_stamped(0.0, 1, 1, 0, cov), 3, 0.1)[1]
        == "writer"
    )
