"""``buvc watchdog NS``: the relay logic, and real processes (robot, watchdog, commanders)
over Cyclone DDS, the stop judged by the robot's own odometry and true trajectory."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from buvc.cli import main
from buvc.ros2.watchdog import Limits, Relay, clamp, receive, stop, tick
from processes import SRC
from ros2_support import BUVC, TWO_STARTS, finish, true_safety, truths, turtlebot, two_room

TIMEOUT = 0.3

events = st.lists(
    st.tuples(
        st.floats(0.0, 0.5),  # time since the previous event (s)
        st.sampled_from(["cmd", "tick"]),
        st.floats(-5, 5, allow_nan=False) | st.just(math.nan),
        st.floats(-5, 5, allow_nan=False),
        st.floats(-3, 3),  # stamp offset from the wall clock (s)
    ),
    max_size=60,
)


@settings(max_examples=100, deadline=None)
@given(events)
def test_relay_writes_a_fresh_clamped_command_or_zero(seq):
    """Against a direct reading of the rule: a tick writes the last command whose stamp
    was within 1 s of the clock, clamped, if it arrived at most the timeout before."""
    limits = Limits(0.22, 2.84)
    relay, t, accepted = Relay(), 0.0, None
    ticks = 0
    for gap, kind, v, w, skew in seq:
        t += gap
        if kind == "cmd":
            relay = receive(
                relay, v, w, 1000.0 + t + skew, arrival=t, wall=1000.0 + t, limits=limits
            )
            if abs(skew) <= 1.0:
                accepted = (
                    t,
                    (0.0 if math.isnan(v) else max(-0.22, min(0.22, v)), max(-2.84, min(2.84, w))),
                )
        else:
            relay, out = tick(relay, t, TIMEOUT)
            ticks += 1
            want = accepted[1] if accepted and t - accepted[0] <= TIMEOUT else (0.0, 0.0)
            assert out == want
            assert abs(out[0]) <= 0.22 and abs(out[1]) <= 2.84
    relay, out = stop(relay)
    assert out == (0.0, 0.0) and relay.relayed + relay.zeros == ticks + 1


def test_relay_counts_timeouts_once_per_silence():
    r = Relay()
    lim = Limits()
    r = receive(r, 0.1, 0.0, 10.0, arrival=0.0, wall=10.0, limits=lim)
    outs = []
    for now in (0.05, 0.1, 0.35, 0.4, 0.45):
        r, out = tick(r, now, TIMEOUT)
        outs.append(out)
    assert outs == [(0.1, 0.0), (0.1, 0.0), (0.0, 0.0), (0.0, 0.0), (0.0, 0.0)]
    assert r.timeouts == 1 and r.zeros == 3 and r.relayed == 2
    assert clamp(float("inf"), -9.0, lim) == (0.0, -2.84)


@pytest.mark.parametrize(
    "argv, words",
    [
        (["watchdog"], "NS"),
        (["watchdog", "9x"], "namespace"),
        (["watchdog", "tb", "--timeout", "0"], "--timeout"),
        (["watchdog", "tb", "--max-speed", "-1"], "--max-speed"),
        (["watchdog", "tb", "--set", "controller.max_speed=1"], "--set needs"),
        (["watchdog", "tb", "--scenario", "nonexistent-scenario"], "nonexistent"),
        (["watchdog", "tb", "--domain", "400"], "--domain"),
        (["watchdog", "tb", "--secure", "/nonexistent"], "--secure"),
    ],
)
def test_bad_arguments(argv, words, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("buvc: error:") and err.count("\n") == 1 and words in err


def test_limits_from_a_scenario():
    from buvc.cli import build_parser
    from buvc.cli.watchdog import limits_from_args

    parse = build_parser().parse_args
    args = parse(["watchdog", "tb", "--scenario", "turtlebot-room"])
    assert limits_from_args(args) == Limits(0.22, 2.84)
    args = parse(
        ["watchdog", "tb", "--scenario", "turtlebot-room", "--set", "controller.max_speed=0.26"]
    )
    assert limits_from_args(args) == Limits(0.26, 2.84)
    assert limits_from_args(parse(["watchdog", "tb", "--max-turn-rate", "1.82"])) == Limits(
        0.22, 1.82
    )


# A commander: writes (v, w) to the relay topic at 10 Hz until killed.
COMMANDER = """
import sys, time
from buvc.ros2 import msgs
from buvc.ros2.node import RosNode
from buvc.ros2.topics import RELAY_CMD_VEL
domain, ns, v, w = int(sys.argv[1]), sys.argv[2], float(sys.argv[3]), float(sys.argv[4])
with RosNode(domain) as node:
    out = node.writer(RELAY_CMD_VEL, ns)
    node.wait_matched([out], timeout=60)
    print("ready", flush=True)
    while True:
        out.write(msgs.twist_stamped(time.time(), v, w))
        time.sleep(0.1)
