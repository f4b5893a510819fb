"""Building and reading the standard ROS 2 messages the experiment uses.

Small constructors over the structs of :func:`~buvc.ros2.msgdefs.idl_type` (planar
robots: ``z = 0``, rotation about ``z`` only) and the readers that take them apart.

>>> q = quaternion(1.0)
>>> round(yaw(q), 12)
1.0
>>> stamp = time_msg(12.25)
>>> (stamp.sec, stamp.nanosec, seconds(stamp))
(12, 250000000, 12.25)
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np

from .msgdefs import idl_type

#: ``visualization_msgs/Marker`` constants used here.
LINE_STRIP, SPHERE, ADD, DELETEALL = 4, 2, 0, 3


def new(typename: str, **fields: Any) -> Any:
    """A sample of ``typename`` with the given fields (the others at their defaults)."""
    return idl_type(typename)(**fields)


def time_msg(t: float) -> Any:
    """``builtin_interfaces/Time`` of ``t`` seconds (``t >= 0``; nanoseconds rounded)."""
    ns = round(float(t) * 1e9)
    return new("builtin_interfaces/msg/Time", sec=ns // 10**9, nanosec=ns % 10**9)


def seconds(stamp: Any) -> float:
    """The seconds of a ``builtin_interfaces/Time`` (or ``Duration``)."""
    return stamp.sec + stamp.nanosec * 1e-9


def header(t: float, frame_id: str) -> Any:
    """``std_msgs/Header`` stamped ``t`` in frame ``frame_id``."""
    return new("std_msgs/msg/Header", stamp=time_msg(t), frame_id=frame_id)


def quaternion(theta: float) -> Any:
    """``geometry_msgs/Quaternion`` of the rotation by ``theta`` rad about ``z``."""
    return new(
        "geometry_msgs/msg/Quaternion", x=0.0, y=0.0, z=math.sin(theta / 2), w=math.cos(theta / 2)
    )


def yaw(q: Any) -> float:
    """The heading (rotation about ``z``, in ``(-pi, pi]``) of a quaternion."""
    return math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))


def pose(x: float, y: float, theta: float = 0.0) -> Any:
    """``geometry_msgs/Pose`` at ``(x, y)`` with heading ``theta``."""
    return new(
        "geometry_msgs/msg/Pose",
        position=new("geometry_msgs/msg/Point", x=float(x), y=float(y), z=0.0),
        orientation=quaternion(theta),
    )


def planar(p: Any) -> tuple[float, float, float]:
    """``(x, y, heading)`` of a ``geometry_msgs/Pose``."""
    return (p.position.x, p.position.y, yaw(p.orientation))


def covariance(var_x: float, var_y: float, var_yaw: float) -> list[float]:
    """A row-major 6×6 covariance (x, y, z, roll, pitch, yaw) with the given variances."""
    c = [0.0] * 36
    c[0], c[7], c[35] = float(var_x), float(var_y), float(var_yaw)
    return c


def _vec3(x: float = 0.0, y: float = 0.0, z: float = 0.0) -> Any:
    return new("geometry_msgs/msg/Vector3", x=float(x), y=float(y), z=float(z))


def twist(v: float, w: float) -> Any:
    """``geometry_msgs/Twist``: forward speed ``v`` (m/s), turn rate ``w`` (rad/s)."""
    return new("geometry_msgs/msg/Twist", linear=_vec3(v), angular=_vec3(z=w))


def twist_stamped(t: float, v: float, w: float, frame_id: str = "base_link") -> Any:
    """``geometry_msgs/TwistStamped`` (TurtleBot3 on Jazzy takes ``cmd_vel`` stamped)."""
    return new("geometry_msgs/msg/TwistStamped", header=header(t, frame_id), twist=twist(v, w))


def unicycle_of(cmd: Any) -> tuple[float, float]:
    """``(v, w)`` of a ``Twist`` or ``TwistStamped``."""
    tw = getattr(cmd, "twist", cmd)
    return (tw.linear.x, tw.angular.z)


def odometry(
    t: float,
    x: float,
    y: float,
    theta: float,
    v: float,
    w: float,
    *,
    frame_id: str = "odom",
    child_frame_id: str = "base_footprint",
    pose_cov: Sequence[float] | None = None,
    twist_cov: Sequence[float] | None = None,
) -> Any:
    """``nav_msgs/Odometry`` as ``turtlebot3_node`` publishes it (body-frame twist)."""
    return new(
        "nav_msgs/msg/Odometry",
        header=header(t, frame_id),
        child_frame_id=child_frame_id,
        pose=new(
            "geometry_msgs/msg/PoseWithCovariance",
            pose=pose(x, y, theta),
            covariance=list(pose_cov or [0.0] * 36),
        ),
        twist=new(
            "geometry_msgs/msg/TwistWithCovariance",
            twist=twist(v, w),
            covariance=list(twist_cov or [0.0] * 36),
        ),
    )


def pose_with_covariance_stamped(
    t: float, x: float, y: float, theta: float, cov: Sequence[float], frame_id: str = "map"
) -> Any:
    """``geometry_msgs/PoseWithCovarianceStamped`` as AMCL publishes ``amcl_pose``."""
    return new(
        "geometry_msgs/msg/PoseWithCovarianceStamped",
        header=header(t, frame_id),
        pose=new(
            "geometry_msgs/msg/PoseWithCovariance", pose=pose(x, y, theta), covariance=list(cov)
        ),
    )


def pose_array(t: float, poses: Iterable[tuple[float, float, float]], frame_id: str = "map") -> Any:
    """``geometry_msgs/PoseArray`` of ``(x, y, heading)`` poses."""
    return new(
        "geometry_msgs/msg/PoseArray", header=header(t, frame_id), poses=[pose(*p) for p in poses]
    )


def _color(r: float, g: float, b: float, a: float = 1.0) -> Any:
    return new("std_msgs/msg/ColorRGBA", r=r, g=g, b=b, a=a)


def cell_markers(
    t: float,
    cells: Sequence[np.ndarray | None],
    targets: np.ndarray | None = None,
    frame_id: str = "map",
    width: float = 0.02,
) -> Any:
    """``visualization_msgs/MarkerArray`` of the cells (closed ``LINE_STRIP`` outlines).

    The first marker is a ``DELETEALL`` (RViz then forgets the previous iteration's
    cells); cell ``i`` is marker id ``i`` of namespace ``cells``, target ``i`` a sphere of
    namespace ``targets``. A ``None`` cell (an unheard robot) draws nothing.
    """
    stamp = header(t, frame_id)
    markers = [new("visualization_msgs/msg/Marker", header=stamp, ns="cells", action=DELETEALL)]
    for i, cell in enumerate(cells):
        if cell is None or len(cell) < 2:
            continue
        ring = np.vstack([cell, cell[:1]])
        markers.append(
            new(
                "visualization_msgs/msg/Marker",
                header=stamp,
                ns="cells",
                id=i,
                type=LINE_STRIP,
                action=ADD,
                pose=pose(0.0, 0.0),
                scale=_vec3(width),
                color=_color(*_PALETTE[i % len(_PALETTE)]),
                points=[
                    new("geometry_msgs/msg/Point", x=float(px), y=float(py), z=0.0)
                    for px, py in ring
                ],
            )
        )
    if targets is not None:
        for i, (tx, ty) in enumerate(np.asarray(targets, dtype=float)):
            markers.append(
                new(
                    "visualization_msgs/msg/Marker",
                    header=stamp,
                    ns="targets",
                    id=i,
                    type=SPHERE,
                    action=ADD,
                    pose=pose(tx, ty),
                    scale=_vec3(0.06, 0.06, 0.06),
                    color=_color(*_PALETTE[i % len(_PALETTE)]),
                )
            )
    return new("visualization_msgs/msg/MarkerArray", markers=markers)


_PALETTE = (
    (0.12, 0.47, 0.71),
    (1.0, 0.5, 0.05),
    (0.17, 0.63, 0.17),
    (0.84, 0.15, 0.16),
    (0.58, 0.4, 0.74),
    (0.55, 0.34, 0.29),
    (0.89, 0.47, 0.76),
    (0.5, 0.5, 0.5),
)


def tf_message(t: float, frames: dict[str, tuple[float, float, float]], parent: str = "map") -> Any:
    """``tf2_msgs/msg/TFMessage``: ``parent`` → each child frame at ``(x, y, heading)``.

    >>> tf = tf_message(0.0, {"tb3_0/base_footprint": (1.0, 2.0, 0.0)}).transforms[0]
    >>> tf.header.frame_id, tf.child_frame_id, tf.transform.translation.y
    ('map', 'tb3_0/base_footprint', 2.0)
    """
    stamp = header(t, parent)
    return new(
        "tf2_msgs/msg/TFMessage",
        transforms=[
            new(
                "geometry_msgs/msg/TransformStamped",
                header=stamp,
                child_frame_id=child,
                transform=new(
                    "geometry_msgs/msg/Transform",
                    translation=_vec3(x, y),
                    rotation=quaternion(theta),
                ),
            )
            for child, (x, y, theta) in frames.items()
        ],
    )


def occupancy_grid(
    t: float,
    data: np.ndarray,
    resolution: float,
    origin: tuple[float, float, float],
    frame_id: str = "map",
) -> Any:
    """``nav_msgs/OccupancyGrid`` of an ``(H, W)`` int8 array (row 0 at the origin)."""
    grid = np.asarray(data, dtype=np.int8)
    h, w = grid.shape
    info = new(
        "nav_msgs/msg/MapMetaData",
        map_load_time=time_msg(t),
        resolution=float(resolution),
        width=w,
        height=h,
        origin=pose(*origin),
    )
    return new(
        "nav_msgs/msg/OccupancyGrid",
        header=header(t, frame_id),
        info=info,
        data=grid.ravel().tolist(),
    )
