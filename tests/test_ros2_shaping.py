"""Commands for robots that truncate them (turtlebot3_node: int32(v * 100)): what is sent
is truncated by the simulated robot's own firmware model to exactly what the terminal
planned; the dead band, the round-up and the stop tolerance; one source of limits."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from buvc.config.load import load
from buvc.ros2.shaping import (
    Actuator,
    dead_band,
    realised,
    round_up_steps,
    stop_tolerance,
    to_send,
)
from buvc.ros2.turtlebot import FIRMWARE_MAX_SPEED, FIRMWARE_MAX_TURN_RATE, firmware_goal

SRC = Path(__file__).resolve().parents[1] / "src" / "buvc"


@settings(max_examples=500, deadline=None)
@given(v=st.floats(-0.3, 0.3), w=st.floats(-3.0, 3.0))
def test_sent_commands_are_truncated_to_what_was_planned(v, w):
    act = Actuator(0.2, 2.5)  # under the firmware's limits: only the truncation acts
    rv, rw = realised(v, w, act)
    assert abs(rv) <= abs(v) + 1e-12 and abs(rw) <= abs(w) + 1e-12  # toward zero
    assert abs(rv) <= 0.2 and abs(rw) <= 2.5
    assert math.isclose(rv * 100, round(rv * 100), abs_tol=1e-6)
    gv, gw = firmware_goal(*to_send(v, w, act))
    assert math.isclose(gv, rv, abs_tol=1e-9) and math.isclose(gw, rw, abs_tol=1e-9)
    assert FIRMWARE_MAX_SPEED > 0.2 and FIRMWARE_MAX_TURN_RATE > 2.5


def test_dead_band_round_up_and_tolerance():
    act = Actuator(0.22, 2.84)
    band = dead_band(act, 0.5)
    assert band == 0.005 and stop_tolerance(0.04, act, 0.5) == 0.04
    assert stop_tolerance(0.001, act, 0.5) == 0.01
    assert dead_band(Actuator(0.22, 2.84, 0.0, 0.0), 0.5) == 0.0
    steps = np.array([[0.0003, 0.0004], [0.0, 0.0], [0.01, 0.0], [0.0003, 0.0]])
    dist = np.array([0.5, 0.5, 0.5, 0.004])
    out = round_up_steps(steps, dist, act, band, 0.1)
    assert math.isclose(np.hypot(*out[0]), 0.001, rel_tol=1e-5)  # one quantum, same way
    assert np.allclose(out[0] / np.hypot(*out[0]), [0.6, 0.8])
    assert np.array_equal(out[1:], steps[1:])  # zero, long enough, within the band
    v = np.hypot(*out[0]) / 0.1
    assert realised(v, 0.0, act)[0] == 0.01


def test_limits_come_from_the_scenario():
    """A Waffle scenario's limits reach the bridge; bridge.py and robot_agent.py import
    nothing from the simulated Burger and name none of its constants."""
    from buvc.ros2.bridge import unicycle_command

    sc = load("turtlebot-room", ["controller.max_speed=0.26", "controller.max_turn_rate=1.82"])
    act = Actuator.of(sc)
    assert (act.max_speed, act.max_turn_rate) == (0.26, 1.82)
    v, w = unicycle_command((0.1, 0.0), 0.0, 0.0, 0.1, False, act)
    assert v == 0.26
    assert unicycle_command((0.0, 0.1), 0.0, 0.0, 0.1, True, act)[1] == 1.82
    for name in ("bridge.py", "robot_agent.py"):
        text = (SRC / "ros2" / name).read_text()
        tree = ast.parse(text)
        imported = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
        assert "turtlebot" not in imported and "buvc.ros2.turtlebot" not in imported, name
        assert "2.84" not in text and "MAX_SPEED" not in text and "MAX_TURN_RATE" not in text
    for scenario in ("turtlebot-room", "turtlebot-buvc", "turtlebot-buvc-obstacle"):
        c = load(scenario).controller
        assert (c.max_speed, c.max_turn_rate) == (0.22, 2.84), scenario
