"""One robot's agent: its own BUVC cell, target and safe step, from what it knows.

The decision logic is a pure function, :func:`agent_step`, over a frozen
:class:`AgentState`; it does no I/O, so the same code runs in the deterministic
in-memory runner (:mod:`buvc.runtime.inmemory`) and in a real process
(:func:`buvc.runtime.agent_loop.serve`, ``buvc agent``) that talks Cyclone DDS.

Each control step ``k`` the agent

1. gets its :class:`~buvc.comms.messages.Pose` for step ``k`` from the world and
   broadcasts its :class:`~buvc.comms.messages.RobotState` (:func:`announce`);
2. merges the neighbours' states that reached it (through a lossy, delayed link),
   forgets those older than a timeout and ignores those out of communication range;
3. computes **only its own cell** with :meth:`buvc.engines.grid.GridEngine.cell` (itself plus
   the neighbours it knows), picks its target with the simulation's own code
   (:func:`buvc.core.iteration.choose_targets` for its row: the obstacle strategies of
   :mod:`buvc.motion.strategies`) and takes the simulation's control step for its robot
   (:func:`buvc.core.iteration.advance`: :func:`buvc.motion.controllers.desired_steps`, shortened by
   :func:`buvc.core.iteration.safe_steps` to the cell and the safe set);
4. sends a :class:`~buvc.comms.messages.Command`: the target and the velocity
   ``step / dt`` that the world applies for one ``dt``.

**Stale neighbours.** A neighbour whose newest state is ``tau`` seconds old (world
time: ``now - stamp``) may have moved up to ``v_max tau`` since (``v_max`` =
``controller.max_speed``). The step is clipped against a *safety cell* in which that
neighbour's radius is ``r_j + v_max tau`` (plus ``R_u (lambda_i + lambda_j)`` when the
world adds positioning noise of size ``lambda R_u``, less what ``robust`` cells' buffers
already hold: :func:`noise_growth`), so the cell keeps clear of every
place the neighbour can be. The *target* comes from the nominal cell (true radii at
the last known positions): inflating it would move the centroid with every lost
message, and a team would never settle. With fresh information both cells coincide
and the agent computes exactly what the centralized simulation computes.

**Silent robots.** The agent knows the team's roster from the scenario. A robot it has
never heard from is where it started, grown by ``v_max t``. A robot silent for longer
than the timeout is no longer a coverage neighbour (its region is re-covered), but it
is never forgotten: its body at its last known position stays an obstacle of the safety
cell, since a crashed robot still stands where it stopped. (A robot that is alive but
unheard for longer than the timeout may have moved on; the world's actuator guard,
:mod:`buvc.runtime.guard`, is the last line against contact then.)
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, replace

import numpy as np

from buvc.cells.convex import clip_cells
from buvc.cells.halfplanes import BOX
from buvc.config.scenario import CellSettings, Scenario
from buvc.core.iteration import advance, choose_targets, outside_own_cells
from buvc.motion.controllers import MotionState, desired_steps
from buvc.world.localization import robust_margins
from buvc.world.robots import Robots

from ..comms.messages import Command, Pose, RobotState, Vec2

#: Default neighbour timeout, in control steps (``timeout = TIMEOUT_STEPS * dt``).
TIMEOUT_STEPS = 20


@dataclass(frozen=True)
class AgentSettings:
    """How an agent treats what it hears.

    Parameters
    ----------
    timeout
        Forget a neighbour whose newest state is older than this (seconds of world
        time; ``None``: ``TIMEOUT_STEPS * dt``). A crashed robot's cell is re-covered
        this long after its last message. Too short a timeout forgets live neighbours
        during bursts of loss, which is unsafe.
    listen_steps
        Steps after start (or a join) during which the agent only listens and holds
        still, so that it knows its neighbours before it moves.
    noise
        ``R_u``: the world's positioning noise is at most ``lambda_i R_u`` per robot;
        it is added to the neighbours' radii in the safety cell.
    max_speed
        ``v_max`` used to grow stale neighbours (default ``controller.max_speed``).
    """

    timeout: float | None = None
    listen_steps: int = 0
    noise: float = 0.0
    max_speed: float | None = None


@dataclass(frozen=True)
class Neighbour:
    """The newest state heard from one neighbour, and the position it had before."""

    state: RobotState
    previous: Vec2 | None = None


@dataclass(frozen=True)
class AgentState:
    """Everything an agent remembers between steps (immutable).

    Attributes
    ----------
    id, radius, uncertainty
        The robot's identity, ``r_i`` and ``lambda_i``.
    neighbours
        Newest known state per neighbour, sorted by id.
    previous
        Own position at the previous step (the ``paper`` strategy's motion direction).
    steps
        Steps taken so far.
    area, clipped, known
        Diagnostics of the last step: own cell's area, whether the step was shortened
        (or held) for safety, and the ids used in the cell.
    roster
        ``(id, x, y, r, lambda)`` of the scenario's team at the start: a robot never
        heard from is assumed there, grown by what it can have moved since.
    """

    id: int
    radius: float
    uncertainty: float
    neighbours: tuple[Neighbour, ...] = ()
    previous: Vec2 | None = None
    steps: int = 0
    area: float = 0.0
    clipped: bool = False
    known: tuple[int, ...] = ()
    roster: tuple[tuple[int, float, float, float, float], ...] = ()

    @classmethod
    def initial(
        cls,
        scenario: Scenario,
        robot_id: int,
        radius: float | None = None,
        uncertainty: float | None = None,
    ) -> AgentState:
        """A fresh agent for robot ``robot_id`` (radius and lambda from the scenario)."""
        r, lam = robot_parameters(scenario, robot_id)
        team = scenario.robots
        roster = tuple(
            (
                i,
                float(team.positions[i, 0]),
                float(team.positions[i, 1]),
                float(team.radii[i]),
                float(team.uncertainties[i]),
            )
            for i in range(team.n)
        )
        return cls(
            int(robot_id),
            r if radius is None else float(radius),
            lam if uncertainty is None else float(uncertainty),
            roster=roster,
        )


def robot_parameters(scenario: Scenario, robot_id: int) -> tuple[float, float]:
    """``(r_i, lambda_i)`` of robot ``robot_id``; robots beyond the scenario's team
    (joiners) get robot 0's values."""
    team = scenario.robots
    j = robot_id if 0 <= robot_id < team.n else 0
    return float(team.radii[j]), float(team.uncertainties[j])


def announce(state: AgentState, pose: Pose) -> RobotState:
    """The state the agent broadcasts for ``pose``: stamped with the world's time and step."""
    return RobotState(
        state.id,
        pose.position,
        pose.velocity,
        state.radius,
        state.uncertainty,
        seq=pose.seq,
        stamp=pose.stamp,
    )


def merge(
    neighbours: tuple[Neighbour, ...], states: Iterable[RobotState], own_id: int
) -> tuple[Neighbour, ...]:
    """The neighbour table updated with ``states``; older or duplicate samples are ignored."""
    table = {n.state.id: n for n in neighbours}
    for s in states:
        if s.id == own_id:
            continue
        old = table.get(s.id)
        if old is None:
            table[s.id] = Neighbour(s, None)
        elif 0 < (s.seq - old.state.seq) % 2**32 < 2**31:  # RFC 1982: s is newer
            table[s.id] = Neighbour(s, old.state.position)
    return tuple(table[i] for i in sorted(table))


def timeout_of(settings: AgentSettings, scenario: Scenario) -> float:
    """The neighbour timeout in seconds."""
    if settings.timeout is not None:
        return float(settings.timeout)
    return TIMEOUT_STEPS * scenario.controller.dt


def noise_growth(settings: AgentSettings, cells: CellSettings, lam_i: float, lam_j: float) -> float:
    """How much a neighbour grows for the world's positioning noise: ``R_u (lambda_i +
    lambda_j)`` less what the cells' buffer already holds for it.

    ``robust`` cells widen the pair's buffer by their own error margins (from the
    scenario's ``localization``, :func:`buvc.world.localization.robust_margins`); growing the
    neighbour by the whole noise as well would count the same error twice.

    Examples
    --------
    >>> from buvc.world.localization import LocalizationSettings
    >>> loc = LocalizationSettings(model="uniform", bound=0.1)
    >>> s = AgentSettings(noise=0.1)
    >>> round(noise_growth(s, CellSettings(kind="buvc", localization=loc), 0.5, 1.0), 12)
    0.15
    >>> noise_growth(s, CellSettings(kind="robust", localization=loc), 0.5, 1.0)
    0.0
    """
    need = settings.noise * (lam_i + lam_j)
    if need <= 0 or cells.kind != "robust":
        return need
    # Bounded models: the pair's margins exactly; Gaussian: those of the pair alone, no
    # larger than the cell's (its margin grows with the team's largest sigma).
    pair, _ = robust_margins(cells.localization, [lam_i, lam_j])
    return max(0.0, need - float(pair.sum()))


def grown_cell(
    polygon: np.ndarray, robots: Robots, cells: CellSettings, stale: list[int], grow: np.ndarray
) -> np.ndarray:
    """The nominal cell of row 0 cut by the half-planes of the ``stale`` rows with their
    radii grown by ``grow``.

    A grown neighbour's half-plane is its nominal one moved toward ``p_0`` (same normal),
    so cutting the nominal cell by it gives exactly the cell of the grown team.
    """
    radii = np.array(cells.effective_radii(robots), float)
    radii[stale] += grow
    lambdas = np.asarray(cells.effective_uncertainties(robots), float)
    v, count, _ = clip_cells(
        robots.positions,
        radii,
        lambdas,
        np.array([0]),
        np.array([stale]),
        polygon[None].astype(float),
        np.array([len(polygon)]),
        np.full((1, len(polygon)), BOX, dtype=np.int64),
    )
    return v[0, : count[0]]


def closest_in(polygon: np.ndarray, targets: np.ndarray) -> np.ndarray:
    """``targets`` (one row) moved to the closest point of ``polygon`` if outside it."""
    import shapely
    from shapely.ops import nearest_points

    poly = shapely.Polygon(polygon)
    point = shapely.Point(targets[0])
    if not poly.is_valid or poly.covers(point):
        return targets
    near = nearest_points(poly, point)[0]
    return np.array([[near.x, near.y]])


def agent_step(
    state: AgentState,
    own_pose: Pose,
    neighbour_states: Iterable[RobotState],
    now: float,
    scenario: Scenario,
    engine,
    settings: AgentSettings | None = None,
    doubtful: Iterable[int] = (),
) -> tuple[AgentState, Command, RobotState]:
    """One control step of one robot, without I/O.

    Parameters
    ----------
    state
        What the agent remembers.
    own_pose
        The world's measurement of this robot for the current step.
    neighbour_states
        States received since the previous step (any order; stale ones are ignored).
    now
        The current time in the world's clock (seconds; normally ``own_pose.stamp``).
    scenario
        The experiment (cells, controller, obstacle strategy, environment).
    engine
        The scenario's :class:`~buvc.engines.grid.GridEngine`.
    settings
        Timeout, listening and noise settings (:class:`AgentSettings`).
    doubtful
        Neighbours whose news may be forged (another writer claimed them, or a state of
        theirs was impossible: :class:`buvc.runtime.validate.StateGate`). Silent beyond
        the timeout, such a neighbour is not taken to stand where it was last trusted:
        it stays grown by ``v_max`` times the age of that state, wherever it may be.

    Returns
    -------
    new_state, command, robot_state
        The updated memory, the command for the world and the state to broadcast.

    Examples
    --------
    >>> import buvc
    >>> sc = buvc.load("paper-3", ["grid.resolution=0.05"])
    >>> eng = buvc.make_engine(sc)
    >>> a0, a1 = AgentState.initial(sc, 0), AgentState.initial(sc, 1)
    >>> p0, p1 = Pose(0, (0.4, 1.0)), Pose(1, (1.0, 0.5))
    >>> s0, cmd, _ = agent_step(a0, p0, [announce(a1, p1)], 0.0, sc, eng)
    >>> s0.known, cmd.seq  # robot 1 heard; robot 2, in range, not yet: at its start
    ((1, 2), 0)
    """
    settings = AgentSettings() if settings is None else settings
    ctrl = scenario.controller
    cells = scenario.cells
    p = np.array(own_pose.position, float)
    mine = announce(state, own_pose)
    table = merge(state.neighbours, neighbour_states, state.id)
    limit = timeout_of(settings, scenario)
    heard = {n.state.id for n in table}
    # Robots of the roster never heard from are where they started, grown by what they
    # can have moved since (their "state" is the start, at time 0).
    unheard = tuple(
        Neighbour(RobotState(i, (x, y), radius=r, uncertainty=lam))
        for i, x, y, r, lam in state.roster
        if i != state.id and i not in heard
    )
    v_max = ctrl.max_speed if settings.max_speed is None else settings.max_speed
    rc = np.inf if cells.communication_range is None else float(cells.communication_range)
    doubt = frozenset(int(i) for i in doubtful)
    chosen, grow, silent, moving = [], [], [], []
    for n in (*table, *unheard):
        s = n.state
        near = np.hypot(s.position[0] - p[0], s.position[1] - p[1])
        if now - s.stamp > limit:
            # Silent beyond the timeout: no longer a coverage neighbour, but its body is
            # still an obstacle (a crashed robot stands where it stopped). A doubtful
            # one may be anywhere it can have driven to since it was last trusted.
            reach = v_max * max(now - s.stamp, 0.0) if s.id in doubt else 0.0
            if near <= rc + s.radius + state.radius + reach:
                silent.append(s)
                moving.append(reach)
            continue
        extra = v_max * max(now - s.stamp, 0.0)
        extra += noise_growth(settings, cells, state.uncertainty, s.uncertainty)
        if near <= rc + extra:
            chosen.append(n)
            grow.append(extra)
    positions = np.array([p, *(n.state.position for n in chosen)], float).reshape(-1, 2)
    radii = np.array([state.radius, *(n.state.radius for n in chosen)])
    lambdas = np.array([state.uncertainty, *(n.state.uncertainty for n in chosen)])
    robots = Robots(positions, radii, lambdas)
    part = engine.cell(robots, 0, cells)
    previous = np.array(
        [
            state.previous if state.previous is not None else p,
            *(n.previous if n.previous is not None else n.state.position for n in chosen),
        ],
        float,
    ).reshape(-1, 2)
    local = scenario.replace(robots=robots)
    targets, _ = choose_targets(local, part, positions, previous, rows=(0,))
    stale = [k for k, g in enumerate(grow, start=1) if g > 0]
    if silent:  # the obstacles join as extra rows, grown by the positioning noise only
        k0 = len(positions)
        obstacles = Robots(
            np.vstack([positions, [s.position for s in silent]]),
            np.concatenate([radii, [s.radius for s in silent]]),
            np.concatenate([lambdas, [s.uncertainty for s in silent]]),
        )
        stale += list(range(k0, k0 + len(silent)))
        grow = [
            *grow,
            *(
                noise_growth(settings, cells, state.uncertainty, s.uncertainty) + extra
                for s, extra in zip(silent, moving, strict=True)
            ),
        ]
    else:
        obstacles = robots
    if stale:
        rows = np.array(stale)
        safe_part = replace(
            part,
            polygons=(
                grown_cell(part.polygons[0], obstacles, cells, stale, np.array(grow)[rows - 1]),
            ),
        )
    else:
        safe_part = part
    if silent and len(safe_part.polygons[0]) >= 3:
        # A target behind a silent robot's body cannot be reached: aim at the closest
        # point of the safety cell instead (so the robot settles beside the obstacle).
        targets = closest_in(safe_part.polygons[0], targets)
    motion = MotionState(
        p[None], np.array(own_pose.velocity, float)[None], np.array([own_pose.heading], float)
    )
    listening = state.steps < settings.listen_steps
    # Robust cells: an estimate outside its own cell (or too near a wall) holds still.
    radii = cells.safety_radii(robots)[:1]
    held = bool(outside_own_cells(local, p[None], safe_part, radii)[0])
    if listening or held or len(safe_part.polygons[0]) < 3:
        # Listening, or an empty safety cell (the robot overlaps an inflated neighbour):
        # no motion is known to be safe, so hold still.
        want = desired_steps(ctrl, motion, targets)[0][0]
        step, velocity, cut = np.zeros(2), np.zeros(2), bool(np.any(want != 0))
    else:
        moved, shortened = advance(local, motion, targets, safe_part, radii)
        cut = bool(shortened[0])
        step = moved.positions[0] - p
        exact = not cut and ctrl.type in ("single_integrator", "double_integrator")
        velocity = moved.velocities[0] if exact else step / ctrl.dt
    target = (float(targets[0, 0]), float(targets[0, 1]))
    command = Command(
        state.id, target, (float(velocity[0]), float(velocity[1])), stamp=now, seq=own_pose.seq
    )
    new_state = replace(
        state,
        neighbours=table,
        previous=own_pose.position,
        steps=state.steps + 1,
        area=float(part.areas[0]),
        clipped=bool(cut),
        known=tuple(n.state.id for n in chosen),
    )
    return new_state, command, mine
