"""ROS 2 without ROS: the TurtleBot3 experiment over Cyclone DDS (``pip install buvc[ros]``).

- :mod:`.msgdefs`: the definitions per distro (``rosbags``' type stores and the project's
  own package ``buvc_msgs``, in ``buvc_msgs/``), the ``ros2msg`` schemas, the type hashes
  and the DDS structs;
- :mod:`.msgs`: building and reading Odometry, Twist, PoseArray, MarkerArray, ...;
- :mod:`.topics`: the topics, types and QoS the robots use;
- :mod:`.node`: :class:`~.node.RosNode`, one DDS participant with ROS 2 topics;
- :mod:`.frames`: odom/map frames, the uncertainty factor of an AMCL covariance;
- :mod:`.turtlebot`: a simulated TurtleBot3 Burger;
- :mod:`.recording`: MCAP files with ROS 2 schemas (``--record``);
- :mod:`.bridge`: the control terminal of ``buvc ros``.

See docs/robots.md.
"""
