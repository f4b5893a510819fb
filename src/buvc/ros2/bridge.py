"""The control terminal of ``buvc ros``: the paper's Sec. 7 loop over ROS 2 topics.

Every period (``--rate``) the bridge

1. takes the robots' poses (:mod:`~buvc.ros2.pose_input`): ``/<ns>/odom`` placed in the
   map frame at the robot's scenario start, or, with ``--pose amcl``, the latest
   ``/<ns>/amcl_pose`` correction composed with the odometry since (tf's ``map ->
   odom``; λ_i from its covariance); a sample that is not finite, in the wrong frame,
   from another writer than the topic's, or an impossible jump is rejected and counted;
2. runs the iteration of :mod:`buvc.core.iteration` on them, as ``buvc run`` does: the cells
   (the scenario's engine), :func:`~buvc.core.iteration.choose_targets`,
   :meth:`~buvc.core.iteration.Recorder.record`, :func:`~buvc.core.iteration.update_stop` and
   :func:`~buvc.core.iteration.advance` (the controller's step, shortened to the robot's cell and
   safe set), planned over the period actually measured between iterations;
3. checks that step once more as if driven for a whole *horizon* (a command lasts until
   the next arrives: at least 0.5 s, 1.5 times the longest recent period, at most
   ``pose_timeout``, plus 0.25 s for the robot's speed to follow), shortening it with
   :func:`~buvc.core.iteration.safe_steps` where needed, then passes it through the world's
   actuator guard (:func:`buvc.runtime.guard.guard_velocities`: speed, non-finite
   values, no pair touching over the horizon), turns each robot's safe step into a
   unicycle command within the scenario's ``controller.max_speed`` and
   ``max_turn_rate`` (:func:`unicycle_command`), shaped for the robot's resolution
   (:mod:`~buvc.ros2.shaping`: zero within the dead band of its target, one quantum
   at least when farther, sent as the robot will truncate it) and publishes it on
   ``/<ns>/cmd_vel``;
4. publishes the cells (``/buvc/cells``, MarkerArray) and poses (``/buvc/poses``).

Each robot is planned with its radius grown by a bound on its pose error: 0.01 m plus
``odom_drift`` (5 %) of the distance it has driven for odometry; for AMCL the
correction's 0.01 m plus three standard deviations of its covariance, grown with the
distance and turn driven since (:func:`~buvc.ros2.frames.fused_error`). Keeping the
grown disc of the estimate clear keeps the true disc clear while the real error stays
within the bound; the metrics are recorded with the real radii at the measured poses.

A robot whose odometry has not come for ``pose_timeout`` s (AMCL may be quiet) is sent
zero and stays in the partition at its last pose, its radius grown by its speed limit
times its silence: a grown obstacle; convergence is not declared meanwhile. A foreign
writer on a robot's topics ends the run (:mod:`~buvc.ros2.discovery`). On every way out
every robot is sent zero velocity before the bridge returns (:meth:`Bridge.stop_all`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from buvc.config.scenario import Scenario
from buvc.core import iteration as core
from buvc.core.stop_rule import update_stop
from buvc.motion.controllers import MotionState
from buvc.world.robots import Robots

from ..errors import BuvcError
from ..runtime.guard import ActuatorLimits, guard_velocities
from .commands import CommandLink, CommandTypeError
from .discovery import Intrusion
from .frames import POSE_ERROR, SIGMA_FULL, PoseEstimate
from .node import RosNode
from .outcome import honest_stop
from .pose_input import (
    ODOM_DRIFT,
    PoseTrack,
    bound_writers,
    config_of,
    estimate,
    take_amcl,
    take_odom,
    writer_of,
)
from .recording import McapRecorder, map_msg, write_map
from .shaping import (
    TURTLEBOT3_QUANTUM,
    Actuator,
    dead_band,
    round_up_steps,
    stop_tolerance,
    unicycle_command,
)
from .topics import AMCL_POSE, BUVC_MAP, CELLS, ODOM, POSES
from .view import publish_view

#: The least time a command is assumed to last before the next one arrives (s).
LATENCY = 0.5
#: Time added to the horizon for the robot's speed to follow a command: a speed change
#: of up to a Burger's 0.22 m/s at its (modelled) 1 m/s² takes 0.22 s (s).
BRAKING = 0.25


class BridgeError(BuvcError):
    """The bridge cannot run (robots not heard at start-up, bad settings)."""


class IntrusionError(BuvcError):
    """A foreign writer on a robot's topics before the run began (exit status 3)."""


