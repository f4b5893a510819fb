"""The runtime messages and the deterministic in-memory transport."""

from __future__ import annotations

import numpy as np
import pytest

from buvc.comms import (
    ALL_ROBOTS,
    BusStats,
    Command,
    Control,
    InMemoryBus,
    Pose,
    RobotState,
    Transport,
    TransportClosedError,
    topic_of,
)
from buvc.comms.messages import check_topics, dds_topic_name, idl_typename


def state(seq: int, robot: int = 0) -> RobotState:
    return RobotState(robot, (0.1 * seq, 1.0), seq=seq, stamp=float(seq))


# -- messages -------------------------------------------------------------------------


def test_messages_normalise_numpy_input_and_are_hashable():
    s = RobotState(np.int64(2), np.array([1, 2]), np.array([0.5, 0.0]), 0.2, 0.5, seq=3)
    assert s.position == (1.0, 2.0) and type(s.position[0]) is float
    assert type(s.id) is int
    assert s == RobotState(2, (1.0, 2.0), (0.5, 0.0), 0.2, 0.5, 3)
    assert len({s, RobotState(2, (1.0, 2.0), (0.5, 0.0), 0.2, 0.5, 3)}) == 1
    with pytest.raises(AttributeError):
        s.seq = 4  # type: ignore[misc]


@pytest.mark.parametrize(
    "make",
    [
        lambda: RobotState(0, (1, 2, 3)),
        lambda: RobotState(-1, (0, 0)),
        lambda: RobotState(0, (0, 0), uncertainty=1.5),
        lambda: RobotState(0, (0, 0), radius=-0.1),
        lambda: RobotState(0, (0, 0), seq=2**32),
        lambda: Pose(0, (0, 0), seq=-1),
        lambda: Command(1.5, (0, 0)),
        lambda: Control("explode"),
        lambda: Control("stop", id=-2),
    ],
)
def test_invalid_messages_are_rejected(make):
    with pytest.raises((TypeError, ValueError)):
        make()


def test_topics_and_names():
    assert [
        topic_of(m) for m in (state(0), Pose(0, (0, 0)), Command(0, (0, 0)), Control("kill"))
    ] == ["state", "pose", "cmd", "control"]
    with pytest.raises(TypeError):
        topic_of("hello")
    assert dds_topic_name("cmd") == "rt/buvc/cmd"
    assert dds_topic_name("pose", namespace="/team2/") == "rt/team2/pose"
    assert idl_typename("state") == "buvc_msgs::msg::dds_::RobotState_"
    assert check_topics(["cmd", "control"]) == ("control", "cmd")
    with pytest.raises(ValueError, match="unknown topic"):
        check_topics(["states"])


def test_control_addressing():
    assert Control("stop").id == ALL_ROBOTS
    assert Control("stop").applies_to(5)
    assert Control("stop", 3).applies_to(3) and not Control("stop", 3).applies_to(4)


# -- in-memory bus --------------------------------------------------------------------


def test_endpoint_satisfies_the_protocol():
    bus = InMemoryBus()
    assert isinstance(bus.endpoint("a"), Transport)


def test_zero_delay_delivers_in_the_same_step_to_everyone_but_the_sender():
    bus = InMemoryBus()
    a, b, c = bus.endpoint("a"), bus.endpoint("b"), bus.endpoint("c")
    a.publish(state(0))
    assert a.poll() == []
    assert b.poll() == [state(0)]
    assert c.poll() == [state(0)]
    assert bus.stats == BusStats(published=1, delivered=2, dropped=0, pending=0)


@pytest.mark.parametrize("delay", [1, 3, 7])
def test_fixed_delay_is_exact(delay):
    bus = InMemoryBus(delay_steps=delay)
    a, b = bus.endpoint("a"), bus.endpoint("b")
    for k in range(10):
        a.publish(state(k))
        got = b.poll()
        # published at step j, due at j + delay: exactly message k - delay is due now
        assert got == ([state(k - delay)] if k >= delay else [])
        bus.tick()


def test_delay_range_bounds_and_per_message_order():
    bus = InMemoryBus(delay_steps=(1, 4), seed=3)
    a, b = bus.endpoint("a"), bus.endpoint("b")
    arrival = {}
    for k in range(200):
        a.publish(state(k))
        for msg in b.poll():
            arrival[msg.seq] = bus.step
        bus.tick()
    late = b.poll()  # step 200: due at 200 or later -> only the last few publications
    assert all(m.seq >= 196 for m in late)
    bus.tick(4)
    late += b.poll()
    assert len(arrival) + len(late) == 200
    delays = [arrival[k] - k for k in range(196)]  # polled every step: exact delays
    assert min(delays) == 1 and max(delays) == 4
    assert set(delays) == {1, 2, 3, 4}


