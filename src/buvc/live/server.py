"""The live view: a Foxglove WebSocket server (``foxglove.websocket.v1``) fed per iteration.

:class:`LiveView` starts the ``foxglove-sdk`` server on its own
:class:`foxglove.Context`, advertises the channels of :mod:`buvc.live.scene` and, for
each iteration a driver hands it (:meth:`LiveView.observe` with the driver's
:class:`~buvc.core.iteration.Recorder` and partition, or :meth:`LiveView.publish` with a
:class:`~buvc.live.frame.Frame`), publishes them. Nothing is built while no client
subscribes: :meth:`observe` then only keeps the trails (one array append), so a run
with nobody watching is not slowed. ``realtime`` paces iterations at the controller's
``dt`` of wall time.

Wiring a driver in (``buvc swarm``'s world, ``buvc ros``'s bridge) is one line after
its ``recorder.record(...)``: ``view.observe(recorder, partition)``.

Examples
--------
>>> import buvc
>>> with LiveView(buvc.load("paper-2"), port=0) as view:
...     view.port > 0, sorted(view.topics)[:2]
(True, ['/buvc/metrics', '/buvc/robots'])
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Sequence

import numpy as np

from buvc.closing import Closing
from buvc.errors import BuvcError
from buvc.live import scene
from buvc.live.frame import Frame, frame_of

TRAIL = 400  # iterations of trail kept per robot
WORLD_EVERY = 2.0  # s between re-sends of the static world (late subscribers get it soon)


class LiveView(Closing):
    """A running Foxglove server showing one run.

    Parameters
    ----------
    scenario
        The run's scenario (world, radii, ``dt``).
    host, port
        Where to listen (``port=0``: any free port, see :attr:`port`).
    realtime
        Pace :meth:`observe` at one iteration per ``controller.dt`` of wall time.
    name
        The server's name (shown by Foxglove).
    frames
        Each robot's frame name in ``/tf`` (default ``robot_<i>/base_footprint``, as a
        ``--record`` file of ``buvc run`` names them; ``buvc ros``: ``<ns>/base_footprint``).
    """

    def __init__(
        self,
        scenario,
        host: str = "127.0.0.1",
        port: int = 8765,
        realtime: bool = False,
        name: str | None = None,
        frames: Sequence[str] | None = None,
    ) -> None:
        import foxglove
        from foxglove import channels as ch
        from foxglove.websocket import ServerListener

        self.scenario = scenario
        self.realtime = bool(realtime)
        self.frames = None if frames is None else tuple(frames)
        self.context = foxglove.Context()
        self._resend = True
        self._world_sent = -np.inf
        self._trails: list[deque] = []
        self._t0: float | None = None
        ctx = self.context
        t = scene.TOPICS
        self._world = ch.SceneUpdateChannel(t["world"], context=ctx)
        self._scene = ch.SceneUpdateChannel(t["scene"], context=ctx)
        self._robots = ch.PosesInFrameChannel(t["robots"], context=ctx)
        self._targets = ch.PosesInFrameChannel(t["targets"], context=ctx)
        self._tf = ch.FrameTransformsChannel(t["tf"], context=ctx)
        self._metrics = foxglove.Channel(
            t["metrics"], schema=scene.METRICS_SCHEMA, message_encoding="json", context=ctx
        )
        self._all = (self._world, self._scene, self._robots, self._targets, self._tf)
        view = self

        class Listener(ServerListener):
            def on_subscribe(self, client, channel) -> None:
                view._resend = True  # a new subscriber gets the world at the next frame

        self.server: foxglove.WebSocketServer | None = None
        try:
            self.server = foxglove.start_server(
                name=name or f"buvc {scenario.name}",
                host=host,
                port=port,
                context=ctx,
                server_listener=Listener(),
            )
        except Exception as e:  # the SDK raises its own error types (port in use, ...)
            raise BuvcError(f"cannot serve Foxglove on {host}:{port}: {e}") from None
        self.topics = tuple(t.values())

    @property
    def port(self) -> int:
        """The port listened on (0 once closed)."""
        return 0 if self.server is None else int(self.server.port)

    @property
    def watched(self) -> bool:
        """Whether any client subscribes to any channel."""
        return self._metrics.has_sinks() or any(c.has_sinks() for c in self._all)

    def _pace(self, t: float) -> None:
        if self._t0 is None:
            self._t0 = time.monotonic() - t
        wait = self._t0 + t - time.monotonic()
        if wait > 0:
            time.sleep(wait)

    def _trail(self, positions: np.ndarray) -> None:
        n = len(positions)
        while len(self._trails) < n:
            self._trails.append(deque(maxlen=TRAIL))
        for i in range(n):
            if not np.isnan(positions[i, 0]):
                self._trails[i].append(positions[i].copy())

    def observe(self, recorder, partition=None, time_s: float | None = None) -> None:
        """The iteration ``recorder`` recorded last (with its ``partition``; ``None``:
        the one the recorder kept, :func:`~buvc.live.frame.frame_of`): keep the trails,
        pace (``realtime``), and publish if anybody watches. ``time_s``: the run's time
        of it (default ``k dt``)."""
        k = recorder.iterations
        t = k * float(self.scenario.controller.dt) if time_s is None else float(time_s)
        self._trail(np.asarray(recorder.rows["positions"][-1], float))
        if self.realtime:
            self._pace(t)
        if self.watched:
            self._send(frame_of(recorder, partition, t))

    def publish(self, frame: Frame) -> None:
        """Show ``frame`` (keeps its trail; paces when ``realtime``)."""
        self._trail(frame.positions)
        if self.realtime:
            self._pace(frame.time)
        if self.watched:
            self._send(frame)

    def _send(self, frame: Frame) -> None:
        now = time.time()
        ns = int(now * 1e9)
        if self._resend or now - self._world_sent >= WORLD_EVERY:
            self._resend = False
            self._world_sent = now
            self._world.log(scene.world_update(self.scenario, now), log_time=ns)
        trails = [np.array(tr) if tr else None for tr in self._trails]
        self._tf.log(scene.transforms(frame, now, self.frames), log_time=ns)
        self._scene.log(scene.robots_update(frame, trails, now), log_time=ns)
        self._robots.log(scene.poses(frame, now), log_time=ns)
        self._targets.log(scene.target_poses(frame, now), log_time=ns)
        self._metrics.log(scene.metrics_json(frame), log_time=ns)

    def close(self) -> None:
        """Stop the server (clients are disconnected)."""
        if self.server is not None:
            self.server.stop()
            self.server = None
