"""The agent's pure step: same cell, target and step as the simulation when it knows
everything; range, timeout and staleness rules when it does not; the fault link."""

from __future__ import annotations

import numpy as np
import pytest

import buvc
from buvc.cli._options import parse_delay, parse_join, parse_kill
from buvc.comms.messages import Pose, RobotState
from buvc.core.iteration import advance, choose_targets
from buvc.motion.controllers import MotionState
from buvc.runtime.agent import (
    AgentSettings,
    AgentState,
    agent_step,
    announce,
    merge,
)
from buvc.runtime.agent_loop import FaultyLink


@pytest.fixture(scope="module")
def paper6():
    sc = buvc.load("paper-6", ["grid.resolution=0.05"])
    return sc, buvc.make_engine(sc)


def _states(sc, positions, stamp=0.0, seq=0):
    return [
        RobotState(
            j,
            tuple(p),
            radius=float(sc.robots.radii[j]),
            uncertainty=float(sc.robots.uncertainties[j]),
            seq=seq,
            stamp=stamp,
        )
        for j, p in enumerate(positions)
    ]


def test_fresh_agent_computes_what_the_simulation_computes(paper6):
    sc, eng = paper6
    pos = sc.robots.positions
    part = eng.partition(sc.robots, sc.cells)
    targets, _ = choose_targets(sc, part, pos, pos)
    moved, _ = advance(sc, MotionState.at_rest(pos), targets, part, sc.robots.radii)
    everyone = _states(sc, pos)
    for i in range(sc.robots.n):
        state = AgentState.initial(sc, i)
        new, cmd, mine = agent_step(state, Pose(i, tuple(pos[i])), everyone, 0.0, sc, eng)
        np.testing.assert_array_equal(cmd.target, targets[i])
        np.testing.assert_allclose(
            pos[i] + np.array(cmd.velocity) * sc.controller.dt, moved.positions[i], atol=1e-12
        )
        assert mine == announce(state, Pose(i, tuple(pos[i])))
        assert new.area == pytest.approx(part.areas[i])
        expected = {
            j
            for j in range(sc.robots.n)
            if j != i and np.hypot(*(pos[j] - pos[i])) <= sc.cells.communication_range
        }
        assert set(new.known) == expected


def test_far_and_old_neighbours_are_left_out(paper6):
    sc, eng = paper6  # communication range 2.0
    me = AgentState.initial(sc, 0)
    near = RobotState(1, (1.5, 1.0), radius=0.2, uncertainty=0.5, seq=5, stamp=4.9)
    far = RobotState(2, (3.5, 1.0), radius=0.2, uncertainty=0.5, seq=5, stamp=4.9)
    old = RobotState(3, (1.0, 1.5), radius=0.2, uncertainty=0.5, seq=1, stamp=1.0)
    new, _, _ = agent_step(
        me,
        Pose(0, (1.0, 1.0), stamp=5.0, seq=50),
        [near, far, old],
        5.0,
        sc,
        eng,
        AgentSettings(timeout=2.0),
    )
    assert new.known == (1,)
    # The old one is no coverage neighbour any more, but is remembered (as an obstacle).
    assert [n.state.id for n in new.neighbours] == [1, 2, 3]


def _box_scenario(**controller):
    return buvc.load(
        {
            "domain": {"rectangle": [0, 0, 10, 10]},
            "robots": {
                "defaults": {"radius": 0.2, "uncertainty": 0.5},
                "positions": [[3.5, 5.0], [5.5, 5.0]],
            },
            "grid": {"resolution": 0.1},
            "controller": {"type": "double_integrator", "max_speed": 20.0, "dt": 0.1, **controller},
        }
    )


@pytest.mark.parametrize("age", [0.0, 0.5])
def test_stale_neighbour_is_grown_by_what_it_can_have_moved(age):
    # Robot 0 rushes at robot 1 (10 m/s); its step ends at the buffer of robot 1 grown
    # by v_max * age: t = (D - r_i - r_j - v_max age) / 2 from p_0.
    sc = _box_scenario()
    eng = buvc.make_engine(sc)
    settings = AgentSettings(max_speed=1.0)
    other = RobotState(1, (5.5, 5.0), radius=0.2, uncertainty=0.5, seq=10, stamp=10.0 - age)
    pose = Pose(0, (3.5, 5.0), stamp=10.0, seq=100, velocity=(10.0, 0.0))
    _, cmd, _ = agent_step(AgentState.initial(sc, 0), pose, [other], 10.0, sc, eng, settings)
    x = 3.5 + cmd.velocity[0] * sc.controller.dt
    boundary = 3.5 + (2.0 - 0.4 - 1.0 * age) / 2
    assert x == pytest.approx(boundary, abs=1e-9)