def test_late_poll_returns_everything_due_oldest_first():
    bus = InMemoryBus(delay_steps=(0, 5), seed=11)
    a, b = bus.endpoint("a"), bus.endpoint("b")
    for k in range(50):
        a.publish(state(k))
        bus.tick()
    bus.tick(5)
    got = b.poll()
    assert sorted(m.seq for m in got) == list(range(50))
    assert b.poll() == []  # poll drains
    assert bus.stats.pending == 0


def test_drop_rate_matches_probability():
    n, p = 20_000, 0.3
    bus = InMemoryBus(drop=p, seed=2024)
    a, b = bus.endpoint("a"), bus.endpoint("b")
    for k in range(n):
        a.publish(state(k % 1000))
    received = len(b.poll())
    stats = bus.stats
    assert stats.published == n and stats.delivered == received
    assert stats.dropped + stats.delivered == n
    sigma = np.sqrt(n * p * (1 - p))
    assert abs(stats.dropped - n * p) < 4 * sigma


def test_drop_decisions_are_independent_per_receiver():
    bus = InMemoryBus(drop=0.5, seed=5)
    a, b, c = bus.endpoint("a"), bus.endpoint("b"), bus.endpoint("c")
    for k in range(400):
        a.publish(state(k))
    seq_b = {m.seq for m in b.poll()}
    seq_c = {m.seq for m in c.poll()}
    assert seq_b != seq_c
    assert bus.stats.dropped + bus.stats.delivered == 800


def _run(seed) -> list[tuple[int, int, int]]:
    bus = InMemoryBus(delay_steps=(0, 3), drop=0.2, seed=seed)
    eps = [bus.endpoint(f"robot-{i}") for i in range(3)]
    log = []
    for step in range(30):
        for i, ep in enumerate(eps):
            ep.publish(state(step, robot=i))
        for i, ep in enumerate(eps):
            log += [(bus.step, i, m.id * 1000 + m.seq) for m in ep.poll()]
        bus.tick()
    return log


def test_same_seed_same_run_and_no_global_rng():
    global_state = np.random.get_state()  # noqa: NPY002 - checking it is left alone
    first = _run(42)
    after = np.random.get_state()  # noqa: NPY002
    assert np.array_equal(global_state[1], after[1]) and global_state[2] == after[2]
    assert _run(42) == first
    assert _run(np.random.default_rng(42)) == first
    assert _run(43) != first


def test_topic_filtering():
    bus = InMemoryBus()
    world = bus.endpoint("world", topics=["pose", "cmd", "control"])
    agent = bus.endpoint("agent", topics=("pose", "state", "cmd", "control"))
    other = bus.endpoint("other", topics="state")
    world.publish(Pose(0, (1, 1)))
    agent.publish(state(1))
    agent.publish(Command(0, (2, 2)))
    assert world.poll() == [Command(0, (2, 2))]
    assert agent.poll() == [Pose(0, (1, 1))]
    assert other.poll() == [state(1)]
    with pytest.raises(ValueError, match="no topic"):
        other.publish(Control("stop"))
    with pytest.raises(TypeError):
        world.publish({"id": 0})  # type: ignore[arg-type]


def test_closing():
    bus = InMemoryBus(delay_steps=2)
    a, b = bus.endpoint("a"), bus.endpoint("b")
    a.publish(state(0))
    assert bus.stats.pending == 1
    b.close()
    b.close()  # idempotent
    assert b.closed and bus.endpoints == ("a",)
    assert bus.stats.pending == 0  # its in-flight copy is discarded
    with pytest.raises(TransportClosedError):
        b.poll()
    with pytest.raises(TransportClosedError):
        b.publish(state(1))
    a.publish(state(2))  # nobody listens: fine
    with bus.endpoint("b") as b2:  # a closed name can be reused
        bus.tick(2)
        assert b2.poll() == []  # joined after both publications
    assert b2.closed
    with pytest.raises(ValueError, match="already named"):
        bus.endpoint("a")


@pytest.mark.parametrize(
    "kwargs", [{"delay_steps": -1}, {"delay_steps": (3, 1)}, {"delay_steps": 1.5}, {"drop": 1.2}]
)
def test_bad_bus_arguments(kwargs):
    with pytest.raises(ValueError):
        InMemoryBus(**kwargs)


def test_tick():
    bus = InMemoryBus()
    assert bus.step == 0 and bus.tick() == 1 and bus.tick(4) == 5 and bus.tick(0) == 5
    with pytest.raises(ValueError):
        bus.tick(-1)
