"""``buvc ros``: the unicycle command mapping, the pose readers, argument errors, and the
paper's experiment end to end over real Cyclone DDS: four simulated TurtleBot3s."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import time
from collections import Counter

import numpy as np
import pytest

from buvc.cli import main
from buvc.ros2 import msgs
from buvc.ros2.bridge import unicycle_command
from buvc.ros2.frames import read_pose
from buvc.ros2.turtlebot import MAX_SPEED, MAX_TURN_RATE, unicycle_arc
from ros2_support import (
    BUVC,
    TWO_STARTS,
    SimulatedBot,
    finish,
    true_safety,
    truths,
    turtlebot,
    two_room,
)


def test_unicycle_command_reproduces_the_cores_unicycle_step():
    """Driving (v, w) for dt from the old pose lands where the core's step said."""
    rng = np.random.default_rng(0)
    for _ in range(200):
        h = rng.uniform(-math.pi, math.pi)
        turn = rng.uniform(-0.25, 0.25)
        speed = rng.uniform(0, 0.2)
        mid = h + turn / 2
        step = speed * 0.1 * np.array([math.cos(mid), math.sin(mid)])
        v, w = unicycle_command(step, h, h + turn, 0.1, turn_in_place=False)
        assert 0 <= v <= MAX_SPEED and abs(w) <= MAX_TURN_RATE
        x, y, th = unicycle_arc((0.0, 0.0, h), v, w, 0.1)
        # the arc and the chord along the mean heading differ by O(turn^2) of the step
        assert math.dist((x, y), step) <= 0.02 * speed * 0.1 + 1e-12
        assert abs(math.remainder(th - (h + turn), 2 * math.pi)) < 1e-9


def test_unicycle_command_for_point_mass_steps_turns_first():
    v, w = unicycle_command((0.0, 0.01), 0.0, 0.0, 0.1, turn_in_place=True)
    assert v < 1e-9 and w == MAX_TURN_RATE
    v, w = unicycle_command((-0.01, 0.0), 0.0, 0.0, 0.1, turn_in_place=True)
    assert v == 0.0  # never backwards
    assert unicycle_command((0.0, 0.0), 1.0, 1.0, 0.1, turn_in_place=True) == (0.0, 0.0)


def test_read_pose_places_odom_at_the_start_and_rejects_non_finite():
    odom = msgs.odometry(1.0, 1.0, 0.0, 0.0, 0.1, 0.0)
    est = read_pose(odom, "odom", (2.0, 3.0, math.pi / 2), 0.4, 5.0)
    assert np.allclose([est.x, est.y, est.heading], [2.0, 4.0, math.pi / 2])
    assert est.uncertainty == 0.4 and est.received == 5.0
    bad = msgs.odometry(1.0, float("nan"), 0.0, 0.0, 0.1, 0.0)
    assert read_pose(bad, "odom", (0, 0, 0), 0.4, 5.0) is None
    amcl = msgs.pose_with_covariance_stamped(1.0, 1.5, 2.5, 0.3, msgs.covariance(0.0025, 1e-4, 0))
    est = read_pose(amcl, "amcl", (9.0, 9.0, 1.0), 0.4, 5.0)
    assert np.allclose([est.x, est.y, est.heading], [1.5, 2.5, 0.3])
    assert est.uncertainty == pytest.approx(0.5)  # sigma 0.05 m of SIGMA_FULL 0.1 m
    amcl.pose.covariance[7] = float("inf")
    assert read_pose(amcl, "amcl", (0, 0, 0), 0.4, 5.0) is None


