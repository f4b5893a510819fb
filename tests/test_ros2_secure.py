"""``buvc ros --secure``: the terminal and the robots' ROS 2 topics under DDS Security.

The secure processes run under ``$BUVC_SECURE_PYTHON`` (a ``cyclonedds`` binding with the
security plugins, see tests/test_dds_security.py); without it the end-to-end test is
skipped, except under CI, where it fails.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from buvc.cli import main
from buvc.comms.security import SecurityError, make_keystore, permissions_xml
from ros2_support import finish, truths, turtlebot, two_room

SECURE_PYTHON = os.environ.get("BUVC_SECURE_PYTHON")
SRC = str(Path(__file__).resolve().parents[1] / "src")

needs_secure = pytest.mark.skipif(
    not SECURE_PYTHON and not os.environ.get("CI"),
    reason="BUVC_SECURE_PYTHON (a cyclonedds with the security plugins) is not set",
)


def test_permissions_bind_each_robot_to_its_namespace():
    robot = permissions_xml("robot_0", "tb3_0")
    for topic in ("rt/tb3_0/odom", "rt/tb3_0/amcl_pose", "rt/tb3_0/cmd_vel"):
        assert f"<topic>{topic}</topic>" in robot
    assert "tb3_1" not in robot and "rt/*/odom" not in robot
    pub = robot.split("<publish>")[1].split("</publish>")[0]
    assert "cmd_vel" not in pub  # a robot reads its commands, never sends any
    world = permissions_xml("world")
    pub = world.split("<publish>")[1].split("</publish>")[0]
    assert "<topic>rt/*/cmd_vel</topic>" in pub and "odom" not in pub
    assert "odom" not in permissions_xml("robot_0")  # no namespace: no ROS topics


def test_keys_ros_namespaces_are_one_per_robot(tmp_path, capsys):
    with pytest.raises(SecurityError, match="2 namespaces for 1 robots"):
        make_keystore(tmp_path, 1, ros_namespaces=["a", "b"])
    assert main(["keys", str(tmp_path / "k"), "--robots", "2", "--ros", "a"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("buvc: error: keys: --ros") and err.count("\n") == 1


@needs_secure
@pytest.mark.dds
def test_secure_terminal_drives_a_secure_turtlebot(tmp_path):
    """Both sides authenticated by the team CA: the terminal hears the robot's odom and
    drives it; the robot's identity cannot publish another namespace's odom."""
    from buvc.comms.dds import pid_domain_id
    from buvc.comms.security import MAX_SECURE_DOMAIN

    assert SECURE_PYTHON, "CI must set BUVC_SECURE_PYTHON (.ci/run builds it)"
    keys = tmp_path / "keys"
    make_keystore(keys, 1, ros_namespaces=["tb"])
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    domain = pid_domain_id(low=120, high=MAX_SECURE_DOMAIN - 2) + (1 if worker.endswith("1") else 0)
    python = [SECURE_PYTHON, "-m", "buvc"]
    env = {**os.environ, "PYTHONPATH": SRC}
    secure = ("--secure", str(keys), "--id", "0")
    bot = turtlebot(
        "tb",
        domain,
        tmp_path,
        "--pose",
        "0.3,0.3,0.785",
        *secure,
        "--max-time",
        "90",
        python=python,
        env=env,
    )
    spoof = turtlebot(
        "other",
        domain,
        tmp_path,
        "--pose",
        "1,1,0",
        *secure,
        "--max-time",
        "30",
        python=python,
        env=env,
    )
    try:
        ros = subprocess.run(
            [
                *python,
                "ros",
                str(two_room(tmp_path)),
                "--set",
                "robots.positions=[[0.3, 0.3]]",
                "--robots",
                "tb",
                "--secure",
                str(keys),
                "--local",
                "--domain",
                str(domain),
                "--max-time",
                "2",
                "--json",
            ],
            capture_output=True,
            text=True,
            timeout=120,
            env=env,
        )
        spoofed = spoof.communicate(timeout=60)
    finally:
        finish([bot, spoof])
    assert ros.returncode == 0, ros.stderr
    summary = json.loads(ros.stdout)
    assert summary["stop"] == "max-time" and summary["rejected_poses"] == 0
    truth = truths(tmp_path, ["tb"])[0]
    traj = np.array(truth["trajectory"])
    assert truth["last_command"] == [0.0, 0.0] and truth["commands"] > 5
    assert np.hypot(*(traj[-1, 1:3] - traj[0, 1:3])) > 0.1
    # robot_0 may publish only /tb/odom: its writer of /other/odom is refused
    assert spoof.returncode == 2 and "NOT_ALLOWED_BY_SECURITY" in spoofed[1], spoofed