"""


def commander(domain: int, ns: str, v: float, w: float = 0.0) -> subprocess.Popen:
    p = subprocess.Popen(
        [sys.executable, "-c", COMMANDER, str(domain), ns, str(v), str(w)],
        stdout=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": SRC},
    )
    assert p.stdout is not None and p.stdout.readline().strip() == "ready"
    return p


def watchdog(domain: int, ns: str, *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [*BUVC, "watchdog", ns, "--local", "--domain", str(domain), *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": SRC},
    )


def _t(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def _still_since(trajectory: np.ndarray, after: float) -> float:
    """The first time after ``after`` from which the true position no longer changes."""
    moved = np.hypot(*np.diff(trajectory[:, 1:3], axis=0).T) > 1e-9
    last = np.nonzero(moved)[0]
    return float(trajectory[last[-1] + 1, 0]) if len(last) else float(trajectory[0, 0])


@pytest.mark.dds
def test_watchdog_clamps_zeroes_after_a_kill_and_on_sigterm(tmp_path):
    """A real robot, watchdog and commanders: the command is clamped (0.5 -> 0.15 m/s);
    the commander SIGKILLed, the robot's odometry reads zero within timeout + 0.2 s;
    the watchdog SIGTERMed, its last word is zero and it reports its counts."""
    from buvc.comms.dds import pid_domain_id
    from buvc.ros2.node import RosNode
    from buvc.ros2.topics import ODOM

    domain = pid_domain_id(os.getpid() + 131)
    ns = f"wd_{os.getpid()}"
    bot = turtlebot(ns, domain, tmp_path, "--no-drift", "--pose", "1,1,0", "--max-time", "90")
    dog = watchdog(domain, ns, "--max-speed", "0.15", "--timeout", str(TIMEOUT))
    procs = [bot, dog]
    try:
        with RosNode(domain) as node:
            odom = node.reader(ODOM, ns)
            assert node.wait_matched([odom], timeout=60)
            cmd = commander(domain, ns, 0.5)
            procs.append(cmd)
            deadline = time.monotonic() + 30
            got: list = []
            while time.monotonic() < deadline and (not got or got[-1].twist.twist.linear.x < 0.149):
                node.wait(0.05)
                got += odom.take()
            time.sleep(0.5)
            moving = odom.take()
            killed = time.time()
            cmd.kill()  # SIGKILL: no last word from the commander
            after: list = []
            while time.time() - killed < 1.5:
                node.wait(0.05)
                after += odom.take()
            # a second commander, then the watchdog itself is stopped
            cmd2 = commander(domain, ns, 0.1)
            procs.append(cmd2)
            time.sleep(1.0)
            resumed = odom.take()
            dog.send_signal(signal.SIGTERM)
            out, err = dog.communicate(timeout=30)
            time.sleep(0.5)
            final = odom.take()
    finally:
        ends = finish(procs)
    speeds = [o.twist.twist.linear.x for o in moving]
    assert speeds and all(s == pytest.approx(0.15, abs=1e-9) for s in speeds)  # clamped
    stopped = next(_t(o) for o in after if o.twist.twist.linear.x == 0.0)
    latency = stopped - killed
    assert all(o.twist.twist.linear.x == 0.0 for o in after if _t(o) >= stopped)
    assert 0.0 < latency < TIMEOUT + 0.2, latency
    assert resumed and resumed[-1].twist.twist.linear.x == pytest.approx(0.1, abs=1e-9)
    assert dog.returncode == 0, err
    summary = json.loads(out)
    assert summary["timeouts"] >= 1 and summary["relayed"] > 10 and summary["zeros"] > 3
    assert summary["cmd_vel_readers"] == 1 and summary["stale"] == 0
    assert final and all(o.twist.twist.linear.x == 0.0 for o in final[-5:])
    robot = truths(tmp_path, [ns])[0]
    assert robot["last_command"] == [0.0, 0.0], ends
    print(f"stop latency after SIGKILL: {latency:.3f} s")


@pytest.mark.dds
def test_watchdog_exits_3_on_a_foreign_cmd_vel_writer(tmp_path):
    from buvc.comms.dds import pid_domain_id
    from buvc.ros2 import msgs
    from buvc.ros2.node import RosNode
    from buvc.ros2.topics import CMD_VEL, RELAY_CMD_VEL

    domain = pid_domain_id(os.getpid() + 137)
    ns = f"wi_{os.getpid()}"
    dog = watchdog(domain, ns)
    try:
        with RosNode(domain) as node:
            relay = node.writer(RELAY_CMD_VEL, ns)
            seen = node.reader(CMD_VEL, ns)
            assert node.wait_matched([relay, seen], timeout=60)  # the watchdog is up
            time.sleep(0.2)
            seen.take()
            time.sleep(1.0)
            rate = len(seen.take())  # samples in 1 s (no command yet: zeros)
            relay.write(msgs.twist_stamped(time.time(), 0.1, 0.0))
            node.wait(0.5)
            node.writer(CMD_VEL, ns)  # the intruder (kept by the node until it closes)
            guid = str(node.participant.guid)
            out, err = dog.communicate(timeout=30)
            node.wait(0.2)
            written = [msgs.unicycle_of(m) for m in seen.take()]
    finally:
        finish([dog])
    assert dog.returncode == 3, err
    line = [x for x in err.splitlines() if "error" in x]
    assert len(line) == 1 and f"/{ns}/cmd_vel" in line[0] and guid in line[0], err
    assert json.loads(out)["zeros"] >= 1  # its summary, the zero on the way out counted
    assert (0.1, 0.0) in written and written[-1] == (0.0, 0.0)  # relayed, then zero
    assert rate >= 10  # it writes at 20 Hz, zeros too


@pytest.mark.dds
def test_terminal_killed_mid_run_every_robot_stops_within_the_timeout(tmp_path):
    """The issue's test: `buvc ros --watchdog` drives two real-firmware simulated
    TurtleBot3s through their watchdogs and is SIGKILLed mid-run: each robot stands
    still (true trajectory) within timeout + 0.2 s of the kill, and nothing touched."""
    from buvc.comms.dds import pid_domain_id
    from buvc.config.load import load
    from buvc.ros2.node import RosNode
    from buvc.ros2.topics import ODOM

    scenario = two_room(tmp_path)
    env = load(str(scenario)).environment
    domain = pid_domain_id(os.getpid() + 139)
    names = [f"wk_{os.getpid()}_{i}" for i in range(2)]
    bots = [
        turtlebot(ns, domain, tmp_path, "--pose", ",".join(map(str, pose)), "--seed", str(i))
        for i, (ns, pose) in enumerate(zip(names, TWO_STARTS, strict=True))
    ]
    dogs = [watchdog(domain, ns, "--scenario", str(scenario)) for ns in names]
    ros = None
    try:
        with RosNode(domain) as node:
            odoms = [node.reader(ODOM, ns) for ns in names]
            assert node.wait_matched(odoms, timeout=60)
            ros = subprocess.Popen(
                [*BUVC, "ros", str(scenario), "--robots", ",".join(names), "--watchdog"]
                + ["--local", "--domain", str(domain), "--max-time", "120"],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
            )
            fastest = 0.0
            deadline = time.monotonic() + 90
            while fastest < 0.1 and time.monotonic() < deadline and ros.poll() is None:
                node.wait(0.05)
                for r in odoms:
                    for o in r.take():
                        fastest = max(fastest, o.twist.twist.linear.x)
            assert fastest >= 0.1, ros.poll()
            time.sleep(0.3)
            killed = time.time()
            ros.kill()
            time.sleep(1.5)
    finally:
        if ros is not None and ros.poll() is None:
            ros.kill()
        ends = finish([*dogs, *bots])
    assert [d.returncode for d in dogs] == [0, 0], [e[1] for e in ends[:2]]
    found = truths(tmp_path, names)
    trajectories = [np.array(t["trajectory"]) for t in found]
    speeds_at_kill = []
    for t in trajectories:
        k = np.searchsorted(t[:, 0], killed)
        speeds_at_kill.append(float(np.hypot(*(t[k] - t[k - 3])[1:3]) / (t[k, 0] - t[k - 3, 0])))
    assert max(speeds_at_kill) > 0.05, speeds_at_kill  # it was killed mid-motion
    latencies = [_still_since(t, killed) - killed for t in trajectories]
    assert all(lat < TIMEOUT + 0.2 for lat in latencies), latencies
    gap, clear, _ = true_safety(trajectories, 0.15, env)
    assert gap > 0 and clear > 0, (gap, clear)
    print(f"stop latencies after SIGKILL of the terminal: {latencies}, speeds {speeds_at_kill}")


SECURE_PYTHON = os.environ.get("BUVC_SECURE_PYTHON")

# A secure commander (the keystore's world enclave, as `buvc ros --secure`).
SECURE_COMMANDER = COMMANDER.replace(
    "RosNode(domain)", "RosNode(domain, secure=sys.argv[5], enclave='world')"
)


@pytest.mark.skipif(
    not SECURE_PYTHON and not os.environ.get("CI"), reason="BUVC_SECURE_PYTHON is not set"
)
@pytest.mark.dds
def test_secure_watchdog_relays_the_worlds_commands(tmp_path):
    """Under DDS Security: robot 0's identity (`buvc keys --ros`) may read its relay
    topic and the world's may write it; the robot drives through its watchdog."""
    from buvc.comms.security import MAX_SECURE_DOMAIN, make_keystore

    assert SECURE_PYTHON, "CI must set BUVC_SECURE_PYTHON (.ci/run builds it)"
    from buvc.comms.dds import pid_domain_id

    keys = tmp_path / "keys"
    make_keystore(keys, 1, ros_namespaces=["tb"])
    domain = pid_domain_id(os.getpid() + 3, low=120, high=MAX_SECURE_DOMAIN)
    env = {**os.environ, "PYTHONPATH": SRC}
    python = [SECURE_PYTHON, "-m", "buvc"]
    secure = ("--secure", str(keys), "--id", "0")
    bot = turtlebot("tb", domain, tmp_path, "--pose", "1,1,0", *secure, python=python, env=env)
    dog = subprocess.Popen(
        [*python, "watchdog", "tb", "--local", "--domain", str(domain), *secure],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    cmd = subprocess.Popen(
        [SECURE_PYTHON, "-c", SECURE_COMMANDER, str(domain), "tb", "0.1", "0", str(keys)],
        stdout=subprocess.PIPE,
        text=True,
        env=env,
    )
    ends: list = []
    try:
        assert cmd.stdout is not None and cmd.stdout.readline().strip() == "ready"
        time.sleep(2.0)
        cmd.kill()
        time.sleep(1.0)
        ends = finish([dog])  # before the robot: its reader still matched
    finally:
        ends += finish([cmd, dog, bot])
    assert dog.returncode == 0, ends[0][1]
    summary = json.loads(ends[0][0])
    assert summary["relayed"] > 10 and summary["cmd_vel_readers"] == 1, summary
    robot = truths(tmp_path, ["tb"])[0]
    traj = np.array(robot["trajectory"])
    assert np.hypot(*(traj[-1, 1:3] - traj[0, 1:3])) > 0.1
    assert robot["last_command"] == [0.0, 0.0]


@pytest.mark.dds
def test_commanders_refuse_to_start_without_watchdogs(tmp_path):
    """`buvc ros --watchdog` and `buvc agent --ros NS --watchdog` with no watchdog
    reading the relay topic: one line, exit status 2 (after the 5 s wait)."""
    from buvc.comms.dds import pid_domain_id

    domain = pid_domain_id(os.getpid() + 149)
    scenario = str(two_room(tmp_path))
    common = ["--domain", str(domain)]
    runs = [
        subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        for argv in (
            [*BUVC, "ros", scenario, "--robots", "nw_a,nw_b", "--watchdog", "--local", *common],
            [*BUVC, "agent", scenario, "--id", "0", "--ros", "nw_a", "--watchdog", *common]
            + ["--config", "local", "--quiet"],
        )
    ]
    ends = [p.communicate(timeout=60) for p in runs]
    assert [p.returncode for p in runs] == [2, 2], ends
    for _, err in ends:
        assert err.startswith("buvc: error:") and err.count("\n") == 1, err
        assert "no watchdog reads /nw_a/buvc/cmd_vel" in err
    assert "/nw_b/buvc/cmd_vel" in ends[0][1]


@pytest.mark.dds
def test_agent_drives_its_robot_through_the_watchdog(tmp_path):
    """`buvc agent --ros NS --watchdog`: a lone robot spreads toward its centroid through
    its watchdog; the agent's end leaves it at zero."""
    from buvc.comms.dds import pid_domain_id

    domain = pid_domain_id(os.getpid() + 151)
    ns = f"wa_{os.getpid()}"
    bot = turtlebot(ns, domain, tmp_path, "--pose", "0.5,0.5,0.785")
    dog = watchdog(domain, ns)
    agent = subprocess.Popen(
        [*BUVC, "agent", str(two_room(tmp_path)), "--set", "robots.positions=[[0.5, 0.5]]"]
        + ["--id", "0", "--ros", ns, "--watchdog", "--domain", str(domain)]
        + ["--config", "local", "--quiet", "--max-time", "4", "--namespace", f"wa{os.getpid()}"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        out, err = agent.communicate(timeout=90)
        time.sleep(0.3)
    finally:
        ends = finish([agent, dog, bot])
    assert agent.returncode == 0, err
    assert json.loads(out)["cmd_vel_readers"] == 1  # the watchdog, on the relay topic
    assert dog.returncode == 0, ends[1][1]
    assert json.loads(ends[1][0])["relayed"] > 10
    robot = truths(tmp_path, [ns])[0]
    traj = np.array(robot["trajectory"])
    assert np.hypot(*(traj[-1, 1:3] - traj[0, 1:3])) > 0.2 and robot["last_command"] == [0, 0]


@pytest.mark.dds
def test_a_killed_watchdog_leaves_its_robot_at_the_last_command(tmp_path):
    """What docs/robots.md warns of: the watchdog SIGKILLed, nothing zeroes the robot;
    it drives on at its last command (measured in its odometry)."""
    from buvc.comms.dds import pid_domain_id
    from buvc.ros2.node import RosNode
    from buvc.ros2.topics import ODOM

    domain = pid_domain_id(os.getpid() + 157)
    ns = f"wz_{os.getpid()}"
    bot = turtlebot(ns, domain, tmp_path, "--no-drift", "--pose", "1,1,0")
    dog = watchdog(domain, ns)
    procs = [bot, dog]
    try:
        with RosNode(domain) as node:
            odom = node.reader(ODOM, ns)
            assert node.wait_matched([odom], timeout=60)
            procs.append(commander(domain, ns, 0.1))
            got: list = []
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline and (not got or got[-1].twist.twist.linear.x < 0.1):
                node.wait(0.05)
                got += odom.take()
            dog.kill()
            dog.wait(10)
            odom.take()
            after: list = []
            killed = time.monotonic()
            while time.monotonic() - killed < 1.5:  # (odom keeps its last 10 only)
                node.wait(0.05)
                after += odom.take()
    finally:
        finish(procs)
    assert len(after) > 10 and all(o.twist.twist.linear.x == pytest.approx(0.1) for o in after)
    moved = after[-1].pose.pose.position.x - after[0].pose.pose.position.x
    assert moved == pytest.approx(0.1 * (_t(after[-1]) - _t(after[0])), rel=0.05)
