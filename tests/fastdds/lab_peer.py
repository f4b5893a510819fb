"""The terminal's side of tests/test_fastdds_robots.py's two-host lab: a buvc ROS node
(Cyclone DDS) in its own network namespace, talking to Fast DDS robots in another.

``python lab_peer.py DOMAIN CONFIG NS[,NS...] TIMEOUT``: CONFIG is Cyclone XML text,
``local`` (buvc's loopback configuration) or ``-`` (Cyclone's defaults: multicast
discovery). Waits up to TIMEOUT s for every robot's odom writer and cmd_vel reader,
sends each robot 0.1 m/s, and prints one JSON line: the seconds to match, the matched
counts, and the speed each robot's odometry then reports.
"""

from __future__ import annotations

import json
import sys
import time

from buvc.ros2 import msgs
from buvc.ros2.node import RosNode
from buvc.ros2.topics import CMD_VEL, ODOM


def main(argv: list[str]) -> None:
    domain, config, names, timeout = int(argv[0]), argv[1], argv[2].split(","), float(argv[3])
    with RosNode(domain, None if config == "-" else config) as node:
        odom = {ns: node.reader(ODOM, ns) for ns in names}
        cmd = {ns: node.writer(CMD_VEL, ns) for ns in names}
        t0 = time.monotonic()
        ok = node.wait_matched([*odom.values(), *cmd.values()], timeout=timeout)
        took = time.monotonic() - t0
        speed: dict[str, float | None] = {}
        if ok:
            for w in cmd.values():
                w.write(msgs.twist(0.1, 0.0))
            time.sleep(1.0)
            for ns, r in odom.items():
                got = r.take()
                speed[ns] = msgs.unicycle_of(got[-1].twist)[0] if got else None
        out = {
            "matched": ok,
            "seconds": round(took, 3),
            "readers": [r.matched() for r in odom.values()],
            "speed": speed,
        }
    print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
