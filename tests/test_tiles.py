"""Spatial tiles: an agent hears only the robots its tiles reach, still hears a neighbour
that enters range in time, and a tiled swarm runs as ``buvc run`` (docs/runtime.md,
"An agent hears only its neighbours")."""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import shapely
from hypothesis import given, settings
from hypothesis import strategies as st

import buvc
from buvc.comms.tiles import HOLD_STEPS, Tiling, tiles_within, tiling_for

coord = st.floats(-20, 20, allow_nan=False)
point = st.tuples(coord, coord)


@settings(deadline=None)
@given(point, st.floats(0, 5), st.floats(0.3, 3))
def test_tiles_within_are_the_squares_within_the_distance(p, d, size):
    # Independent: shapely's distance from the point to each nearby square.
    got = tiles_within(p, d, size)
    x0, y0 = math.floor(p[0] / size), math.floor(p[1] / size)
    k = math.ceil(d / size) + 2
    for i in range(x0 - k, x0 + k + 1):
        for j in range(y0 - k, y0 + k + 1):
            box = shapely.box(i * size, j * size, (i + 1) * size, (j + 1) * size)
            dist = box.distance(shapely.Point(p))
            if abs(dist - d) > 1e-9:  # on the boundary either answer is fine
                assert ((i, j) in got) == (dist < d), (i, j, dist)


@given(point, st.floats(0, 1), st.floats(0, 2 * math.pi))
def test_a_robot_within_reach_is_in_a_tile_read(a, frac, angle):
    t = tiling_for(2.5, 1.0, 0.1)
    assert t is not None
    d = frac * (t.reach + t.hold)
    b = (a[0] + d * math.cos(angle), a[1] + d * math.sin(angle))
    assert t.tile_of(b) in t.reader_tiles(a)
    assert t.tile_of(a) in t.writer_tiles(a) | {t.tile_of(a)}


@settings(max_examples=60, deadline=None)
@given(
    st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1)), min_size=40, max_size=40),
    st.lists(st.tuples(st.floats(-1, 1), st.floats(-1, 1)), min_size=40, max_size=40),
    point,
    st.floats(0, 6),
)
def test_endpoints_exist_hold_steps_before_they_are_needed(moves_a, moves_b, a, gap):
    # The argument of docs/runtime.md, step by step: two robots move at most v_max dt per
    # step (any way); whenever they are within reach, the writer of b's tile and a's
    # reader of it both exist, and have for HOLD_STEPS steps (time to be matched).
    v, dt = 1.0, 0.1
    t = tiling_for(2.5, v, dt)
    assert t is not None
    b = (a[0] + gap, a[1])
    writers: dict = {}
    readers: dict = {}

    def update(made, want, keep, k):
        for tile in want - set(made):
            made[tile] = k
        for tile in set(made) - keep:
            del made[tile]

    for k, (ma, mb) in enumerate(zip(moves_a, moves_b, strict=True)):
        if k:
            a = _step(a, ma, v * dt)
            b = _step(b, mb, v * dt)
        own = t.tile_of(b)
        update(writers, t.writer_tiles(b) | {own}, t.writer_tiles(b, True) | {own}, k)
        update(readers, t.reader_tiles(a), t.reader_tiles(a, True), k)
        if math.dist(a, b) <= t.reach and k >= HOLD_STEPS:
            assert own in writers and own in readers
            assert k - max(writers[own], readers[own]) >= HOLD_STEPS or (
                max(writers[own], readers[own]) == 0  # made at the start, before step 0
            )


def _step(p, m, length):
    norm = math.hypot(*m)
    if norm == 0:
        return p
    s = length / max(norm, 1.0)
    return (p[0] + m[0] * s, p[1] + m[1] * s)


def test_tiling_refuses_a_bad_size():
    with pytest.raises(ValueError, match="size"):
        Tiling(size=0.0, reach=1.0, hold=0.1)