@dataclass(frozen=True)
class BridgeSettings:
    """How ``buvc ros`` talks to the robots (see the command's help)."""

    namespaces: tuple[str, ...]
    pose: str = "odom"
    stamped: bool | None = None
    rate: float = 10.0
    max_time: float | None = None
    pose_timeout: float = 1.0
    startup_timeout: float = 30.0
    sigma_full: float = SIGMA_FULL
    odom_drift: float = ODOM_DRIFT
    pose_error: float = POSE_ERROR
    latency: float = LATENCY
    quantum: float = TURTLEBOT3_QUANTUM
    #: commands to each robot's watchdog (RELAY_CMD_VEL, stamped), not to its cmd_vel
    watchdog: bool = False

    def __post_init__(self) -> None:
        if self.pose not in ("odom", "amcl"):
            raise BridgeError(f"--pose must be odom or amcl, got {self.pose!r}")
        if len(set(self.namespaces)) != len(self.namespaces):
            raise BridgeError(f"--robots: namespaces repeat: {','.join(self.namespaces)}")
        if not (math.isfinite(self.rate) and self.rate > 0):
            raise BridgeError(f"--rate must be a finite number > 0, got {self.rate}")
        if not (math.isfinite(self.quantum) and 0 <= self.quantum <= 0.1):
            raise BridgeError(f"--quantum must be in [0, 0.1], got {self.quantum}")


