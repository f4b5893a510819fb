"""The world: robot motion, poses, crashes and joins, and the record of a distributed run.

The :class:`World` plays physics (and the motion-capture system): each step ``k`` it
publishes every live robot's :class:`~buvc.comms.messages.Pose`, collects the agents'
:class:`~buvc.comms.messages.Command` s for step ``k`` and moves each robot by its
command's ``velocity * dt``, shortened where the robot would touch an obstacle or the
region's edge (the world enforces obstacle safety itself, from the *true* position,
so positioning noise cannot push a robot into a wall). A unicycle's heading turns
toward the commanded target as its base controller would
(:func:`buvc.motion.controllers.desired_steps`). A missing command means "hold still"; a robot
without a command for ``missing_limit`` consecutive steps is removed. Unless it was sent
a crash (:meth:`World.note_kill`) it is *lost*: it keeps getting poses, and when its
agent answers again (a pause ended) it is readmitted as a join; the run is never
converged while a robot is lost, nor after a true gap below zero, and a run that ends
with no robot left, some lost, is a lost team (:attr:`World.team_lost`). Joins put a
new robot at a given point at a given time.

It records the same series as :func:`buvc.sim.run` (from its own full partition of the
live robots) and stops with the same rule, both from :mod:`buvc.core.iteration`
(:class:`~buvc.core.iteration.Recorder`, :func:`~buvc.core.iteration.update_stop`):
mean distance to the
commanded targets below ``stop.tolerance`` with the cost no longer falling
(``COST_SETTLED``) for ``STABLE_ITERATIONS`` steps, or ``stop.max_iterations``, or no
motion for ``STALL_ITERATIONS`` steps. On top of it, convergence is never declared while
one live robot is farther than its tolerance (:attr:`World.tolerances`) from the target
the world itself computes for it from the true positions (:attr:`World.true_errors`): a
team that is misled (a phantom, total loss) may well reach its own targets and stand
still. Without faults the run is the centralized one step for step, bit for bit; it
only goes on until *every* robot, not the mean, is within tolerance.

The result is a :class:`~buvc.core.result.SwarmResult`,
a :class:`~buvc.core.result.RunResult` whose robots may come and go (absent robots are NaN in
the series and ``null`` in ``metrics.json``).

``buvc world SCENARIO --agents N --domain D ...`` runs a world over Cyclone DDS
(``buvc swarm`` starts it; the loop is :func:`buvc.runtime.world_loop.serve_world`, the
command line :mod:`buvc.cli.world`).
"""

from __future__ import annotations

import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from buvc.config.scenario import Scenario
from buvc.core.iteration import Recorder, StopState, choose_targets, safe_steps
from buvc.core.metrics import clearances
from buvc.core.result import SwarmResult
from buvc.core.stop_rule import update_stop
from buvc.engines.protocol import make_engine
from buvc.motion.controllers import MotionState, desired_steps
from buvc.world import localization
from buvc.world.localization import LocalizationSettings
from buvc.world.robots import Robots

from ..comms.messages import Command, Pose
from ..errors import ScenarioError
from .agent import (
    TIMEOUT_STEPS,
    AgentSettings,
    closest_in,
    grown_cell,
    noise_growth,
    robot_parameters,
)
from .guard import ActuatorLimits, limit_motion, separate
from .swarm import step_of
from .validate import Rejections

__all__ = ["SwarmResult", "World"]


def _gap_to(p: np.ndarray, r: np.ndarray, q: np.ndarray, s: np.ndarray) -> float:
    """Smallest gap between the discs ``(p, r)`` and the discs ``(q, s)``."""
    if not len(p) or not len(q):
        return float("inf")
    d = np.hypot(*(p[:, None, :] - q[None, :, :]).transpose(2, 0, 1))
    return float((d - r[:, None] - s[None, :]).min())


@dataclass(frozen=True)
class _Join:
    id: int
    position: tuple[float, float]
    step: int