# Robot b's side: a child process that drives robot 1 from (x0, 0.5) toward -x at full
# speed, one step every DT s of wall time (real time, as on robots), writing its state.
DRIVE = """
import json, sys, time
from buvc.comms.dds import DdsTransport
from buvc.comms.messages import RobotState
from buvc.comms.tiles import Tiling
spec = json.loads(sys.argv[1])
t = DdsTransport(spec["domain"], namespace=spec["ns"], role="agent", robot_id=1,
                 roster=[0, 1], tiling=Tiling(*spec["tiling"]))
x = spec["x0"]
t.place((x, 0.5))
print("ready", flush=True)
start = float(sys.stdin.readline())  # the parent's start time, once both are placed
for k in range(spec["steps"]):
    while time.time() < start + k * spec["dt"]:
        time.sleep(0.002)
    t.publish(RobotState(1, (x - spec["v"] * spec["dt"] * k, 0.5), seq=k, stamp=k * spec["dt"]))
print(json.dumps(t.tile_counts), flush=True)
t.close()
"""


@pytest.mark.dds
def test_a_neighbour_approaching_at_full_speed_is_heard_before_it_is_in_range():
    pytest.importorskip("cyclonedds")
    from buvc.comms.dds import DdsTransport, pid_domain_id
    from buvc.comms.messages import RobotState

    v, dt, rc = 2.0, 0.1, 2.0  # closing at 4 m/s: 0.4 m a step
    tiling = tiling_for(rc, v, dt)
    assert tiling is not None
    steps, x_a, x_b = 40, 0.5, 16.5
    domain, ns = pid_domain_id(), f"tiles_{os.getpid()}"
    a = DdsTransport(domain, namespace=ns, role="agent", robot_id=0, roster=[0, 1], tiling=tiling)
    a.place((x_a, 0.5))
    spec = {
        "domain": domain,
        "ns": ns,
        "tiling": [tiling.size, tiling.reach, tiling.hold],
        "x0": x_b,
        "v": v,
        "dt": dt,
        "steps": steps,
    }
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    child = subprocess.Popen(
        [sys.executable, "-c", DRIVE, json.dumps(spec)],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
        env=env,
    )
    assert child.stdin is not None and child.stdout is not None
    assert child.stdout.readline().strip() == "ready"
    start = time.time() + 0.5  # both placed: their endpoints are being matched
    child.stdin.write(f"{start!r}\n")
    child.stdin.flush()
    got: dict[int, tuple[RobotState, float]] = {}  # b's states by step, with arrival
    outside = 0
    try:
        for k in range(steps):
            here = (x_a + v * dt * k, 0.5)
            a.publish(RobotState(0, here, seq=k, stamp=k * dt))  # a's tiles follow it
            deadline = start + (k + 1) * dt  # a's step k, in real time
            while time.time() < deadline:
                a.wait(max(deadline - time.time(), 0.0))
                for msg in a.poll():
                    if isinstance(msg, RobotState) and msg.id == 1:
                        outside += not tiling.hears(here, msg.position)
                        got.setdefault(msg.seq, (msg, time.time()))
        end = time.time() + 10.0  # a child behind schedule (a loaded machine): its last
        while steps - 1 not in got and time.time() < end:
            a.wait(0.1)
            for msg in a.poll():
                if isinstance(msg, RobotState) and msg.id == 1:
                    outside += not tiling.hears(here, msg.position)
                    got.setdefault(msg.seq, (msg, time.time()))
        counts = a.tile_counts
    finally:
        a.close()
        out, _ = child.communicate(timeout=30)
    assert child.returncode == 0
    gap = [x_b - x_a - 2 * v * dt * k for k in range(steps)]  # b's distance at step k
    in_range = [k for k in range(steps) if gap[k] <= rc]
    assert in_range and in_range[0] > 10  # b starts far out of reach, then comes in
    # Not delivered while far: the first state taken was within the tiles' reach.
    first = min(got)
    assert gap[first] <= tiling.reach + 2 * tiling.hold and first > 5
    assert outside == 0 and counts["far"] == 0
    assert json.loads(out.strip().splitlines()[-1])["far"] == 0
    # Heard before it was in range, and then every state it wrote while in range (a
    # writer or reader not yet matched when b entered a new tile would lose them). Each
    # arrived soon after it was due: within a second, a bound for a machine at load 300
    # (typically within a few ms), far less than a discovery retried at a heartbeat.
    assert first < in_range[0]
    for k in in_range:
        assert k in got, (k, sorted(got))
        assert got[k][1] - (start + k * dt) < 10 * dt, (k, got[k][1] - start - k * dt)