def test_robot_inside_a_grown_buffer_may_retreat_but_not_approach():
    sc = _box_scenario()
    eng = buvc.make_engine(sc)
    other = RobotState(1, (4.2, 5.0), radius=0.2, uncertainty=0.5, seq=1, stamp=9.0)  # 1 s old
    state = AgentState.initial(sc, 0)
    slow = AgentSettings(max_speed=1.0)  # robot 1 may be 1 m closer: p_0 is outside its cell
    toward = Pose(0, (3.5, 5.0), stamp=10.0, seq=100, velocity=(5.0, 0.0))
    away = Pose(0, (3.5, 5.0), stamp=10.0, seq=100, velocity=(-5.0, 0.0))
    new, cmd, _ = agent_step(state, toward, [other], 10.0, sc, eng, slow)
    assert cmd.velocity == (0.0, 0.0) and new.clipped
    _, cmd, _ = agent_step(state, away, [other], 10.0, sc, eng, slow)
    assert cmd.velocity[0] < 0
    # At 20 m/s robot 1 may be anywhere in the box: the safety cell is empty, hold still.
    _, cmd, _ = agent_step(state, away, [other], 10.0, sc, eng)
    assert cmd.velocity == (0.0, 0.0)


def test_listening_agent_holds_still_then_moves(paper6):
    sc, eng = paper6
    state = AgentState.initial(sc, 0)
    settings = AgentSettings(listen_steps=2)
    speeds = []
    for k in range(3):
        pose = Pose(0, (0.4, 1.0), stamp=k * 0.1, seq=k)
        state, cmd, _ = agent_step(state, pose, [], pose.stamp, sc, eng, settings)
        speeds.append(np.hypot(*cmd.velocity))
        assert cmd.seq == k and state.steps == k + 1
    assert speeds[0] == speeds[1] == 0 < speeds[2]
    assert state.clipped is False


def test_agent_step_is_pure(paper6):
    sc, eng = paper6
    state = AgentState.initial(sc, 4)
    heard = _states(sc, sc.robots.positions, seq=3)
    pose = Pose(4, tuple(sc.robots.positions[4]), stamp=0.3, seq=3)
    first = agent_step(state, pose, heard, 0.3, sc, eng)
    again = agent_step(state, pose, list(reversed(heard)), 0.3, sc, eng)
    assert first[1:] == again[1:]
    assert first[0].neighbours == again[0].neighbours
    assert state.neighbours == () and state.steps == 0


def test_merge_keeps_newest_and_previous_position():
    a1 = RobotState(1, (1.0, 0.0), seq=1)
    a2 = RobotState(1, (2.0, 0.0), seq=2)
    table = merge((), [a2, RobotState(0, (9.0, 9.0), seq=9)], own_id=0)
    assert [n.state for n in table] == [a2]
    table = merge(table, [a1], own_id=0)  # late, older sample: ignored
    assert table[0].state == a2 and table[0].previous is None
    table = merge(table, [RobotState(1, (3.0, 0.0), seq=3)], own_id=0)
    assert table[0].previous == (2.0, 0.0)


def test_faulty_link_delays_in_world_time_and_drops():
    link = FaultyLink(delay=(0.2, 0.2))
    link.receive(RobotState(1, (0, 0), seq=10, stamp=1.0))
    assert link.has_all([1], 10) and not link.has_all([1, 2], 10)
    assert link.release(1.1) == []
    assert [m.seq for m in link.release(1.2)] == [10]
    lossy = FaultyLink(drop=1.0, seed=0)
    lossy.receive(RobotState(2, (0, 0), seq=4, stamp=0.4))
    assert lossy.has_all([2], 4)  # a simulated loss is not waited for
    assert lossy.release(100.0) == []


def test_argument_parsers():
    assert parse_delay("0.3") == (0.3, 0.3) and parse_delay(None) == (0.0, 0.0)
    assert parse_kill("2@1.5") == (2, 1.5)
    assert parse_join("1,2.5@0") == ((1.0, 2.5), 0.0)
    for bad in ("x", "-1", "0.3:0.1", "1:2:3"):
        with pytest.raises(ValueError, match="delay"):
            parse_delay(bad)
    for bad in ("2", "a@1", "-1@2", "1@-3", "1@nan"):
        with pytest.raises(ValueError, match="kill"):
            parse_kill(bad)
    for bad in ("1,2", "1@2", "1,2,3@4", "x,1@2", "1,2@-1"):
        with pytest.raises(ValueError, match="join"):
            parse_join(bad)