def require_one_range(scenario: Scenario) -> None:
    """Refuse per-robot communication ranges: agents announce no range of their
    own, so each would assume the cells' one (docs/method.md, Range)."""
    if scenario.robots.communication_ranges is not None:
        raise ScenarioError(
            "per-robot ranges are not supported by the distributed "
            "runtime; use one cells.communication_range",
            scenario.source,
            "robots.communication_range",
        )


class World:
    """The simulated robots of a distributed run (one instance per run).

    Parameters
    ----------
    scenario
        The experiment; its robots are ids ``0..n-1``.
    engine
        A prebuilt grid engine (default: built from the scenario).
    joins
        ``[((x, y), t), ...]``: robot ``n + j`` appears at ``(x, y)`` at time ``t`` s
        (postponed while the spot is not clear of robots and obstacles).
    noise
        ``R_u``: a shortcut for the scenario section ``localization: {model: uniform,
        bound: R_u}`` (each published position is off by a uniform point of the disc
        of radius ``lambda_i R_u``); 0 keeps the scenario's own ``localization``
        (:mod:`buvc.world.localization`; default exact poses).
    seed
        Seed of the noise (``localization.seed`` wins when set).
    missing_limit
        Consecutive steps without a command after which a robot is removed.
    join_lead
        A joiner's pose is published this many steps *before* it enters, so that its
        agent announces it and the neighbours already keep clear of its spot (use the
        largest message delay in steps, plus a few under loss). Until it enters, the
        world ignores its commands and it is not part of the record.
    holdoff
        After a robot joins or is removed, convergence is not declared for this many
        steps (default: the agents' neighbour timeout, ``TIMEOUT_STEPS``): until then the
        survivors may still be avoiding the crashed robot's last known place.
    """

    def __init__(
        self,
        scenario: Scenario,
        engine=None,
        *,
        joins: Iterable[tuple[Sequence[float], float]] = (),
        noise: float = 0.0,
        seed: int | None = 0,
        missing_limit: int = 3,
        join_lead: int = 0,
        holdoff: int = TIMEOUT_STEPS,
    ) -> None:
        require_one_range(scenario)
        if noise > 0:
            scenario = scenario.replace(
                localization=LocalizationSettings(model="uniform", bound=float(noise))
            )
        self.scenario = scenario
        self.engine = make_engine(scenario, "grid") if engine is None else engine
        team = scenario.robots
        dt = scenario.controller.dt
        self._joins = [
            _Join(team.n + j, (float(p[0]), float(p[1])), step_of(t, dt))
            for j, (p, t) in enumerate(joins)
        ]
        n = team.n + len(self._joins)
        params = [robot_parameters(scenario, i) for i in range(n)]
        self.radii = np.array([r for r, _ in params])
        self.uncertainties = np.array([lam for _, lam in params])
        self._start = np.vstack([team.positions, *(np.array([j.position]) for j in self._joins)])
        self._pos = self._start.astype(float).copy()
        self._vel = np.zeros((n, 2))
        self._head = np.concatenate([team.start_headings(), np.zeros(len(self._joins))])
        self._alive = np.zeros(n, dtype=bool)
        self._alive[: team.n] = True
        self._entered = self._alive.copy()
        self._missing = np.zeros(n, dtype=int)
        self._target = np.full((n, 2), np.nan)
        # Published poses are estimates: true position + the localisation error.
        self._loc = scenario.localization
        self._rng = localization.generator(self._loc, seed)
        self._fix = localization.start(self._loc, self.uncertainties, self._rng)
        self._missing_limit = int(missing_limit)
        # Robots removed without a crash sent them (a paused or lost agent): they keep
        # getting poses, and one that answers again is readmitted.
        self._lost: set[int] = set()
        self._killed: set[int] = set()
        self._contact = False  # a true gap below zero was recorded
        self._holdoff = int(holdoff)
        self._join_lead = int(join_lead)
        self._changed = -self._holdoff
        self._rec = Recorder(scenario, self.engine, n, masked=True)
        self._stop = StopState()
        self.events: list[str] = []
        #: Received messages dropped by validation, by reason (buvc.runtime.validate).
        self.rejected = Rejections()
        #: Commands the actuator guard changed, by reason (buvc.runtime.guard).
        self.guarded = Rejections()
        self._limits = ActuatorLimits.from_controller(scenario.controller)
        self._before = self._pos.copy()  # positions at the previous step
        # A robot's tolerance: the stop rule's, plus what positioning noise hides from
        # the team (its own estimate is off by up to lambda_i * size, and the neighbours'
        # by up to lambda_max * size, which moves its cell). size: the bound, or 3 sigma.
        self._noise = max(float(self._loc.bound), 3.0 * float(self._loc.sigma))
        #: Per robot: how far from the world's own target it may be at convergence.
        self.tolerances = scenario.stop.tolerance + self._noise * (
            self.uncertainties + float(np.max(self.uncertainties, initial=0.0))
        )
        #: Per robot (NaN if absent): distance to the world's own target, last step.
        self.true_errors = np.full(n, np.nan)
        self.step = 0
        self._clipped = 0
        self._t0 = time.perf_counter()

    @property
    def recorder(self) -> Recorder:
        """The run's record so far (the live view reads its last row)."""
        return self._rec

    @property
    def n(self) -> int:
        """Robots ever in the run (the scenario's team plus the joiners)."""
        return len(self._pos)

    @property
    def time(self) -> float:
        """The world clock: ``step * dt`` seconds."""
        return self.step * self.scenario.controller.dt

    @property
    def live(self) -> list[int]:
        """Ids of the robots in the world now."""
        return [int(i) for i in np.flatnonzero(self._alive)]

    @property
    def converged(self) -> bool:
        return self._stop.converged

    @property
    def stalled(self) -> bool:
        return self._stop.stalled

    @property
    def done(self) -> bool:
        return self._stop.done

    @property
    def target_error(self) -> float:
        """Mean distance of the live robots to their targets at the last recorded step."""
        rows = self._rec.rows["target_errors"]
        return float(np.nanmean(rows[-1])) if rows else float("nan")

    @property
    def expected(self) -> list[int]:
        """Ids that get a pose this step: the live robots and the announced joiners."""
        ann = [
            j.id
            for j in self._joins
            if not self._entered[j.id] and self.step >= j.step - self._join_lead
        ]
        return sorted(self.live + ann)

    def begin_step(self) -> list[int]:
        """Admit the joins due now (if their spot is clear); returns the ids that joined."""
        joined = []
        for j in self._joins:
            if j.step > self.step or self._entered[j.id]:
                continue
            live = self.live
            p = np.array([j.position])
            gap = np.hypot(*(self._pos[live] - p).T) - self.radii[live] - self.radii[j.id]
            clear = clearances(p, self.radii[[j.id]], self.scenario.environment)[0]
            if (gap.size and gap.min() < 0) or clear < 0:
                continue  # not clear yet: try again next step
            self._alive[j.id] = self._entered[j.id] = True
            self._changed = self.step
            self._vel[j.id], self._head[j.id] = 0.0, 0.0
            self.events.append(f"k={self.step}: robot {j.id} joined at {list(j.position)}")
            joined.append(j.id)
        return joined

    @property
    def lost(self) -> list[int]:
        """Robots removed while alive as far as the world knows (no command for
        ``missing_limit`` steps, no crash sent them) and not back since."""
        return sorted(self._lost)

    @property
    def team_lost(self) -> bool:
        """Whether the run ended with no robot left, some of them lost (not crashed)."""
        return self.done and not self.live and bool(self._lost)

    def note_kill(self, robot: int) -> None:
        """Robot ``robot`` was sent a crash (``--kill``): its removal is no loss."""
        self._killed.add(int(robot))

    def poses(self) -> list[Pose]:
        """The measured pose of every live robot (and announced joiner) for this step,
        and of the lost robots (so that an agent that comes back can answer)."""
        out = []
        for i in sorted({*self.expected, *self._lost}):
            p = self._pos[i] + self._fix.errors[i]
            out.append(
                Pose(i, tuple(p), float(self._head[i]), self.time, self.step, tuple(self._vel[i]))
            )
        return out

    def finish_step(self, commands: Mapping[int, Command] | Iterable[Command]) -> bool:
        """Record step ``k`` with the commands received for it, then advance.

        Returns ``True`` when the run is over (converged, out of steps, stalled or no
        robot left); the world then no longer moves.
        """
        if self.done:
            return True
        if not isinstance(commands, Mapping):
            commands = {c.id: c for c in commands}
        for i in sorted(self._lost):
            c = commands.get(i)
            if c is not None and c.seq == self.step:  # back (a pause ended): a join
                self._lost.discard(i)
                self._alive[i], self._missing[i], self._changed = True, 0, self.step
                self._vel[i] = 0.0
                self.events.append(f"k={self.step}: robot {i} readmitted (it answered again)")
        cmds = {i: c for i, c in commands.items() if c.seq == self.step and self._alive[i]}
        live = self.live
        if not live:
            self._stop = StopState(done=True)
            return True
        for i, c in cmds.items():
            self._target[i] = c.target
        for i in live:
            if np.isnan(self._target[i, 0]):
                self._target[i] = self._pos[i]
        robots = Robots(self._pos[live], self.radii[live], self.uncertainties[live])
        part = self.engine.partition(robots, self.scenario.cells)
        sample = self._rec.record(
            robots,
            self._head[live],
            self._target[live],
            part,
            self._clipped,
            alive=self._alive,
            localization_errors=np.hypot(*self._fix.errors[live].T),
        )
        # Wrecks (removed robots) are still bodies: the true gap counts them.
        wrecks = self.wrecks
        if wrecks:
            gap = _gap_to(self._pos[live], self.radii[live], self._pos[wrecks], self.radii[wrecks])
            rows = self._rec.rows["pair_gaps"]
            rows[-1] = min(rows[-1], gap)
        gaps = self._rec.rows["pair_gaps"]
        self._contact = self._contact or bool(gaps and gaps[-1] < 0)
        # Convergence is judged against the targets the world itself computes from the
        # true positions, not only the ones the agents command: a team misled (a
        # phantom, total loss) may well reach its own targets and stand still. Every
        # live robot must be within its own tolerance, not only the mean.
        self.true_errors[:] = np.nan
        self.true_errors[live] = self._true_errors(robots, part, live)
        # Never converged after contact, or while a live robot is lost.
        hold = (
            self.step < self._changed + self._holdoff
            or self._contact
            or bool(self._lost)
            or bool(np.any(self.true_errors[live] >= self.tolerances[live]))
        )
        self._stop = update_stop(self._stop, self.scenario.stop, sample, hold=hold)
        if self.done:
            self._rec.keep_last()
            return True
        self._advance(live, cmds)
        self._fix = localization.advance(self._loc, self.uncertainties, self._fix, self._rng)
        return False

    def _true_errors(self, robots: Robots, part, live: list[int]) -> np.ndarray:
        """Distance of each live robot to the target of the world's own partition.

        A wreck is an obstacle, as the agents treat a robot silent beyond their timeout:
        a target behind its body moves to the closest point of the cell cut by it.
        """
        local = self.scenario.replace(robots=robots)
        targets, _ = choose_targets(local, part, self._pos[live], self._before[live])
        wrecks = self.wrecks
        cells = self.scenario.cells
        rc = np.inf if cells.communication_range is None else float(cells.communication_range)
        for k, i in enumerate(live if wrecks else ()):
            d = np.hypot(*(self._pos[wrecks] - self._pos[i]).T)
            near = [
                w
                for w, dw in zip(wrecks, d, strict=True)
                if dw <= rc + self.radii[w] + self.radii[i]
            ]
            if not near or len(part.polygons[k]) < 3:
                continue
            rows = [i, *near]
            grow = np.array(
                [
                    noise_growth(
                        AgentSettings(noise=self._noise),
                        cells,
                        self.uncertainties[i],
                        self.uncertainties[w],
                    )
                    for w in near
                ]
            )
            poly = grown_cell(
                part.polygons[k],
                Robots(self._pos[rows], self.radii[rows], self.uncertainties[rows]),
                cells,
                list(range(1, len(rows))),
                grow,
            )
            if len(poly) >= 3:
                targets[k] = closest_in(poly, targets[k : k + 1])[0]
        return np.hypot(*(self._pos[live] - targets).T)

    @property
    def wrecks(self) -> list[int]:
        """Ids of the removed robots: their bodies stay where they stopped."""
        return [int(i) for i in np.flatnonzero(self._entered & ~self._alive)]

    def _advance(self, live: list[int], cmds: Mapping[int, Command]) -> None:
        ctrl = self.scenario.controller
        env = self.scenario.environment
        idx = np.array(live)
        motion = MotionState(self._pos[idx], self._vel[idx], self._head[idx])
        want, _, headings = desired_steps(ctrl, motion, self._target[idx])
        vel = np.zeros((len(idx), 2))
        has = np.array([i in cmds for i in live])
        for k, i in enumerate(live):
            if has[k]:
                vel[k] = cmds[i].velocity
        # The actuator guard (buvc.runtime.guard): finite, within the limits ...
        why: dict[str, int] = {}
        unicycle = ctrl.type == "unicycle"
        vel[has] = limit_motion(
            vel[has],
            self._limits,
            why,
            previous=self._vel[idx][has],
            headings=self._head[idx][has] if unicycle else None,
        )
        steps = vel * ctrl.dt
        # Obstacle safety from the true position; only robots a step away from the
        # boundary can touch it (the ray cast is the expensive part).
        reach = env.clearance(self._pos[idx]) - self.radii[idx]
        wall = np.zeros(len(idx), dtype=bool)
        near = np.flatnonzero(has & (np.hypot(*steps.T) >= reach))
        steps[near], wall[near] = safe_steps(
            env, self._pos[idx[near]], steps[near], self.radii[idx[near]], margin=0.0
        )
        vel[wall] = steps[wall] / ctrl.dt
        self._before = self._pos.copy()
        # ... and no contact with another robot or a wreck, whatever was commanded.
        wrecks = np.array(self.wrecks, dtype=int)
        every = np.concatenate([idx, wrecks])
        moving = np.concatenate([vel, np.zeros((len(wrecks), 2))])
        holding = np.concatenate([~has, np.ones(len(wrecks), bool)])
        vel = separate(moving, self._pos[every], self.radii[every], ctrl.dt, why, holding=holding)[
            : len(idx)
        ]
        steps = vel * ctrl.dt
        self.guarded.merge(why)
        off = np.hypot(*(steps - want).T) > 1e-9 * np.hypot(*want.T) + 1e-15
        self._clipped = int(np.count_nonzero(has & (wall | off)))
        self._pos[idx] += steps
        self._vel[idx] = vel
        self._head[idx] = np.where(has, headings, self._head[idx])
        self._missing[idx] = np.where(has, 0, self._missing[idx] + 1)
        for i in live:
            if self._missing[i] >= self._missing_limit:
                self._alive[i] = False
                self._changed = self.step
                if i not in self._killed:
                    self._lost.add(i)
                self.events.append(
                    f"k={self.step}: robot {i} removed (no command for {self._missing_limit} steps)"
                )
        self.step += 1

    def result(self, messages: Mapping | None = None) -> SwarmResult:
        """The run so far as a :class:`SwarmResult`."""
        team = Robots(self._start, self.radii, self.uncertainties)
        result = self._rec.result(
            self._stop,
            self.step,
            time.perf_counter() - self._t0,
            scenario=self.scenario.replace(robots=team),
            events=tuple(self.events),
            messages=messages,
            rejected=self.rejected.as_dict(),
            guarded=self.guarded.as_dict(),
            alive_at_end=tuple(self.live),
            lost=tuple(self.lost),
        )
        assert isinstance(result, SwarmResult)  # the record is masked
        return result
