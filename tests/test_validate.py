"""Received-message validation, decoding of untrusted bytes, and the actuator guard."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from buvc.comms.messages import (
    TOPICS,
    Command,
    Control,
    MessageError,
    Pose,
    RobotState,
    decode,
)
from buvc.runtime.guard import ActuatorLimits, guard_velocities, min_distance
from buvc.runtime.validate import (
    REASONS,
    Limits,
    Rejections,
    SeqState,
    check,
    check_seq,
    check_state,
)

LIM = Limits(
    bounds=(0.0, 0.0, 2.0, 2.0),
    max_speed=0.5,
    radii=(0.1, 0.1, 0.2),
    uncertainties=(0.0, 0.5, 0.5),
    joiners=1,
)

floats = st.floats(allow_nan=True, allow_infinity=True, width=64)
ints = st.integers(min_value=-(2**40), max_value=2**40)
pairs = st.tuples(floats, floats)


def _build(cls, *args):
    """The message, or ``None`` if the constructor refuses the values (as decoding does)."""
    try:
        return cls(*args)
    except (TypeError, ValueError):
        return None


@settings(max_examples=300, deadline=None)
@given(topic=st.sampled_from(sorted(TOPICS)), data=st.binary(max_size=120))
def test_decode_random_bytes_gives_a_message_or_message_error(topic, data):
    try:
        msg = decode(topic, data)
    except MessageError:
        return
    assert isinstance(msg, TOPICS[topic])
    assert check(msg, LIM, now=0.0) in (None, *REASONS)


@settings(max_examples=200, deadline=None)
@given(st.sampled_from(["state", "pose", "cmd", "control"]), st.data())
def test_decode_of_a_truncated_or_corrupted_valid_sample_never_raises_otherwise(topic, data):
    msg = {
        "state": RobotState(2, (1.0, 1.0), radius=0.2, uncertainty=0.5, seq=4, stamp=1.0),
        "pose": Pose(1, (0.5, 0.5), 0.3, 1.0, 9),
        "cmd": Command(0, (1.0, 1.5), (0.1, 0.0), 1.0, 9),
        "control": Control("kill", 2, 1.0),
    }[topic]
    raw = bytearray(msg.to_idl().serialize())
    assert decode(topic, bytes(raw)) == msg  # the decoder agrees with the encoder
    cut = data.draw(st.integers(0, len(raw)))
    flips = data.draw(
        st.lists(st.tuples(st.integers(0, len(raw) - 1), st.integers(0, 255)), max_size=6)
    )
    for at, byte in flips:
        raw[at] = byte
    try:
        decode(topic, bytes(raw[: len(raw) - cut] if cut else raw))
    except MessageError:
        pass


@settings(max_examples=400, deadline=None)
@given(i=ints, p=pairs, v=pairs, r=floats, u=floats, seq=ints, stamp=floats, now=st.floats(-10, 10))
def test_an_accepted_state_satisfies_every_invariant(i, p, v, r, u, seq, stamp, now):
    msg = _build(RobotState, i, p, v, r, u, seq, stamp)
    if msg is None:
        return
    reason = check_state(msg, LIM, now)
    assert reason is None or reason in REASONS
    if reason is None:  # an independent restatement of what acceptance promises
        values = [*msg.position, *msg.velocity, msg.radius, msg.uncertainty, msg.stamp]
        assert all(math.isfinite(x) for x in values)
        assert 0 <= msg.id <= 3
        assert -0.2 <= msg.position[0] <= 2.2 and -0.2 <= msg.position[1] <= 2.2
        assert math.hypot(*msg.velocity) <= 0.75 + 1e-9
        if msg.id < 3:
            assert (msg.radius, msg.uncertainty) == (LIM.radii[msg.id], LIM.uncertainties[msg.id])
        else:
            assert 0.1 <= msg.radius <= 0.2 and 0.0 <= msg.uncertainty <= 0.5
        assert now - LIM.stamp_window <= msg.stamp <= now + LIM.future


@settings(max_examples=300, deadline=None)
@given(
    kind=st.sampled_from([Pose, Command, Control]),
    a=ints,
    b=pairs,
    c=pairs,
    d=floats,
    e=ints,
    now=st.floats(-5, 5),
)
def test_random_poses_commands_controls_are_accepted_or_rejected_with_a_reason(
    kind, a, b, c, d, e, now
):
    if kind is Pose:
        msg = _build(Pose, a, b, d, c[0], e, c)
    elif kind is Command:
        msg = _build(Command, a, b, c, d, e)
    else:
        msg = _build(Control, "kill", a, d)
    if msg is None:
        return
    reason = check(msg, LIM, now)
    assert reason is None or reason in REASONS
    if reason is None and kind is not Control:
        numbers = [*(msg.position if kind is Pose else msg.target), *msg.velocity]
        assert all(math.isfinite(x) for x in numbers)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(st.integers(0, 2**32 - 1), st.floats(0, 0.5)), max_size=30))
def test_seq_state_changes_only_on_acceptance(events):
    state, t = SeqState(), 0.0
    for seq, dt in events:
        t += dt
        reason, new = check_seq(state, 0, seq, t, LIM)
        if reason is None:
            assert new.get(0) == (seq, t)
        else:
            assert reason in ("seq_old", "seq_jump", "duplicate") and new is state
        state = new


def test_seq_rule_wrap_restart_and_silence():
    s = SeqState(((0, 2**32 - 2, 0.0),))
    assert check_seq(s, 0, 3, 0.1, LIM)[0] is None  # wraps past 2**32 - 1
    s = SeqState(((0, 5000, 0.0),))
    assert check_seq(s, 0, 0, 0.1, LIM)[0] is None  # counter restarted
    assert check_seq(s, 0, 4000, 0.1, LIM)[0] == "seq_old"
    assert check_seq(s, 0, 4000, 0.1 + LIM.reset_after, LIM)[0] is None  # silent long
    assert check_seq(s, 0, 6201, 0.1, LIM)[0] == "seq_jump"


def test_the_attacks_of_the_issue_are_rejected_with_their_reason():
    nan = float("nan")
    assert check(Pose(0, (nan, 1.0)), LIM, 0.0) == "not_finite"
    assert check(Pose(0, (math.inf, 1.0)), LIM, 0.0) == "not_finite"
    assert check(Command(0, (1.0, 1.0), (nan, 0.0)), LIM, 0.0) == "not_finite"
    assert check(Command(0, (1.0, 1.0), (3.0, 0.0)), LIM, 0.0) == "too_fast"
    assert check(Command(0, (1.0, 1.0), (-6.0, 5.0)), LIM, 0.0) == "too_fast"
    assert check(RobotState(77, (1.0, 1.0), radius=1e6), LIM, 0.0) == "unknown_id"
    assert check(RobotState(3, (1.0, 1.0), radius=5.0, uncertainty=0.5), LIM, 0.0) == "radius"
    assert check(RobotState(0, (1.0, 1.0), radius=0.1, stamp=nan), LIM, 0.0) == "not_finite"
    assert check(RobotState(0, (1.0, 1.0), radius=0.1, stamp=50.0), LIM, 0.0) == "stamp"
    assert check(Pose(0, (9.0, 1.0)), LIM, 0.0) == "out_of_bounds"
    assert check(Control("kill", 12), LIM, 0.0) == "unknown_id"
    counts = Rejections()
    for msg in (Pose(0, (nan, 1.0)), Pose(1, (1.0, 1.0)), Pose(0, (math.inf, 0.0))):
        counts.add(check(msg, LIM, 0.0))
    assert counts.as_dict() == {"not_finite": 2}


# -- the actuator guard ----------------------------------------------------------------


def _apart(n, rng):
    pos, radii = [], []
    while len(pos) < n:
        p, r = rng.uniform(0, 2, 2), rng.uniform(0.05, 0.2)
        if all(np.hypot(*(p - q)) >= r + s for q, s in zip(pos, radii, strict=True)):
            pos.append(p)
            radii.append(r)
    return np.array(pos), np.array(radii)


@settings(max_examples=40, deadline=None)
@given(
    st.integers(1, 6),
    st.integers(0, 2**31),
    st.lists(floats, min_size=16, max_size=16),
    st.sampled_from([None, 0.5]),
    st.sampled_from([None, 2.0]),
)
def test_guard_output_is_finite_within_limits_and_never_makes_contact(n, seed, raw, accel, turn):
    rng = np.random.default_rng(seed)
    pos, radii = _apart(n, rng)
    vel = np.array(raw[: 2 * n], float).reshape(n, 2)
    lim = ActuatorLimits(max_speed=0.5, dt=0.1, max_accel=accel, max_turn_rate=turn)
    prev = rng.uniform(-0.3, 0.3, (n, 2))
    heads = rng.uniform(-3, 3, n)
    out, why = guard_velocities(vel, pos, radii, lim, previous=prev, headings=heads)
    assert np.isfinite(out).all() and set(why) <= {
        "not_finite",
        "speed",
        "accel",
        "turn",
        "contact",
    }
    assert (np.hypot(*out.T) <= 0.5 + 1e-9).all()
    if accel is not None and not set(why) & {"contact", "speed", "not_finite"}:
        assert (np.hypot(*(out - prev).T) <= accel * 0.1 + 1e-6).all()
    # An independent check of the closed form: sample the motion.
    p = pos[None] + np.linspace(0, 1, 41)[:, None, None] * (out * lim.dt)[None]
    a, b = np.triu_indices(n, 1)
    assert (np.hypot(*(p[:, a] - p[:, b]).transpose(2, 0, 1)) >= radii[a] + radii[b] - 1e-9).all()


def test_guard_lets_a_legal_command_through_unchanged():
    lim = ActuatorLimits(max_speed=1.0, dt=0.1)
    pos, radii = np.array([[0.0, 0.0], [1.0, 0.0]]), np.array([0.1, 0.1])
    vel = np.array([[0.3, 0.2], [-0.5, 0.1]])
    out, why = guard_velocities(vel, pos, radii, lim)
    assert why == {} and np.array_equal(out, vel)


def test_min_distance_matches_sampling():
    rng = np.random.default_rng(3)
    p, s, q, u = (rng.normal(size=(50, 2)) for _ in range(4))
    t = np.linspace(0, 1, 2001)[:, None, None]
    sampled = np.hypot(*((p + t * s) - (q + t * u)).transpose(2, 0, 1)).min(axis=0)
    assert np.allclose(min_distance(p, s, q, u), sampled, atol=1e-5)
    assert (min_distance(p, s, q, u) <= sampled + 1e-12).all()


@pytest.mark.parametrize("vel", [[np.nan, 0.0], [np.inf, 1.0], [1e308, -1e308]])
def test_guard_never_executes_a_non_finite_or_huge_command(vel):
    lim = ActuatorLimits(max_speed=0.2, dt=0.1)
    out, _ = guard_velocities(np.array([vel]), np.zeros((1, 2)), np.array([0.1]), lim)
    assert np.isfinite(out).all() and np.hypot(*out[0]) <= 0.2 + 1e-12


@given(st.integers(0, 2**32 - 1), st.integers(0, 2**32 - 1))
def test_serial_numbers_order_as_rfc_1982(a, b):
    from buvc.runtime.validate import newer

    d = (a - b) % 2**32
    assert newer(a, b) == (0 < d < 2**31)
    if d not in (0, 2**31):  # of two distinct numbers not 2^31 apart, one is newer
        assert newer(a, b) != newer(b, a)


@given(
    st.lists(
        st.tuples(
            st.sampled_from(["genuine", "forger"]),
            st.floats(0.0, 10.0),
            st.floats(0.0, 10.0),
            st.integers(0, 2**32 - 1),
        ),
        max_size=30,
    )
)
def test_a_second_writer_never_moves_a_bound_robot(samples):
    from buvc.runtime.validate import StateGate, admit_state

    lim = Limits(
        bounds=(0.0, 0.0, 10.0, 10.0), max_speed=1.0, radii=(0.1, 0.1), uncertainties=(0.0, 0.0)
    )
    gate = StateGate()
    _, gate = admit_state(gate, RobotState(1, (5.0, 5.0), seq=0, stamp=0.0), "genuine", lim, 0.0)
    t, seq = 0.0, 0
    for writer, x, y, s in samples:
        t += 0.1
        if writer == "genuine":
            seq += 1
            s = seq
        before = gate.get(1)
        why, gate = admit_state(gate, RobotState(1, (x, y), seq=s, stamp=t), writer, lim, t)
        now = gate.get(1)
        if writer == "forger":
            assert why == "wrong_writer" and now == before and 1 in gate.doubtful
        elif why is None:  # a genuine state is taken only if the robot could get there
            dist = ((x - before.position[0]) ** 2 + (y - before.position[1]) ** 2) ** 0.5
            assert dist <= 1.5 * (t - before.stamp) + 1e-9
            assert now.position == (x, y) and now.writer == "genuine"
        else:
            assert why == "too_far" and now == before