class Bridge:
    """The control terminal: a :class:`RosNode` and the core's iteration.

    Parameters
    ----------
    scenario
        The experiment; robot ``i`` is ``settings.namespaces[i]``.
    settings
        Topics, rates and timeouts.
    node
        The DDS participant (the caller opens and closes it).
    engine
        The partition engine (default: the scenario's grid engine).
    recorder
        An open :class:`~buvc.ros2.recording.McapRecorder`, or ``None``.
    observe
        Called as ``observe(recorder, partition, t)`` after each recorded iteration
        (the live view, :meth:`buvc.live.server.LiveView.observe`), or ``None``.
    """

    def __init__(
        self,
        scenario: Scenario,
        settings: BridgeSettings,
        node: RosNode,
        engine=None,
        recorder: McapRecorder | None = None,
        observe=None,
    ) -> None:
        from buvc.engines.protocol import make_engine

        n = scenario.robots.n
        if len(settings.namespaces) != n:
            raise BridgeError(
                f"--robots: {len(settings.namespaces)} namespaces for the "
                f"{n} robots of scenario {scenario.name!r}"
            )
        self.scenario = scenario
        self.settings = settings
        self.actuator = Actuator.of(scenario, settings.quantum)
        self.engine = make_engine(scenario, "grid") if engine is None else engine
        self.record = recorder
        self.observe = observe
        self.starts = [
            (float(p[0]), float(p[1]), float(h))
            for p, h in zip(
                scenario.robots.positions, scenario.robots.start_headings(), strict=True
            )
        ]
        self.odom_in = [node.reader(ODOM, ns) for ns in settings.namespaces]
        self.amcl_in = (
            [node.reader(AMCL_POSE, ns) for ns in settings.namespaces]
            if settings.pose == "amcl"
            else []
        )
        self.pose_config = [
            config_of(settings, start, lam, scenario.controller.max_speed)
            for start, lam in zip(self.starts, scenario.robots.uncertainties, strict=True)
        ]
        self.tracks = [PoseTrack() for _ in settings.namespaces]
        self.commands = CommandLink(
            node, settings.namespaces, self.actuator, settings.stamped, recorder, settings.watchdog
        )
        self.intrusion: Intrusion | None = None
        self.cells_out = node.writer(CELLS)
        self.poses_out = node.writer(POSES)
        self.map_out = node.writer(BUVC_MAP)
        self.node = node
        self.poses: list[PoseEstimate | None] = [None] * n
        self.rejected = 0
        self.rejections: dict[str, int] = {}  # rejected pose samples by reason
        self.times: list[float] = []
        self.events: list[str] = []
        self.reason = "not started"
        self.guard: dict[str, int] = {}  # actuator-guard changes by reason
        self._gaps: list[float] = []
        self._silent = np.zeros(n, dtype=bool)
        self._held = np.zeros(n, dtype=bool)
        self.held = np.zeros(n, dtype=int)  # iterations each robot was held
        self.stop_tolerance = float(scenario.stop.tolerance)

    # -- pose input ----------------------------------------------------------------

    def poll_poses(self) -> None:
        """Take every odometry and AMCL sample that came; keep each robot's estimate."""
        now = time.monotonic()
        for i, odom in enumerate(self.odom_in):
            amcl = self.amcl_in[i] if self.amcl_in else None
            # AMCL first: its stamp is placed in the odometry already held
            for sub, take in ((amcl, take_amcl), (odom, take_odom)):
                if sub is None:
                    continue
                for sample in sub.take():
                    self.tracks[i], why = take(
                        self.tracks[i], self.pose_config[i], sample, writer_of(sample), now
                    )
                    if why is not None:
                        self.rejected += 1
                        self.rejections[why] = self.rejections.get(why, 0) + 1
                        continue
                    if self.record is not None:
                        topic = f"/{self.settings.namespaces[i]}/{sub.topic.name}"
                        self.record.write(topic, sub.topic.typename, sample, time.time())
            self.poses[i] = estimate(self.tracks[i], self.pose_config[i])

    def wait_for_robots(self, should_stop: Callable[[], bool]) -> None:
        """Block until every robot's pose has come once (``startup_timeout``).

        Raises :class:`IntrusionError` on a foreign writer, :class:`BridgeError` if a
        robot is not heard."""
        deadline = time.monotonic() + self.settings.startup_timeout
        while any(p is None for p in self.poses):
            if should_stop():
                raise KeyboardInterrupt
            hit = self.check_intrusion()
            if hit is not None:
                raise IntrusionError(hit.line())
            if time.monotonic() >= deadline:
                missing = [
                    ns
                    for ns, p in zip(self.settings.namespaces, self.poses, strict=True)
                    if p is None
                ]
                topics = "odom" if self.settings.pose == "odom" else "odom and amcl_pose"
                raise BridgeError(
                    f"no pose from {', '.join(missing)} within "
                    f"{self.settings.startup_timeout:g} s (topics {topics}, "
                    f"domain {self.node.domain_id})"
                )
            self.node.wait(0.05)
            self.poll_poses()

    # -- command output ------------------------------------------------------------

    def send(self, i: int, v: float, w: float) -> None:
        """Publish ``(v, w)`` to robot ``i`` (:meth:`CommandLink.send`)."""
        self.commands.send(i, v, w)

    def stop_all(self, ack_timeout: float = 1.0) -> None:
        """Send every robot zero velocity and wait for the acknowledgements."""
        self.commands.stop_all(ack_timeout)

    def check_intrusion(self) -> Intrusion | None:
        """A foreign writer on a robot's topics (noted in :attr:`intrusion`), or ``None``."""
        if self.intrusion is None:
            self.intrusion = self.commands.intrusion(
                bound_writers(self.settings.namespaces, self.tracks)
            )
        return self.intrusion

    # -- the loop ------------------------------------------------------------------

    def run(self, should_stop: Callable[[], bool] = lambda: False):
        """Drive the robots until the stop rule, ``max_time`` or ``should_stop()``.

        Returns the run's :class:`~buvc.core.result.RunResult` (poses as measured). Every
        robot is sent zero velocity on the way out, whatever the reason.
        """
        try:
            return self._loop(should_stop)
        finally:
            self.stop_all()

    def _loop(self, should_stop: Callable[[], bool]):
        sc = self.scenario
        st = self.settings
        period = 1.0 / st.rate
        base_radii = sc.robots.radii.astype(float)
        turn_in_place = sc.controller.type != "unicycle"
        if st.watchdog:  # refuse to drive a robot no watchdog guards
            self.commands.find(should_stop)
        self.wait_for_robots(should_stop)
        try:
            self.commands.find(should_stop)
        except CommandTypeError as e:
            raise BridgeError(str(e)) from None
        hit = self.check_intrusion()
        if hit is not None:
            raise IntrusionError(hit.line())
        grid = map_msg(sc, time.time())
        self.map_out.write(grid)  # latched: RViz gets it whenever it joins
        if self.record is not None:
            write_map(
                self.record, sc, grid.header.stamp.sec + grid.header.stamp.nanosec * 1e-9, grid
            )
        rec = core.Recorder(sc, self.engine)
        stop = core.StopState()
        act = self.actuator
        band = dead_band(act, st.latency)
        # the stop rule reachable with truncated commands (docs/robots.md)
        stop_rule = dataclasses.replace(
            sc.stop, tolerance=stop_tolerance(sc.stop.tolerance, act, st.latency)
        )
        self.stop_tolerance = stop_rule.tolerance
        previous = None
        clipped = 0
        t0 = time.monotonic()
        tick = t0
        dt = period
        while True:
            self.poll_poses()
            now = time.monotonic()
            est = [p for p in self.poses if p is not None]
            silent = np.array([now - p.received > st.pose_timeout for p in est])
            self._note_silence(silent, rec.iterations + 1)
            positions = np.array([[p.x, p.y] for p in est])
            headings = np.array([p.heading for p in est])
            # Plan with each disc grown by its pose error bound (and, for a silent robot,
            # by how far it may have gone since), so the true discs keep clear.
            radii = (
                base_radii
                + np.array([p.error for p in est])
                + np.where(silent, act.max_speed * np.array([now - p.received for p in est]), 0.0)
            )
            lambdas = np.where(silent, 1.0, [p.uncertainty for p in est])
            robots = Robots(positions, radii, lambdas)
            plan = sc.replace(robots=robots, controller=dataclasses.replace(sc.controller, dt=dt))
            part = self.engine.partition(robots, sc.cells)
            targets, _ = core.choose_targets(
                plan, part, positions, positions if previous is None else previous
            )
            # metrics with the real radii, at the measured poses
            sample = rec.record(
                Robots(positions, base_radii, lambdas), headings, targets, part, clipped
            )
            self.times.append(now - t0)
            if self.observe is not None:
                self.observe(rec, part, now - t0)
            stop = update_stop(stop, stop_rule, sample, hold=bool(silent.any()))
            publish_view(
                self.cells_out,
                self.poses_out,
                self.record,
                part,
                targets,
                self.poses,
                sample,
                rec,
                st.namespaces,
            )
            timed_out = st.max_time is not None and now - t0 >= st.max_time
            intruded = self.check_intrusion() is not None
            if stop.done or timed_out or intruded or should_stop():
                self.reason = (
                    "intrusion"
                    if intruded
                    else "converged"
                    if stop.converged
                    else "stalled"
                    if stop.stalled
                    else "iteration limit"
                    if stop.done
                    else "max-time"
                    if timed_out
                    else "interrupted"
                )
                break
            velocities = np.column_stack(
                [
                    [p.speed * math.cos(p.heading) for p in est],
                    [p.speed * math.sin(p.heading) for p in est],
                ]
            )
            motion = MotionState(positions, velocities, headings)
            # The hold rule of robust cells (docs/method.md): the radii carry the error
            # bounds, so an estimate outside its own cell or too near a wall holds. Not
            # for odometry: its bound only grows, so holding could never release a robot
            # (docs/robots.md, "The hold rule").
            held = (
                core.outside_cells(plan, positions, part, radii) & ~silent
                if st.pose == "amcl"
                else np.zeros(len(est), dtype=bool)
            )
            self._note_held(held, rec.iterations)
            new, cut = core.advance(plan, motion, targets, part, radii, hold=held)
            steps = new.positions - positions
            # Truncated commands: at rest within the dead band, one quantum at least
            # outside it; the checks below vet the lengthened steps as any other.
            distances = np.hypot(*(targets - positions).T)
            resting = (distances <= band) & (band > 0)
            steps = round_up_steps(np.where(resting[:, None], 0.0, steps), distances, act, band, dt)
            # A command lasts until the next one comes, which may be late: the step must
            # stay safe if driven for the whole horizon, not just one period.
            grow = self.horizon(dt) / dt
            longer, late = core.safe_steps(
                sc.environment,
                positions,
                steps * grow,
                radii,
                core.wall_margin(sc),
                part.polygons,
                part.ranges,
            )
            steps = np.where(late[:, None], longer / grow, steps)
            # The world's actuator guard as the last line: speed, non-finite values, and
            # no two robots touching if both drive straight for the whole horizon.
            vel, why = guard_velocities(
                steps / dt,
                positions,
                radii,
                ActuatorLimits(act.max_speed, dt * grow),
                holding=silent | held,
            )
            guarded = np.hypot(*(vel * dt - steps).T) > 1e-12
            steps = np.where(guarded[:, None], vel * dt, steps)
            for reason, count in why.items():
                self.guard[reason] = self.guard.get(reason, 0) + count
            clipped = int((cut | late | guarded).sum())
            for i in range(len(est)):
                if silent[i] or resting[i]:
                    self.send(i, 0.0, 0.0)
                    continue
                self.send(
                    i,
                    *unicycle_command(
                        steps[i], headings[i], new.headings[i], dt, turn_in_place, act
                    ),
                )
            previous = positions
            # Plan the next step over the period the robots will really drive it.
            tick = max(tick + period, time.monotonic())
            time.sleep(max(0.0, tick - time.monotonic()))
            dt = max(period, time.monotonic() - now)
            self._gaps.append(dt)
        rec.keep_last()
        if self.intrusion is not None:
            self.events.append(f"k={rec.iterations}: {self.intrusion.line()}")
            stop = dataclasses.replace(stop, converged=False)
        # Honest outcomes: never "converged" while the run's own gap says contact.
        stop, contact = honest_stop(stop, rec.rows["pair_gaps"])
        if contact and self.reason == "converged":
            self.reason = "contact"
            self.events.append(f"k={rec.iterations}: contact: min_pair_gap below zero")
        return rec.result(stop, iterations=rec.iterations, seconds=time.monotonic() - t0)

    def horizon(self, dt: float) -> float:
        """How long a command may have to last: at least ``settings.latency``, and 1.5
        times the longest of the last 20 periods, at most ``pose_timeout`` (>= ``dt``);
        plus ``BRAKING``, for the robot's speed to follow (the Burger cannot change it at
        once, and keeps going while it brakes)."""
        recent = max(self._gaps[-20:], default=dt)
        wait = max(dt, min(max(self.settings.latency, 1.5 * recent), self.settings.pose_timeout))
        return wait + BRAKING

    def _note_silence(self, silent: np.ndarray, k: int) -> None:
        for i in np.flatnonzero(silent != self._silent):
            what = "silent: sent zero, avoided as a grown obstacle" if silent[i] else "heard again"
            self.events.append(f"k={k}: {self.settings.namespaces[i]} {what}")
        self._silent = silent.copy()

    def _note_held(self, held: np.ndarray, k: int) -> None:
        self.held += held
        for i in np.flatnonzero(held & ~self._held):
            self.events.append(
                f"k={k}: {self.settings.namespaces[i]} held: its estimate, "
                "grown by its error bound, is outside its cell or near a wall"
            )
        self._held = held.copy()


__all__ = [
    "Bridge",
    "BridgeError",
    "IntrusionError",
    "BridgeSettings",
    "unicycle_command",
]
