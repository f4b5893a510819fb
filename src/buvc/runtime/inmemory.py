"""A whole distributed run in one process: a :class:`~buvc.runtime.world.World` and one
agent per robot over :class:`~buvc.comms.bus.InMemoryBus` es, stepped in lock-step.

Two buses carry the messages:

- the *wire* (``pose``, ``cmd``) between the world and the agents: reliable, no delay
  (the world's radio to its robots, or the robot's own computer);
- the *link* (``state``) between agents: it drops each copy with probability ``drop``
  and delays it by ``delay`` steps (fixed, or uniform in ``(lo, hi)``).

Each step ``k``: the world publishes the poses of step ``k``; every agent reads its
pose and broadcasts its state (phase A); every agent reads the states due at step ``k``
(this step's, with zero delay) and answers with a command (phase B); the world records
step ``k``, checks the stop rule and moves the robots; both buses tick. Every random
decision comes from seeded generators, so a run is reproducible; with no loss and no
delay each agent computes exactly what :func:`buvc.sim.run` computes for its robot.

Examples
--------
>>> import buvc
>>> sc = buvc.load("paper-2", ["grid.resolution=0.05", "stop.max_iterations=5"])
>>> run_inmemory(sc, drop=0.3, delay=(0, 2), seed=1).iterations
5
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass

from buvc.config.scenario import Scenario
from buvc.engines.protocol import make_engine

from ..comms.bus import InMemoryBus, InMemoryEndpoint
from ..comms.messages import Command, Pose, RobotState
from .agent import AgentSettings, AgentState, agent_step, announce
from .swarm import step_of
from .world import SwarmResult, World


@dataclass
class _Agent:
    state: AgentState
    wire: InMemoryEndpoint
    link: InMemoryEndpoint


def default_listen_steps(drop: float, delay: int | tuple[int, int]) -> int:
    """Steps a new agent listens before moving: the largest delay, plus two under loss."""
    hi = delay if isinstance(delay, int) else int(delay[1])
    return int(hi) + (2 if drop > 0 else 0)


def run_inmemory(
    scenario: Scenario,
    drop: float = 0.0,
    delay: int | tuple[int, int] = 0,
    seed: int = 0,
    kills: Iterable[tuple[int, float]] = (),
    joins: Iterable[tuple[Sequence[float], float]] = (),
    *,
    noise: float = 0.0,
    settings: AgentSettings | None = None,
    join_lead: int | None = None,
    engine=None,
    progress: Callable[[World], None] | None = None,
) -> SwarmResult:
    """Run a scenario with one in-process agent per robot.

    Parameters
    ----------
    scenario
        The experiment.
    drop, delay
        Loss probability and delay in steps (``d`` or ``(lo, hi)``) of the agents' link.
    seed
        Seed of the link's decisions and of the world's positioning noise.
    kills
        ``[(i, t), ...]``: robot ``i``'s agent crashes at time ``t`` seconds (it stops
        answering; the world removes the robot after ``missing_limit`` silent steps).
    joins
        ``[((x, y), t), ...]``: robot ``n + j`` appears at ``(x, y)`` at time ``t`` s.
        Its agent starts (and announces it) ``join_lead`` steps earlier.
    noise
        ``R_u`` of the world's positioning noise (also known to the agents).
    settings
        Agent settings (default: :func:`default_listen_steps` and ``noise``).
    join_lead
        Steps a joiner is announced before it enters (default
        :func:`default_listen_steps`; see :class:`~buvc.runtime.world.World`).
    engine
        A prebuilt grid engine for the scenario.
    progress
        Called with the world after each step.

    Returns
    -------
    SwarmResult
        The run, with ``messages`` the link's :class:`~buvc.comms.bus.BusStats`.
    """
    eng = make_engine(scenario, "grid") if engine is None else engine
    if settings is None:
        settings = AgentSettings(listen_steps=default_listen_steps(drop, delay), noise=noise)
    dt = scenario.controller.dt
    crash = {int(i): step_of(t, dt) for i, t in kills}
    world = World(
        scenario,
        eng,
        joins=joins,
        noise=noise,
        seed=seed,
        join_lead=default_listen_steps(drop, delay) if join_lead is None else join_lead,
    )
    link = InMemoryBus(delay_steps=delay, drop=drop, seed=seed)
    wire = InMemoryBus()
    to_world = wire.endpoint("world", ("pose", "cmd"))
    agents: dict[int, _Agent] = {}
    started: set[int] = set()
    while not world.done:
        k = world.step
        for i in [i for i in agents if crash.get(i, k + 1) <= k]:
            world.note_kill(i)
            agents[i].wire.close()
            agents[i].link.close()
            del agents[i]
        world.begin_step()
        for i in world.expected:
            if i not in started and crash.get(i, k + 1) > k:
                started.add(i)
                agents[i] = _Agent(
                    AgentState.initial(scenario, i),
                    wire.endpoint(f"agent-{i}", ("pose", "cmd")),
                    link.endpoint(f"agent-{i}", ("state",)),
                )
        for pose in world.poses():
            to_world.publish(pose)
        poses: dict[int, Pose] = {}
        for i in sorted(agents):
            mine = [m for m in agents[i].wire.poll() if isinstance(m, Pose) and m.id == i]
            if mine:
                poses[i] = mine[-1]
                agents[i].link.publish(announce(agents[i].state, poses[i]))
        for i in sorted(poses):
            a = agents[i]
            heard = [m for m in a.link.poll() if isinstance(m, RobotState)]
            a.state, command, _ = agent_step(
                a.state, poses[i], heard, poses[i].stamp, scenario, eng, settings
            )
            a.wire.publish(command)
        world.finish_step([m for m in to_world.poll() if isinstance(m, Command)])
        wire.tick()
        link.tick()
        if progress is not None:
            progress(world)
    for a in agents.values():
        a.wire.close()
        a.link.close()
    return world.result(messages=asdict(link.stats))