# Six robots on two far-apart pairs and a pair in between: with range 1.2 some never hear
# others, which a tiled transport must not deliver; the run must still be buvc run's.
SPREAD = [
    "domain.rectangle=[0, 0, 8, 2]",
    "robots.positions=[[0.5, 0.6], [1.1, 1.2], [3.8, 0.7], [4.3, 1.3], [7.0, 0.6], [7.5, 1.3]]",
    "cells.kind=buvc",
    "cells.communication_range=1.2",
    "grid.resolution=0.1",
    "stop.max_iterations=8",
    "controller.type=single_integrator",
]


class Recording:
    """A DDS transport that notes which robots' states it delivered (not a stand-in: it
    passes every call through)."""

    def __init__(self, transport):
        self._t = transport
        self.ids: set[int] = set()

    def poll_sourced(self):
        out = self._t.poll_sourced()
        self.ids |= {m.id for m, _ in out if type(m).__name__ == "RobotState"}
        return out

    def poll(self):
        return [m for m, _ in self.poll_sourced()]

    def __getattr__(self, name):
        return getattr(self._t, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._t.close()


@pytest.mark.dds
def test_a_tiled_swarm_over_dds_runs_as_buvc_run():
    pytest.importorskip("cyclonedds")
    from buvc.comms.dds import DdsTransport, pid_domain_id
    from buvc.comms.tiles import scenario_tiling
    from buvc.engines.protocol import make_engine
    from buvc.runtime.agent import AgentState
    from buvc.runtime.agent_loop import serve
    from buvc.runtime.world import World
    from buvc.runtime.world_loop import serve_world

    sc = buvc.load("paper-2", SPREAD)
    n = sc.robots.n
    tiling = scenario_tiling(sc)
    assert tiling is not None
    domain, ns = pid_domain_id(), f"tiled_{os.getpid()}"
    agents = []
    for i in range(n):
        t = DdsTransport(
            domain, namespace=ns, role="agent", robot_id=i, roster=range(n), tiling=tiling
        )
        t.place(tuple(sc.robots.positions[i]))
        agents.append(Recording(t))
    world_t = DdsTransport(
        domain,
        topics=("control", "pose", "cmd"),
        namespace=ns,
        role="world",
        roster=range(n),
        tiling=tiling,
    )
    eng = make_engine(sc, "grid")
    why: dict[int, str] = {}
    counts: dict[int, dict] = {}

    def agent(i, transport):
        with transport:
            why[i] = serve(
                transport,
                sc,
                eng,
                AgentState.initial(sc, i),
                state_wait=1.5,
                idle_timeout=60.0,
                tiling=tiling,
            )
            counts[i] = transport.tile_counts

    threads = [
        threading.Thread(target=agent, args=(i, t), daemon=True) for i, t in enumerate(agents)
    ]
    for th in threads:
        th.start()
    world = World(sc, eng)
    with world_t:
        assert serve_world(world, world_t, agents=n, cmd_timeout=10.0, startup_timeout=30.0)
    for th in threads:
        th.join(30.0)
    assert why == {i: "kill" for i in range(n)}
    over_dds = world.result()
    alone = buvc.run(sc)
    assert over_dds.iterations == alone.iterations
    np.testing.assert_array_equal(over_dds.positions, alone.positions)
    # The ends never heard each other: DDS did not deliver what the tiles do not reach.
    assert 4 not in agents[0].ids and 5 not in agents[0].ids and 0 not in agents[5].ids
    assert 1 in agents[0].ids and 3 in agents[2].ids  # but their neighbours, yes
    assert all(c["far"] == 0 for c in counts.values()), counts