@pytest.mark.parametrize(
    "argv, words",
    [
        (["ros", "turtlebot-room"], "--robots"),
        (["ros", "turtlebot-room", "--robots", "a,b"], "2 namespaces"),
        (["ros", "turtlebot-room", "--robots", "a,b,c,9d"], "--robots"),
        (["ros", "turtlebot-room", "--robots", "a,b,c,a"], "repeat"),
        (["ros", "turtlebot-room", "--robots", "a,b,c,d", "--rate", "0"], "--rate"),
        (
            ["ros", "turtlebot-room", "--robots", "a,b,c,d", "--set", "robots.list[1].heading=7"],
            "robots.list[1].heading",
        ),
        (["ros", "turtlebot-room", "--robots", "a,b,c,d", "--secure", "/nonexistent"], "--secure"),
        (["ros", "turtlebot-room", "--robots", "a,b,c,d", "--pose", "gps"], "--pose"),
    ],
)
def test_bad_arguments(argv, words, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("buvc: error:") and err.count("\n") == 1 and words in err


def test_robots_not_heard_is_an_error_and_ends(capsys):
    from buvc.comms.dds import pid_domain_id

    argv = [
        "ros",
        "turtlebot-room",
        "--robots",
        "a,b,c,d",
        "--local",
        "--domain",
        str(pid_domain_id(os.getpid() + 53)),
        "--startup-timeout",
        "0.5",
    ]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "no pose from a, b, c, d" in err and err.count("\n") == 1


# Start headings from the scenario (robots[i].heading): the odom frames start turned, so
# a bridge that placed them wrong would drive the true robots off their estimates.
HEADINGS = [f"robots.list[{i}].heading={h}" for i, h in enumerate((-0.8, -0.3, -1.3, 0.4))]


@pytest.mark.dds
def test_buvc_ros_drives_four_simulated_turtlebots_to_convergence(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from buvc.comms.dds import pid_domain_id
    from buvc.config.load import load

    scenario = load("turtlebot-room", HEADINGS)
    sets = [arg for h in HEADINGS for arg in ("--set", h)]
    domain = pid_domain_id(os.getpid() + 71)
    names = [f"tb3_{os.getpid()}_{i}" for i in range(4)]  # unique even if a domain is shared
    bots = [
        turtlebot(
            ns,
            domain,
            tmp_path,
            "--scenario",
            "turtlebot-room",
            "--id",
            str(i),
            *sets,
            "--seed",
            str(i),
            "--max-time",
            "240",
        )
        for i, ns in enumerate(names)
    ]
    record = tmp_path / "ros.mcap"
    try:
        ros = subprocess.run(
            [
                *BUVC,
                "ros",
                "turtlebot-room",
                "--robots",
                ",".join(names),
                "--local",
                "--domain",
                str(domain),
                "--max-time",
                "150",
                "--json",
                "--record",
                str(record),
                "--out",
                str(tmp_path / "out"),
                "--set",
                "stop.tolerance=0.04",
                *sets,
            ],
            capture_output=True,
            text=True,
            timeout=200,
        )
        time.sleep(0.3)  # the last zero command reaches the robots' logs
    finally:
        ends = finish(bots)
    assert ros.returncode == 0, ros.stderr
    assert [b.returncode for b in bots] == [0, 0, 0, 0], [e[1] for e in ends]
    summary = json.loads(ros.stdout)
    assert summary["converged"] and summary["stop"] == "converged", summary
    assert summary["rejected_poses"] == 0 and "not_finite" not in summary["guard"]
    found = truths(tmp_path, names)
    assert all(t["last_command"] == [0.0, 0.0] for t in found)
    trajectories = [np.array(t["trajectory"]) for t in found]
    assert np.allclose([t[0, 3] for t in trajectories], scenario.robots.headings, atol=0.02)
    gap, clear, span = true_safety(trajectories, 0.15, scenario.environment)
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert gap > 0 and clear > 0 and span > 5.0, (
        gap,
        clear,
        [float(scenario.environment.clearance(t[:, 1:3]).min()) - 0.15 for t in trajectories],
        summary,
        np.diff(metrics["series"]["time"]).max(),
    )
    # the robots really went somewhere, and their odometry drifted within the bound the
    # bridge plans with (0.01 m + 5 % of the distance driven)
    final = np.array([t[-1, 1:3] for t in trajectories])
    driven = np.array([np.hypot(*np.diff(t[:, 1:3], axis=0).T).sum() for t in trajectories])
    drift = np.hypot(*(final - np.array(summary["final_positions"])).T)
    assert np.all(drift <= 0.01 + 0.05 * driven), (drift, driven)
    assert np.hypot(*(final - scenario.robots.positions).T).min() > 0.5
    assert len(metrics["series"]["time"]) == summary["iterations"] + 1
    assert metrics["ros"]["held"] == summary["held"]
    with open(record, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        seen = Counter(
            (ch.topic, schema.name) for schema, ch, _, _ in reader.iter_decoded_messages()
        )
    k = summary["iterations"] + 1
    assert seen[("/map", "nav_msgs/msg/OccupancyGrid")] == 1
    assert seen[("/buvc/cells", "visualization_msgs/msg/MarkerArray")] == k
    assert seen[("/buvc/poses", "geometry_msgs/msg/PoseArray")] == k
    assert seen[("/buvc/metrics", "buvc_msgs/msg/Metrics")] == k
    for ns in names:
        assert seen[(f"/{ns}/cmd_vel", "geometry_msgs/msg/Twist")] >= k
        assert seen[(f"/{ns}/odom", "nav_msgs/msg/Odometry")] > k


@pytest.mark.dds
def test_amcl_pose_too_uncertain_holds(tmp_path):
    """--pose amcl in-process: a robot whose AMCL covariance grows its disc into the wall
    is held (zero speed, an event, counted), while a well-localised one drives."""
    from buvc.comms.dds import pid_domain_id
    from buvc.config.load import load
    from buvc.ros2.bridge import Bridge, BridgeSettings
    from buvc.ros2.node import RosNode
    from buvc.ros2.topics import AMCL_POSE, CMD_VEL

    scenario = load(str(two_room(tmp_path)), ["robots.positions=[[0.3, 0.3], [2.5, 2.5]]"])
    domain = pid_domain_id(os.getpid() + 113)
    settings = BridgeSettings(
        ("a", "b"), pose="amcl", max_time=1.0, pose_timeout=30.0, startup_timeout=20.0
    )
    with RosNode(domain) as robots, RosNode(domain) as terminal:
        for ns, (x, y), sigma in (("a", (0.3, 0.3), 0.01), ("b", (2.5, 2.5), 0.5)):
            # latched (transient local): the bridge gets this one pose when it joins; a
            # faces its centroid (up the diagonal), so it drives rather than turns
            robots.writer(AMCL_POSE, ns).write(
                msgs.pose_with_covariance_stamped(
                    time.time(), x, y, math.pi / 4, msgs.covariance(sigma**2, sigma**2, 0.01)
                )
            )
        cmds = {ns: robots.reader(CMD_VEL, ns) for ns in "ab"}
        bridge = Bridge(scenario, settings, terminal)
        assert terminal.wait_matched(bridge.cmd_out, timeout=20)
        bridge.run()
        robots.wait(0.5)
        sent = {ns: [msgs.unicycle_of(c) for c in r.take()] for ns, r in cmds.items()}
    # b: 0.15 m + 0.01 m + 3 x 0.5 m reaches past every wall of the 4 m room
    assert bridge.held.tolist() == [0, len(bridge.times) - 1] and len(bridge.times) > 3
    assert any("b held" in e for e in bridge.events)
    assert sent["b"] and all(v == 0.0 for v, _ in sent["b"])
    assert max(v for v, _ in sent["a"]) > 0.05 and sent["a"][-1] == (0.0, 0.0), sent["a"]


@pytest.mark.dds
def test_amcl_stamped_silent_robot_and_interrupt(tmp_path):
    """--pose amcl --stamped; a robot that goes silent is reported and avoided; Ctrl-C
    (SIGINT) stops the run with every robot's last command zero and exit status 130."""
    from buvc.comms.dds import pid_domain_id
    from buvc.ros2.node import RosNode
    from buvc.ros2.topics import BUVC_MAP, POSES

    scenario = two_room(tmp_path)
    domain = pid_domain_id(os.getpid() + 89)
    # (domain from the pid: another test run on this machine will not share it)
    bots = [
        SimulatedBot(ns, pose, domain, stamped=True, amcl=True, amcl_rate=5.0)
        for ns, pose in zip("ab", TWO_STARTS, strict=True)
    ]
    ros = subprocess.Popen(
        [
            *BUVC,
            "ros",
            str(scenario),
            "--robots",
            "a,b",
            "--pose",
            "amcl",
            "--stamped",
            "--local",
            "--domain",
            str(domain),
            "--json",
            "--pose-timeout",
            "0.5",
            "--out",
            str(tmp_path / "out"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        metrics = tmp_path / "out" / "metrics.json"
        with RosNode(domain) as node:  # the terminal is running once it publishes poses
            view = node.reader(POSES)
            deadline = time.monotonic() + 60
            while not view.take() and time.monotonic() < deadline and ros.poll() is None:
                node.wait(0.2)
            late = node.reader(BUVC_MAP)  # joins after it was sent: transient local
            node.wait(5.0)
            grids = late.take()
        time.sleep(0.5)
        bots[1].stop()  # robot b goes silent
        time.sleep(1.0)  # twice the pose timeout
        ros.send_signal(signal.SIGINT)
        out, err = ros.communicate(timeout=30)
        time.sleep(0.3)
    finally:
        a = bots[0].stop()
        bots[1].stop()
        if ros.poll() is None:
            ros.kill()
    assert ros.returncode == 130, err
    assert len(grids) == 1 and grids[0].header.frame_id == "map"
    assert grids[0].info.width * grids[0].info.height == len(grids[0].data) > 0
    summary = json.loads(out)
    assert summary["stop"] == "interrupted" and not summary["converged"]
    assert any("b silent" in e for e in summary["events"]), summary["events"]
    assert a["last_command"] == [0.0, 0.0] and a["commands"] > 10
    assert metrics.exists()
    traj = np.array(a["trajectory"])
    assert np.hypot(*(traj[-1, 1:3] - traj[0, 1:3])) > 0.1
