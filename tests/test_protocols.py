"""The transport and engine protocols: conformance of every implementation, and one
agent loop that gives the same run over the in-memory bus and over real DDS."""

from __future__ import annotations

import threading

import numpy as np
import pytest

import buvc
from buvc.comms.bus import InMemoryBus
from buvc.comms.transport import Transport, check_transport
from buvc.engines.protocol import make_engine
from buvc.errors import ContractError
from buvc.runtime.agent import AgentState
from buvc.runtime.agent_loop import serve
from buvc.runtime.world import World
from buvc.runtime.world_loop import serve_world

# Three robots, all-to-all, a coarse grid: a few lock-step steps are enough to compare.
TINY = [
    "robots.positions=[[1.0, 1.0], [1.6, 1.2], [1.2, 1.8]]",
    "grid.resolution=0.1",
    "stop.max_iterations=6",
    "controller.type=single_integrator",
]


def _swarm(scenario, world_transport, agent_transports) -> buvc.runtime.world.SwarmResult:
    """The world's runner and one ``serve`` agent loop per robot, each in its own thread."""
    eng = make_engine(scenario, "grid")
    why: dict[int, str] = {}

    def agent(i, transport):
        with transport:
            why[i] = serve(
                transport,
                scenario,
                eng,
                AgentState.initial(scenario, i),
                state_wait=1.5,
                idle_timeout=60.0,
            )

    threads = [
        threading.Thread(target=agent, args=(i, t), daemon=True)
        for i, t in enumerate(agent_transports)
    ]
    for t in threads:
        t.start()
    world = World(scenario, eng)
    with world_transport:
        assert serve_world(
            world, world_transport, agents=len(threads), cmd_timeout=10.0, startup_timeout=30.0
        )
    for t in threads:
        t.join(30.0)
    assert why == {i: "kill" for i in range(len(threads))}
    return world.result()


def test_one_agent_loop_runs_the_same_over_the_bus_and_over_dds():
    pytest.importorskip("cyclonedds")
    from buvc.comms.dds import DdsTransport, pid_domain_id

    sc = buvc.load("paper-2", TINY)
    n = sc.robots.n
    bus = InMemoryBus()
    over_bus = _swarm(
        sc,
        bus.endpoint("world", ("control", "pose", "cmd")),
        [bus.endpoint(f"agent-{i}") for i in range(n)],
    )
    domain = pid_domain_id()
    over_dds = _swarm(
        sc,
        DdsTransport(domain, topics=("control", "pose", "cmd")),
        [DdsTransport(domain) for _ in range(n)],
    )
    alone = buvc.run(sc)
    assert over_bus.iterations == over_dds.iterations == alone.iterations
    np.testing.assert_array_equal(over_bus.positions, over_dds.positions)
    np.testing.assert_array_equal(over_bus.positions, alone.positions)


def test_both_transports_keep_the_contract():
    bus = InMemoryBus()
    check_transport(bus.endpoint("a"), bus.endpoint("b"))
    pytest.importorskip("cyclonedds")
    from buvc.comms.dds import DdsTransport, pid_domain_id

    domain = pid_domain_id()
    a, b = DdsTransport(domain), DdsTransport(domain)
    assert isinstance(a, Transport)
    check_transport(a, b)


def test_the_transport_check_names_a_broken_rule():
    class Echoing:
        """Hands a publisher its own message back: not a transport."""

        def __init__(self, endpoint):
            self._e = endpoint
            self.topics = endpoint.topics
            self._mine = []

        def publish(self, msg):
            self._mine.append(msg)
            self._e.publish(msg)

        def poll(self):
            out, self._mine = self._mine + self._e.poll(), []
            return out

        def __getattr__(self, name):
            return getattr(self._e, name)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self._e.close()

    bus = InMemoryBus()
    with pytest.raises(ContractError, match="its own message"):
        check_transport(Echoing(bus.endpoint("a")), bus.endpoint("b"), timeout=1.0)


@pytest.mark.parametrize(
    "kind, rc, visibility",
    [("voronoi", None, False), ("buvc", 2.0, False), ("buffered", None, True)],
)
def test_both_engines_keep_the_contract_and_mean_the_same(kind, rc, visibility):
    from buvc.cells.convex import convex_cells
    from buvc.config.scenario import CellSettings
    from buvc.core.metrics import coverage_cost
    from buvc.engines.protocol import check_engine

    sc = buvc.load("paper-6", ["grid.resolution=0.02"])
    cells = CellSettings(kind, communication_range=rc, visibility=visibility)
    team = sc.robots
    grid = check_engine(make_engine(sc, "grid"), team, cells)
    exact = check_engine(make_engine(sc, "exact"), team, cells)
    assert [tuple(x) for x in grid.neighbors] == [tuple(x) for x in exact.neighbors]
    np.testing.assert_array_equal(grid.ranges, exact.ranges)
    ref = convex_cells(
        team.positions,
        cells.effective_radii(team),
        cells.effective_uncertainties(team),
        sc.environment.bounds,
        rc,
    )
    for i in range(team.n):  # the same convex cell, without the range disc, in both
        np.testing.assert_allclose(_area(grid.polygons[i]), _area(ref.polygon(i)), rtol=1e-12)
        np.testing.assert_allclose(_area(exact.polygons[i]), _area(ref.polygon(i)), rtol=1e-9)
    g, e = (coverage_cost(make_engine(sc, k), team, cells) for k in ("grid", "exact"))
    assert g == pytest.approx(e, rel=0.01)


def _area(v) -> float:
    x, y = np.asarray(v, float).T
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
