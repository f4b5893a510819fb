"""A :class:`~buvc.comms.transport.Transport` over Eclipse Cyclone DDS.

Each :class:`DdsTransport` is one DDS participant with a reader and a writer per topic.
Messages travel as the ROS 2-compatible IDL structs of :mod:`buvc.comms.messages` on
topics ``rt/<namespace>/<topic>`` (ROS 2 topic ``/<namespace>/<topic>``), so ROS 2 tools
on the same domain see them (``docs/dds.md``). The quality of service of each topic is
:mod:`buvc.comms.dds_qos`; the configurations and domain ids, :mod:`buvc.comms.dds_config`
(both re-exported here).

Run ``python -m buvc.cli._dds echo --domain 42`` for a process that sends back every
message it receives (the tests and ``benchmarks/dds_latency.py`` use it).
"""

from __future__ import annotations

import os
import time
import warnings
from collections.abc import Iterable, Mapping
from types import MappingProxyType
from typing import Any

from cyclonedds.core import (
    DDSException,
    InstanceState,
    ReadCondition,
    SampleState,
    ViewState,
    WaitSet,
)
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.qos import Policy, Qos
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from ._cyclone import matched_count, take_raw
from .dds_config import (
    CONFIGS,
    MAX_DOMAIN_ID,
    check_domain_id,
    config_xml,
    open_domain,
    pid_domain_id,
    secure_config_xml,
)
from .dds_qos import DEFAULT_QOS, TopicQos, team_qos
from .echo import echo
from .messages import (
    Message,
    MessageError,
    RobotState,
    check_topics,
    dds_topic_name,
    decode,
    idl_types,
    topic_of,
)
from .tiled import TileEndpoints
from .tiles import Tiling, robot_pose_topic
from .transport import EndpointBase, TransportError
from .writers import WriterTrust, cdr_id

__all__ = [
    "CONFIGS",
    "DEFAULT_QOS",
    "MAX_DOMAIN_ID",
    "DdsTransport",
    "WORLD_LEASE",
    "TopicQos",
    "check_domain_id",
    "config_xml",
    "echo",
    "open_domain",
    "pid_domain_id",
    "secure_config_xml",
    "team_qos",
]

_TAKE_BATCH = 256

#: The lease (seconds) of a world's participant: an agent notices a killed world this
#: long after its last sign of life at most (``docs/runtime.md``, "The world is gone").
WORLD_LEASE = 3.0


