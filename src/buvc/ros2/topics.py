"""The ROS 2 topics of the TurtleBot3 experiment: names, message types and QoS.

=================  ==========================================  ===========================
topic              type                                        QoS (as the robots use it)
=================  ==========================================  ===========================
``<ns>/odom``      ``nav_msgs/msg/Odometry``                   reliable, volatile, last 10
``<ns>/cmd_vel``   ``geometry_msgs/msg/Twist`` (Humble) or     reliable, volatile, last 10
                   ``TwistStamped`` (Jazzy, ``--stamped``)
``<ns>/amcl_pose`` ``geometry_msgs/msg/PoseWithCovarianceStamped``  reliable, transient
                                                               local, last 1 (nav2 AMCL)
``map``            ``nav_msgs/msg/OccupancyGrid``              reliable, transient local,
                                                               last 1 (nav2 map_server)
``buvc/cells``     ``visualization_msgs/msg/MarkerArray``      reliable, volatile, last 10
``buvc/poses``     ``geometry_msgs/msg/PoseArray``             reliable, volatile, last 10
``buvc/map``       ``nav_msgs/msg/OccupancyGrid``              as ``map`` (the scenario's
                                                               free space, once)
``<ns>/buvc/       ``geometry_msgs/msg/TwistStamped``          reliable, volatile, last 10
cmd_vel``          (always stamped: the watchdog's freshness)  (terminal/agent -> watchdog)
=================  ==========================================  ===========================

The first two are what ``turtlebot3_node`` creates (``rclcpp::QoS(KeepLast(10))``, i.e.
ROS 2's default profile), so a ROS 2 default reader or writer matches them; a
best-effort writer would not reach its reliable ``cmd_vel`` subscriber. A ROS topic
``/<ns>/odom`` is the DDS topic ``rt/<ns>/odom`` (:func:`dds_topic`).

>>> ODOM.typename, ODOM.qos.reliable, ODOM.qos.depth
('nav_msgs/msg/Odometry', True, 10)
>>> dds_topic("odom", "tb3_0")
'rt/tb3_0/odom'
"""

from __future__ import annotations

from dataclasses import dataclass

from ..comms.dds import TopicQos
from ..errors import BuvcError

#: ROS 2's default QoS (``rmw_qos_profile_default``): reliable, volatile, keep last 10.
DEFAULT = TopicQos(reliable=True, depth=10, max_blocking_ms=100.0)
#: Latched topics (``map``, ``amcl_pose``): reliable, transient local, keep last 1.
LATCHED = TopicQos(reliable=True, depth=1, transient_local=True)


class NamespaceError(BuvcError):
    """A ROS namespace that is not a valid ROS 2 name."""


@dataclass(frozen=True)
class RosTopic:
    """One ROS 2 topic: its name relative to a robot's namespace, its type and QoS."""

    name: str
    typename: str
    qos: TopicQos


ODOM = RosTopic("odom", "nav_msgs/msg/Odometry", DEFAULT)
CMD_VEL = RosTopic("cmd_vel", "geometry_msgs/msg/Twist", DEFAULT)
CMD_VEL_STAMPED = RosTopic("cmd_vel", "geometry_msgs/msg/TwistStamped", DEFAULT)
AMCL_POSE = RosTopic("amcl_pose", "geometry_msgs/msg/PoseWithCovarianceStamped", LATCHED)
MAP = RosTopic("map", "nav_msgs/msg/OccupancyGrid", LATCHED)
CELLS = RosTopic("buvc/cells", "visualization_msgs/msg/MarkerArray", DEFAULT)
#: The scenario's free space as ``buvc ros`` publishes it (not ``/map``: nav2's own).
BUVC_MAP = RosTopic("buvc/map", "nav_msgs/msg/OccupancyGrid", LATCHED)
POSES = RosTopic("buvc/poses", "geometry_msgs/msg/PoseArray", DEFAULT)
#: The relay of ``buvc ros --watchdog`` / ``buvc agent --ros NS --watchdog``: the
#: commands go here and ``buvc watchdog NS``, the only writer of ``<ns>/cmd_vel``,
#: passes them on (docs/robots.md).
RELAY_CMD_VEL = RosTopic("buvc/cmd_vel", "geometry_msgs/msg/TwistStamped", DEFAULT)


def check_namespace(ns: str) -> str:
    """``ns`` without leading/trailing slashes, checked against ROS 2's name rules.

    >>> check_namespace("/tb3_0/")
    'tb3_0'
    >>> check_namespace("0bad")
    Traceback (most recent call last):
    ...
    buvc.ros2.topics.NamespaceError: ROS namespace '0bad': ...
    """
    name = ns.strip("/")
    for token in name.split("/") if name else []:
        if (
            not token
            or not (token[0].isalpha() or token[0] == "_")
            or not all(c.isalnum() or c == "_" for c in token)
            or not token.isascii()
        ):
            raise NamespaceError(
                f"ROS namespace {ns!r}: each part must start with a letter or '_' and "
                "hold only letters, digits and '_'"
            )
    return name


def ros_topic(name: str, namespace: str = "") -> str:
    """The ROS topic ``/<namespace>/<name>``.

    >>> ros_topic("cmd_vel", "tb3_1")
    '/tb3_1/cmd_vel'
    """
    ns = check_namespace(namespace)
    return f"/{ns}/{name}" if ns else f"/{name}"


def dds_topic(name: str, namespace: str = "") -> str:
    """The DDS topic name of the ROS topic ``/<namespace>/<name>`` (``rt/`` prefix)."""
    return "rt" + ros_topic(name, namespace)
