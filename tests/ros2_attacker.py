"""An attacker on a robot's ROS 2 topics, as a process of its own (the intrusion tests).

``python ros2_attacker.py MODE NS DOMAIN``; prints its participant's GUID, then attacks
until killed:

- ``echo``: every genuine ``/NS/odom`` sample published again 2 m away, frame ``map``;
- ``jitter``: ``/NS/odom`` at 100 Hz, the latest genuine pose plus up to ±0.4 m;
- ``cmd_vel``: ``/NS/cmd_vel`` (Twist) 0.22 m/s straight ahead at 100 Hz.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from buvc.ros2 import msgs
from buvc.ros2.node import RosNode
from buvc.ros2.topics import CMD_VEL, ODOM


def main(mode: str, ns: str, domain: int) -> None:
    rng = np.random.default_rng(7)
    with RosNode(domain, "local", name="attacker") as node:
        print(node.participant.guid, flush=True)
        if mode == "cmd_vel":
            out = node.writer(CMD_VEL, ns)
            while True:
                out.write(msgs.twist(0.22, 0.0))
                time.sleep(0.01)
        listen = node.reader(ODOM, ns)
        genuine = None  # the robot's writer: the one heard before ours exists
        while genuine is None:
            for s in listen.take():
                genuine = s.sample_info.publication_handle
            time.sleep(0.01)
        out = node.writer(ODOM, ns)
        last = None
        while True:
            for s in listen.take():
                if s.sample_info.publication_handle != genuine:
                    continue  # our own samples come back too
                last = s
                if mode == "echo":
                    s.pose.pose.position.x += 2.0
                    s.header.frame_id = "map"
                    out.write(s)
            if mode == "jitter" and last is not None:
                x, y, th = msgs.planar(last.pose.pose)
                dx, dy = rng.uniform(-0.4, 0.4, 2)
                out.write(msgs.odometry(time.time(), x + dx, y + dy, th, 0.0, 0.0))
            time.sleep(0.01)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2], int(sys.argv[3]))