class DdsTransport(EndpointBase):
    """A :class:`~buvc.comms.transport.Transport` that is one Cyclone DDS participant.

    Parameters
    ----------
    domain_id
        DDS domain (ROS 2's ``ROS_DOMAIN_ID``), 0..231. Processes only talk within a domain.
    config
        ``"local"`` (default: loopback only, unicast discovery), ``"robots"``, a path to a
        Cyclone XML file, an XML string, or ``None`` (Cyclone defaults / ``CYCLONEDDS_URI``).
        See :func:`config_xml`. If this process already has ``domain_id`` open (another
        transport), the transport joins it and the first configuration stays in force.
    topics
        The topics it publishes and receives (default: all of :data:`~.messages.TOPICS`).
    namespace
        ROS namespace of the topics: DDS topic ``rt/<namespace>/<topic>``.
    qos
        Per-topic overrides of :data:`DEFAULT_QOS` (scaled by :func:`team_qos` for the
        ``roster``'s size).
    name
        Participant name shown by DDS tools (default ``buvc-<pid>``).
    secure
        A keystore (``buvc keys``): DDS Security with the enclave of ``robot_id`` (or
        the world's), on per-robot topics (:mod:`buvc.comms.security`).
    robot_id, roster
        This participant's robot (an agent), and the ids of the run's robots.
    session
        The run's token, carried by the control and pose writers' USER_DATA; controls
        and poses are taken only from writers that carry it (``None``: from anyone).
    role
        ``"world"``, ``"agent"`` (with ``robot_id``) or ``None``: which endpoints exist
        (see :meth:`_endpoints`; ``None``: a reader and a writer on every topic).
    lease
        The participant's lease in seconds: how soon its peers drop it if it dies
        without saying goodbye (killed, frozen; a closed participant is dropped at
        once). Default: the configuration's ``Discovery/LeaseDuration`` (10 s), but
        :data:`WORLD_LEASE` for a ``world``, whose agents exit when it is gone. Cyclone's
        own threads renew it, so a busy Python process does not lose it.
    tiling
        Spatial tiles (:func:`buvc.comms.tiles.tiling_for`; not with ``secure``): an
        ``agent`` writes its state on its tile's topic and reads only the tiles within
        reach, and poses travel on one topic per robot (:mod:`buvc.comms.tiled`;
        ``docs/runtime.md``, "An agent hears only its neighbours"). The world and its
        agents must agree on it.

    Examples
    --------
    >>> from buvc.comms.messages import RobotState
    >>> domain = pid_domain_id()
    >>> with DdsTransport(domain) as a, DdsTransport(domain) as b:  # doctest: +SKIP
    ...     a.wait_for_peers()
    ...     a.publish(RobotState(0, (1.0, 2.0)))
    ...     b.wait(1.0)
    ...     b.poll()
    True
    True
    [RobotState(id=0, position=(1.0, 2.0), ...)]
    """

    def __init__(
        self,
        domain_id: int = 0,
        config: str | os.PathLike[str] | None = "local",
        topics: Iterable[str] | str | None = None,
        *,
        namespace: str = "buvc",
        qos: Mapping[str, TopicQos] | None = None,
        name: str | None = None,
        secure: str | os.PathLike[str] | None = None,
        robot_id: int | None = None,
        roster: Iterable[int] = (),
        session: bytes | None = None,
        role: str | None = None,
        lease: float | None = None,
        tiling: Tiling | None = None,
    ) -> None:
        self._domain_id = check_domain_id(domain_id)
        self._topics = check_topics(topics)
        if lease is not None and not 0 < lease < float("inf"):
            raise ValueError(f"lease must be a finite number of seconds > 0, got {lease!r}")
        overrides = dict(qos or {})
        check_topics(overrides)
        ids = sorted({int(i) for i in roster} | ({robot_id} if robot_id is not None else set()))
        # A large team's burst of samples per step must fit in the readers' histories.
        base = team_qos(len(ids)) if ids else DEFAULT_QOS
        self._qos = {t: overrides.get(t, base[t]) for t in self._topics}
        self._closed = False
        self._rejections: dict[str, int] = {}
        self._session = session
        self._secure = secure is not None
        self._trust = WriterTrust(None if self._secure else session)
        if role is None and self._secure:
            role = "world" if robot_id is None else "agent"
        if role not in (None, "world", "agent") or (role == "agent" and robot_id is None):
            raise ValueError(
                f"role must be None, 'world' or 'agent' (with a robot_id), got {role!r}"
            )
        self._role = role
        # Tiles: plain DDS only (secure runs keep their per-robot topics, read in full).
        self._tiling = tiling if role in ("world", "agent") and not self._secure else None
        self._tiles: TileEndpoints | None = None
        # An agent skips the other robots' poses on the shared topic before decoding.
        self._pose_for = robot_id if role == "agent" and not self._secure else None
        xml = config_xml(config)
        if secure is not None:
            from .security import WORLD, robot_enclave

            enclave = WORLD if robot_id is None else robot_enclave(robot_id)
            xml = secure_config_xml(xml, secure, enclave, self._domain_id)
        # Entity handles; close() drops them (None) so that DDS deletes the entities.
        self._domain: Any = self._open_domain(xml)
        user = [Policy.Userdata(session)] if session else []
        lease = WORLD_LEASE if lease is None and role == "world" else lease
        # A participant's Liveliness QoS is its lease (SPDP is sent about twice per lease).
        alive = [Policy.Liveliness.Automatic(duration(seconds=lease))] if lease else []
        self._participant: Any = DomainParticipant(
            self._domain_id, qos=Qos(Policy.EntityName(name or f"buvc-{os.getpid()}"), *alive)
        )
        if self._domain is None:
            # Joined a domain opened earlier in this process. Keep its Python handle alive
            # so that it is deleted only once every transport using it has let go.
            self._domain = self._participant.get_parent()
            if self._domain is None and config is not None:
                warnings.warn(
                    f"DDS domain {self._domain_id} was already open in this process "
                    "(not by buvc); its configuration applies, not the one given",
                    RuntimeWarning,
                    stacklevel=2,
                )
        types = idl_types()
        # Endpoints by (topic, robot id): the id is None on the shared topics; a secure
        # transport has one topic per robot (see buvc.comms.security).
        self._dds_topics: dict[tuple[str, int | None], Topic] = {}
        self._writers: dict[tuple[str, int | None], DataWriter] = {}
        self._readers: dict[tuple[str, int | None], DataReader] = {}
        self._waitset: Any = WaitSet(self._participant)
        self._conditions = []
        mask = SampleState.Any | ViewState.Any | InstanceState.Any
        for topic, rid, write, read in self._endpoints(robot_id, ids):
            if self._secure:
                from .security import secure_topic_name

                topic_name = secure_topic_name(topic, rid, namespace)
            elif rid is not None:  # tiled: one pose topic per robot
                topic_name = robot_pose_topic(rid, namespace)
            else:
                topic_name = dds_topic_name(topic, namespace)
            dds_topic: Topic = Topic(self._participant, topic_name, types[topic])
            self._dds_topics[(topic, rid)] = dds_topic
            topic_qos = self._qos[topic].qos()
            if write:
                # The session travels on the world's control and pose writers alike.
                wqos = (
                    self._qos[topic].qos(extra=user) if topic in ("control", "pose") else topic_qos
                )
                self._writers[(topic, rid)] = DataWriter(self._participant, dds_topic, qos=wqos)
            if read:
                reader = DataReader(self._participant, dds_topic, qos=topic_qos)
                self._readers[(topic, rid)] = reader
                condition = ReadCondition(reader, mask)
                self._waitset.attach(condition)
                self._conditions.append(condition)
        if self._tiling is not None and role == "agent" and "state" in self._topics:
            self._tiles = TileEndpoints(
                self._participant,
                self._waitset,
                types["state"],
                self._qos["state"].qos(),
                self._tiling,
                namespace,
            )

    def _endpoints(self, robot_id: int | None, ids: list[int]):
        """``(topic, robot id or None, write?, read?)`` of each topic endpoint to create.

        Without a role: a reader and a writer per topic. A ``world`` publishes poses and
        controls and reads commands and states; an ``agent`` publishes its state and
        commands and reads poses, states and controls (so a team's samples are not sent
        to processes that would only drop them). Secure: the same, on the per-robot
        topics that the permissions of ``buvc.comms.security`` grant (robot ``i``: its
        own state and commands out, its own pose and the others' states in).
        """
        world = self._role == "world"
        for topic in self._topics:
            if self._role is None:
                yield topic, None, True, True
            elif self._tiling is not None and topic in ("pose", "state"):
                if topic == "state" and not world:
                    continue  # the tiles' endpoints (TileEndpoints), made as the robot moves
                for i in ids if world else [robot_id]:
                    if topic == "pose":
                        yield topic, i, world, not world
            elif not self._secure:
                write = (topic in ("pose", "control")) if world else (topic in ("state", "cmd"))
                read = (topic in ("cmd", "state")) if world else (topic != "cmd")
                yield topic, None, write, read
            elif topic == "control":
                yield topic, None, robot_id is None, robot_id is not None
            elif robot_id is None:
                for i in ids:
                    yield topic, i, topic == "pose", topic != "pose"
            elif topic == "pose":
                yield topic, robot_id, False, True
            elif topic == "cmd":
                yield topic, robot_id, True, False
            else:
                for i in ids:
                    yield topic, i, i == robot_id, i != robot_id

    def _open_domain(self, xml: str | None) -> Any:
        return open_domain(self._domain_id, xml)

    def _describe(self) -> str:
        return f"domain={self._domain_id}"

    @property
    def domain_id(self) -> int:
        return self._domain_id

    @property
    def qos(self) -> Mapping[str, TopicQos]:
        """The QoS in force, per topic."""
        return MappingProxyType(self._qos)

    @property
    def rejected(self) -> int:
        """Samples received but discarded (see :attr:`rejections`)."""
        return sum(self._rejections.values())

    @property
    def rejections(self) -> dict[str, int]:
        """Discarded samples by reason: ``decode`` (not a valid message of its topic),
        ``wrong_sender`` (a control or pose from a writer without this run's session, or, secure,
        a message whose id is not its topic's robot)."""
        return dict(sorted(self._rejections.items()))

    @property
    def secure(self) -> bool:
        """Whether this participant uses DDS Security (per-robot topics)."""
        return self._secure

    @property
    def tiling(self) -> Tiling | None:
        """The spatial tiles in force (``None``: every state on one topic)."""
        return self._tiling

    @property
    def tile_counts(self) -> dict[str, int]:
        """An agent's tiles: ``far`` (states taken whose position was in no tile it read:
        none, since a tile topic carries only its robots), ``tiles_read`` (now) and
        ``tile_endpoints`` (made since the start). Empty without tiles."""
        t = self._tiles
        if t is None:
            return {}
        return {"far": t.far, "tiles_read": len(t.readers), "tile_endpoints": t.created}

    def place(self, position: tuple[float, float]) -> None:
        """Make the tile endpoints of a robot at ``position`` now (an agent at its start,
        so that they are matched while the world starts); nothing without tiles."""
        self._check_open()
        if self._tiles is not None:
            self._tiles.move(position)

    def _reject(self, reason: str) -> None:
        self._rejections[reason] = self._rejections.get(reason, 0) + 1

    def publish(self, msg: Message) -> None:
        """Write ``msg`` on its topic (it reaches the *matched* readers only).

        Raises
        ------
        TypeError
            If ``msg`` is not a runtime message.
        ValueError
            If its topic is not one of this transport's topics (secure: if this
            participant may not publish that robot's topic).
        TransportClosedError
            If the transport is closed.
        TransportError
            If Cyclone DDS fails the write.
        """
        self._check_open()
        topic = topic_of(msg)
        if self._tiles is not None and isinstance(msg, RobotState):
            try:
                self._tiles.writer_for(msg.position).write(msg.to_idl())
            except DDSException as e:
                raise TransportError(f"DDS write on {topic!r} failed: {e}") from e
            return
        per_robot = self._secure or (self._tiling is not None and topic == "pose")
        key = (topic, msg.id if per_robot and topic != "control" else None)
        if key not in self._writers:
            what = f"robot {key[1]}'s {topic!r}" if key[1] is not None else f"no topic {topic!r}"
            raise ValueError(f"transport may not publish {what} (topics {list(self._topics)})")
        try:
            self._writers[key].write(msg.to_idl())
        except DDSException as e:
            raise TransportError(f"DDS write on {topic!r} failed: {e}") from e

    def poll(self) -> list[Message]:
        """Take every sample received since the last call; never blocks.

        Messages are grouped by topic, in :data:`~.messages.TOPICS` order (``control``
        first), and within a topic in reception order. Samples that do not decode to a
        valid message, controls and poses from another session and (secure) messages on
        another robot's topic are dropped and counted in :attr:`rejections`.
        """
        return [msg for msg, _ in self.poll_sourced()]

    def poll_sourced(self) -> list[tuple[Message, str | None]]:
        """As :meth:`poll`, each message with its *source*: the GUID of the DDS writer
        that wrote it (32 hex digits, the first 24 its participant's), or ``None`` when
        the writer was no longer known when its sample was taken.

        The GUID is the middleware's, not the sample's: a participant cannot write
        under another's (on plain DDS it can still *claim* any robot id in the data;
        see ``docs/runtime.md``, "What plain DDS can promise").
        """
        self._check_open()
        out: list[tuple[Message, str | None]] = []
        tiles = self._tiles
        readers = list(self._readers.items())
        if tiles is not None:
            readers += [(("state", None), r) for r in tiles.ready()]
        for (topic, rid), reader in readers:
            if topic in ("control", "pose"):
                self._trust.learn(reader)
            while True:
                try:
                    batch = take_raw(reader, _TAKE_BATCH)
                except Exception:  # noqa: BLE001 - a middleware failure must not kill us
                    self._reject("take_failed")
                    break
                if isinstance(batch, int):
                    self._reject("take_failed")
                    break
                for data, info in batch:
                    if not info.valid_data:
                        continue  # an instance-state notice (a writer left), not data
                    if (
                        topic == "pose"
                        and self._pose_for is not None
                        and cdr_id(data) not in (self._pose_for, None)
                    ):
                        continue  # another robot's pose: not for us, not decoded
                    try:
                        msg = decode(topic, data)
                    except MessageError:
                        self._reject("decode")
                        continue
                    if (rid is not None and msg.id != rid) or (
                        topic in ("control", "pose") and not self._trust.trusted(reader, info)
                    ):
                        self._reject("wrong_sender")
                        continue
                    if tiles is not None and isinstance(msg, RobotState):
                        tiles.note(msg.position)
                    out.append((msg, self._trust.source(reader, info)))
                if len(batch) < _TAKE_BATCH:
                    break
        return out

    def wait(self, timeout: float) -> bool:
        """Block up to ``timeout`` seconds until something can be polled; ``True`` if so."""
        self._check_open()
        if not self._conditions:
            time.sleep(max(timeout, 0.0))
            return False
        try:
            return self._waitset.wait(duration(seconds=max(timeout, 0.0))) > 0
        except DDSException as e:
            raise TransportError(f"DDS wait failed: {e}") from e

    def matched(self, topic: str) -> tuple[int, int]:
        """``(remote readers matching our writer, remote writers matching our reader)``."""
        self._check_open()
        if topic not in self._topics:
            raise ValueError(f"transport has no topic {topic!r}")
        try:
            return (
                sum(matched_count(w) for (t, _), w in self._writers.items() if t == topic),
                sum(matched_count(r) for (t, _), r in self._readers.items() if t == topic),
            )
        except DDSException as e:
            raise TransportError(f"DDS matched status of {topic!r} unavailable: {e}") from e

    def _peered(self, topic: str, count: int) -> bool:
        """Whether each direction this transport has on ``topic`` has ``count`` peers (a
        secure participant may only write, or only read, a topic)."""
        out, into = self.matched(topic)
        writes = any(t == topic for t, _ in self._writers)
        reads = any(t == topic for t, _ in self._readers)
        return (not writes or out >= count) and (not reads or into >= count)

    def close(self, ack_timeout: float = 0.5) -> None:
        """Delete the participant (and the domain, if no other transport uses it).

        Reliable writers first wait up to ``ack_timeout`` seconds for their last samples to
        be acknowledged, so a final ``kill`` is not lost. Idempotent.
        """
        if self._closed:
            return
        self._closed = True
        for (topic, _), writer in self._writers.items():
            try:
                if self._qos[topic].reliable and matched_count(writer):
                    writer.wait_for_acks(duration(seconds=ack_timeout))
            except (DDSException, AttributeError):
                # cyclonedds 11.0.1's wait_for_acks raises AttributeError on a timeout
                # (it looks up DDS_RETCODE_TIMEOUT on the wrong class): not our failure.
                pass
        # Dropping the last references deletes the entities (children first).
        if self._tiles is not None:
            self._tiles.close()
            self._tiles = None
        self._waitset = None
        self._conditions = []
        self._readers = {}
        self._writers = {}
        self._dds_topics = {}
        self._participant = None
        self._domain = None
