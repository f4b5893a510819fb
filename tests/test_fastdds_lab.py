"""Fast DDS robots in a lab: two hosts (network namespaces joined by a link), the
robots on Fast DDS's defaults and buvc's terminal on the other host, with and without
multicast (docs/robots.md, "What a lab with Fast DDS robots must set")."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys

import pytest

from fastdds_support import HERE, ROBOT, UNICAST, TwoHosts, needs_robot, netns_available


@needs_robot
@pytest.mark.dds
@pytest.mark.parametrize(
    "case, multicast, config, robots, found",
    [
        ("defaults", True, "-", 2, 2),  # Fast DDS's and Cyclone's defaults on a LAN
        ("unicast", False, UNICAST, 3, 3),  # no multicast: buvc's robots.xml filled in
        # ... but only participants 0..MaxAutoParticipantIndex of a robot host are pinged
        ("indices", False, UNICAST.replace(">9<", ">1<"), 3, 2),
        # one machine (a Gazebo TurtleBot3 and the terminal): buvc --local's config
        ("one-host", False, "local", 2, 2),
    ],
)
def test_two_host_lab(case, multicast, config, robots, found, tmp_path):
    """Fast DDS robots on their defaults (multicast discovery, no --local) on one host,
    buvc on another: with multicast on the link nothing needs setting but the domain;
    without it, buvc's unicast configuration naming the robot's address is enough, if
    its MaxAutoParticipantIndex covers every DDS process of the robot. On the robots'
    own host, ``--local`` is enough."""
    why = netns_available()
    if why:
        pytest.skip(why)
    domain = 7  # the namespaces are private: no other run shares them
    lab = TwoHosts(f"{os.getpid() % 100000}{case[0]}", multicast)
    names = [f"lab_{i}" for i in range(robots)]
    bots = []
    try:
        for ns in names:
            argv = [*lab.run_in(lab.robot), str(ROBOT), "--namespace", ns, "--domain"]
            bots.append(
                subprocess.Popen(
                    [*argv, str(domain), "--max-time", "30"],
                    stdout=subprocess.DEVNULL,
                    stderr=subprocess.PIPE,
                    text=True,
                )
            )
        env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(HERE.parent / "src")])}
        peer = subprocess.run(
            [*lab.run_in(lab.robot if case == "one-host" else lab.terminal), sys.executable]
            + [str(HERE / "fastdds" / "lab_peer.py")]
            + [str(domain), config, ",".join(names), "15" if found == robots else "5"],
            capture_output=True,
            text=True,
            timeout=60,
            env=env,
        )
    finally:
        for b in bots:
            b.send_signal(signal.SIGTERM)
        logs = [b.communicate(timeout=20)[1] for b in bots]
        lab.close()
    assert peer.returncode == 0, peer.stderr
    out = json.loads(peer.stdout)
    if found == robots:
        assert out["matched"] and out["readers"] == [1] * robots, (out, logs)
        assert out["speed"] == {ns: 0.1 for ns in names}, out
        print(f"two-host lab {case}: {robots} Fast DDS robots matched in {out['seconds']} s")
    else:  # the robot whose participant index is not pinged is never found
        assert not out["matched"] and sorted(out["readers"]) == [0] + [1] * found, out
