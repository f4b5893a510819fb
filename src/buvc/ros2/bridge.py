"""The control terminal of ``buvc ros``: the paper's Sec. 7 loop over ROS 2 topics.

Every period (``--rate``) the bridge

1. takes the robots' poses: ``/<ns>/odom`` (placed in the map frame at the robot's
   scenario start, :mod:`~buvc.ros2.frames`) or ``/<ns>/amcl_pose`` (map frame; λ_i
   from its covariance); a non-finite pose is rejected and counted;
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
   unicycle command within the Burger's limits (:func:`unicycle_command`) and
   publishes it on ``/<ns>/cmd_vel``;
4. publishes the cells (``/buvc/cells``, MarkerArray) and poses (``/buvc/poses``).

Each robot is planned with its radius grown by a bound on its pose error: 0.01 m plus
``odom_drift`` (5 %) of the distance it has driven for odometry, 0.01 m plus three
standard deviations of the covariance for AMCL. Keeping the grown disc of the estimate
clear keeps the true disc clear while the real error stays within the bound; the
metrics are recorded with the real radii at the measured poses.

A robot whose pose has not come for ``pose_timeout`` seconds is sent zero and stays in
the partition at its last pose with its radius grown by ``MAX_SPEED`` times its silence,
so its neighbours' buffered cells keep clear of everywhere it can be: a grown obstacle.
Convergence is not declared while a robot is silent. On convergence, the iteration
limit, ``max_time``, Ctrl-C or any error every robot is sent zero velocity before the
bridge returns (:meth:`Bridge.stop_all`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from buvc.config.scenario import Scenario
from buvc.core import iteration as core
from buvc.motion.controllers import MotionState
from buvc.world.robots import Robots

from ..errors import BuvcError
from ..runtime.guard import ActuatorLimits, guard_velocities
from . import msgs
from .frames import POSE_ERROR, SIGMA_FULL, PoseEstimate, read_pose, wrap
from .node import RosNode
from .recording import McapRecorder, map_msg, metrics_msg, write_map, write_tf
from .topics import AMCL_POSE, BUVC_MAP, CELLS, CMD_VEL, CMD_VEL_STAMPED, ODOM, POSES, RELAY_CMD_VEL
from .turtlebot import MAX_SPEED, clip_command
from .watchdog import wait_for_watchdogs

#: Odometry error bound: ``POSE_ERROR`` plus this fraction of the distance driven.
ODOM_DRIFT = 0.05
#: The least time a command is assumed to last before the next one arrives (s).
LATENCY = 0.5
#: Time added to the horizon for the robot's speed to follow a command: a speed change
#: of up to MAX_SPEED at the Burger's (modelled) 1 m/s² takes 0.22 s (s).
BRAKING = 0.25


class BridgeError(BuvcError):
    """The bridge cannot run (robots not heard at start-up, bad settings)."""


@dataclass(frozen=True)
class BridgeSettings:
    """How ``buvc ros`` talks to the robots (see the command's help)."""

    namespaces: tuple[str, ...]
    pose: str = "odom"
    stamped: bool = False
    rate: float = 10.0
    max_time: float | None = None
    pose_timeout: float = 1.0
    startup_timeout: float = 30.0
    sigma_full: float = SIGMA_FULL
    odom_drift: float = ODOM_DRIFT
    pose_error: float = POSE_ERROR
    latency: float = LATENCY
    #: commands to each robot's watchdog (RELAY_CMD_VEL, stamped), not to its cmd_vel
    watchdog: bool = False

    def __post_init__(self) -> None:
        if self.pose not in ("odom", "amcl"):
            raise BridgeError(f"--pose must be odom or amcl, got {self.pose!r}")
        if len(set(self.namespaces)) != len(self.namespaces):
            raise BridgeError(f"--robots: namespaces repeat: {','.join(self.namespaces)}")
        if not (math.isfinite(self.rate) and self.rate > 0):
            raise BridgeError(f"--rate must be a finite number > 0, got {self.rate}")


def unicycle_command(
    step: Sequence[float], heading: float, new_heading: float, dt: float, turn_in_place: bool
) -> tuple[float, float]:
    """The ``(v, w)`` that drives ``step`` in ``dt`` seconds, within the Burger's limits.

    With a ``unicycle`` controller (``turn_in_place=False``) the core's step already runs
    along the mean of ``heading`` and ``new_heading``: ``v`` is its length over ``dt`` and
    ``w`` the heading change over ``dt``. For point-mass controllers the robot turns
    toward the step and drives only the part of it along its heading.

    >>> v, w = unicycle_command((0.011, 0.0), 0.0, 0.0, 0.1, False)
    >>> round(v, 6), w
    (0.11, 0.0)
    >>> unicycle_command((0.0, 0.05), 0.0, 0.0, 0.1, True)[1]  # a quarter turn: the rate limit
    2.84
    """
    sx, sy = float(step[0]), float(step[1])
    length = math.hypot(sx, sy)
    if not turn_in_place:
        mid = heading + wrap(new_heading - heading) / 2
        v = (sx * math.cos(mid) + sy * math.sin(mid)) / dt
        return clip_command(max(v, 0.0), wrap(new_heading - heading) / dt)
    if length < 1e-12:
        return (0.0, 0.0)
    err = wrap(math.atan2(sy, sx) - heading)
    return clip_command(length / dt * max(math.cos(err), 0.0), err / dt)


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
        self.engine = make_engine(scenario, "grid") if engine is None else engine
        self.record = recorder
        self.observe = observe
        self.starts = [
            (float(p[0]), float(p[1]), float(h))
            for p, h in zip(
                scenario.robots.positions, scenario.robots.start_headings(), strict=True
            )
        ]
        source = ODOM if settings.pose == "odom" else AMCL_POSE
        cmd = CMD_VEL_STAMPED if settings.stamped else CMD_VEL
        cmd = RELAY_CMD_VEL if settings.watchdog else cmd
        self.pose_in = [node.reader(source, ns) for ns in settings.namespaces]
        self.cmd_out = [node.writer(cmd, ns) for ns in settings.namespaces]
        self.cells_out = node.writer(CELLS)
        self.poses_out = node.writer(POSES)
        self.map_out = node.writer(BUVC_MAP)
        self.node = node
        self.poses: list[PoseEstimate | None] = [None] * n
        self.driven = np.zeros(n)  # odometry path length per robot (m)
        self.rejected = 0
        self.last_commands: list[tuple[float, float]] = [(0.0, 0.0)] * n
        self.times: list[float] = []
        self.events: list[str] = []
        self.reason = "not started"
        self.guard: dict[str, int] = {}  # actuator-guard changes by reason
        self._gaps: list[float] = []
        self._silent = np.zeros(n, dtype=bool)
        self._held = np.zeros(n, dtype=bool)
        self.held = np.zeros(n, dtype=int)  # iterations each robot was held

    # -- pose input ----------------------------------------------------------------

    def poll_poses(self) -> None:
        """Take every pose that came; keep each robot's newest valid one."""
        now = time.monotonic()
        lam = self.scenario.robots.uncertainties
        for i, sub in enumerate(self.pose_in):
            for sample in sub.take():
                est = read_pose(
                    sample,
                    self.settings.pose,
                    self.starts[i],
                    float(lam[i]),
                    now,
                    self.settings.sigma_full,
                )
                if est is None:
                    self.rejected += 1
                    continue
                last = self.poses[i]
                if self.settings.pose == "odom":
                    if last is not None:
                        self.driven[i] += math.hypot(est.x - last.x, est.y - last.y)
                    est = dataclasses.replace(
                        est,
                        error=self.settings.pose_error
                        + self.settings.odom_drift * float(self.driven[i]),
                    )
                self.poses[i] = est
                if self.record is not None:
                    topic = f"/{self.settings.namespaces[i]}/{sub.topic.name}"
                    self.record.write(topic, sub.topic.typename, sample, time.time())

    def wait_for_robots(self, should_stop: Callable[[], bool]) -> None:
        """Block until every robot's pose has come once (``startup_timeout``)."""
        deadline = time.monotonic() + self.settings.startup_timeout
        while any(p is None for p in self.poses):
            if should_stop():
                raise KeyboardInterrupt
            if time.monotonic() >= deadline:
                missing = [
                    ns
                    for ns, p in zip(self.settings.namespaces, self.poses, strict=True)
                    if p is None
                ]
                raise BridgeError(
                    f"no pose from {', '.join(missing)} within "
                    f"{self.settings.startup_timeout:g} s (topic "
                    f"{self.pose_in[0].topic.name}, domain {self.node.domain_id})"
                )
            self.node.wait(0.05)
            self.poll_poses()

    # -- command output ------------------------------------------------------------

    def send(self, i: int, v: float, w: float) -> None:
        """Publish ``(v, w)`` to robot ``i`` (clipped to the Burger's limits)."""
        v, w = clip_command(v, w)
        t = time.time()
        stamped = self.settings.stamped or self.settings.watchdog
        msg = msgs.twist_stamped(t, v, w) if stamped else msgs.twist(v, w)
        self.cmd_out[i].write(msg)
        self.last_commands[i] = (v, w)
        if self.record is not None:
            topic = f"/{self.settings.namespaces[i]}/{self.cmd_out[i].topic.name}"
            self.record.write(topic, self.cmd_out[i].topic.typename, msg, t)

    def stop_all(self, ack_timeout: float = 1.0) -> None:
        """Send every robot zero velocity and wait for the acknowledgements."""
        for i in range(len(self.cmd_out)):
            try:
                self.send(i, 0.0, 0.0)
            except Exception:  # noqa: BLE001 - keep stopping the others
                pass
        for pub in self.cmd_out:
            pub.flush(ack_timeout)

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
            wait_for_watchdogs(self.cmd_out, st.namespaces, should_stop=should_stop)
        self.wait_for_robots(should_stop)
        grid = map_msg(sc, time.time())
        self.map_out.write(grid)  # latched: RViz gets it whenever it joins
        if self.record is not None:
            write_map(
                self.record, sc, grid.header.stamp.sec + grid.header.stamp.nanosec * 1e-9, grid
            )
        rec = core.Recorder(sc, self.engine)
        stop = core.StopState()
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
                + np.where(silent, MAX_SPEED * np.array([now - p.received for p in est]), 0.0)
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
            stop = core.update_stop(stop, sc.stop, sample, hold=bool(silent.any()))
            self._publish_view(part, targets, sample, rec)
            timed_out = st.max_time is not None and now - t0 >= st.max_time
            if stop.done or timed_out or should_stop():
                self.reason = (
                    "converged"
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
                ActuatorLimits(MAX_SPEED, dt * grow),
                holding=silent | held,
            )
            guarded = np.hypot(*(vel * dt - steps).T) > 1e-12
            steps = np.where(guarded[:, None], vel * dt, steps)
            for reason, count in why.items():
                self.guard[reason] = self.guard.get(reason, 0) + count
            clipped = int((cut | late | guarded).sum())
            for i in range(len(est)):
                if silent[i]:
                    self.send(i, 0.0, 0.0)
                    continue
                self.send(
                    i, *unicycle_command(steps[i], headings[i], new.headings[i], dt, turn_in_place)
                )
            previous = positions
            # Plan the next step over the period the robots will really drive it.
            tick = max(tick + period, time.monotonic())
            time.sleep(max(0.0, tick - time.monotonic()))
            dt = max(period, time.monotonic() - now)
            self._gaps.append(dt)
        rec.keep_last()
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

    def _publish_view(self, part, targets: np.ndarray, sample, rec) -> None:
        t = time.time()
        cells = msgs.cell_markers(t, list(part.polygons) or [None] * len(targets), targets)
        poses = msgs.pose_array(t, [(p.x, p.y, p.heading) for p in self.poses if p])
        self.cells_out.write(cells)
        self.poses_out.write(poses)
        if self.record is not None:
            self.record.write("/buvc/cells", CELLS.typename, cells, t)
            self.record.write("/buvc/poses", POSES.typename, poses, t)
            ns_poses = zip(self.settings.namespaces, self.poses, strict=True)
            frames = {f"{n}/base_footprint": (p.x, p.y, p.heading) for n, p in ns_poses if p}
            write_tf(self.record, t, frames)
            self.record.write(
                "/buvc/metrics",
                "buvc_msgs/msg/Metrics",
                metrics_msg(
                    t,
                    sample.iteration,
                    cost=sample.cost,
                    mean_position_error=float(np.mean(sample.errors)),
                    min_pair_gap=rec.rows["pair_gaps"][-1],
                    min_obstacle_clearance=rec.rows["clearances"][-1],
                    coverage_cost=rec.rows["coverage_costs"][-1],
                    clipped=rec.rows["clipped"][-1],
                ),
                t,
            )


__all__ = [
    "Bridge",
    "BridgeError",
    "BridgeSettings",
    "unicycle_command",
]
