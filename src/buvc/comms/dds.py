"""A :class:`~buvc.comms.transport.Transport` over Eclipse Cyclone DDS.

Each :class:`DdsTransport` is one DDS participant with a reader and a writer per topic.
Messages travel as the ROS 2-compatible IDL structs of :mod:`buvc.comms.messages` on
topics ``rt/<namespace>/<topic>`` (ROS 2 topic ``/<namespace>/<topic>``), so ROS 2 tools
on the same domain see them (``docs/dds.md``).

Quality of service (:data:`DEFAULT_QOS`, overridable per topic):

- ``state``, ``pose``, ``cmd``: **best effort**. They are periodic samples superseded by
  the next step's; a retransmitted old state only arrives late and, on Wi-Fi, delays the
  fresh ones behind it. A lost sample costs one step of staleness, which the runtime
  tolerates (hold the last command; neighbours' uncertainty buffers).
- ``control``: **reliable** (``start``/``stop``/``kill`` are rare and must arrive);
  volatile, so a late joiner is never replayed an old ``kill``.
- All: ``KeepLast(depth)``. The topics are keyless (as in ROS 2), so one reader's history
  is shared by *all* writers of a topic: ``depth`` bounds the samples kept between two
  ``poll()`` calls for the whole team, not per robot.

Configuration is applied with :class:`cyclonedds.domain.Domain` (``config=`` below), never
through the ``CYCLONEDDS_URI`` environment variable, so it affects only this process's
domain and is not inherited by child processes.

Run ``python -m buvc.cli._dds echo --domain 42`` for a process that sends back every
message it receives (the tests and ``benchmarks/dds_latency.py`` use it).
"""

from __future__ import annotations

import os
import time
import warnings
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from importlib.resources import files
from pathlib import Path
from types import MappingProxyType, TracebackType
from typing import Any, Self

from cyclonedds.core import (
    DDSException,
    InstanceState,
    ReadCondition,
    SampleState,
    ViewState,
    WaitSet,
)
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.qos import Policy, Qos
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from ._cyclone import matched_count, take_raw, writer_user_data
from .messages import (
    Control,
    Message,
    MessageError,
    check_topics,
    dds_topic_name,
    decode,
    idl_types,
    topic_of,
)
from .transport import TransportClosedError

#: Built-in configurations, by name (files next to this module).
CONFIGS: Mapping[str, str] = MappingProxyType(
    {"local": "cyclonedds-local.xml", "robots": "cyclonedds-robots.xml"}
)

#: Largest domain id whose RTPS ports (7400 + 250 * id + 11 + 2 * index, participant
#: indices up to 119 as in cyclonedds-local.xml) fit below 65536.
MAX_DOMAIN_ID = 231

_TAKE_BATCH = 256

# A configuration with nothing but a domain, to which <Security> is added (Cyclone's
# defaults otherwise).
_EMPTY_CONFIG = '<CycloneDDS xmlns="https://cdds.io/config"><Domain id="any"></Domain></CycloneDDS>'


@dataclass(frozen=True)
class TopicQos:
    """The QoS of one topic's reader and writer.

    Parameters
    ----------
    reliable
        Reliable (retransmit until acknowledged) or best-effort delivery. Both sides of
        a topic must agree: a reliable reader does not match a best-effort writer.
    depth
        ``KeepLast`` history depth of the reader and the writer (``>= 1``).
    max_blocking_ms
        How long a reliable ``publish`` may block when the writer's history is full.
    transient_local
        Transient-local durability (a writer keeps its last ``depth`` samples for readers
        that join later, as ROS 2's ``map`` and ``amcl_pose``) instead of volatile.
    """

    reliable: bool = False
    depth: int = 64
    max_blocking_ms: float = 100.0
    transient_local: bool = False

    def __post_init__(self) -> None:
        if int(self.depth) != self.depth or self.depth < 1:
            raise ValueError(f"depth must be an integer >= 1, got {self.depth!r}")

    def qos(self, *, ignore_local: bool = True, extra: Iterable[Any] = ()) -> Qos:
        """The Cyclone :class:`~cyclonedds.qos.Qos` for a reader or writer of the topic
        (plus the ``extra`` policies)."""
        policies: list[Any] = [
            Policy.Reliability.Reliable(duration(milliseconds=self.max_blocking_ms))
            if self.reliable
            else Policy.Reliability.BestEffort,
            Policy.History.KeepLast(int(self.depth)),
            (Policy.Durability.TransientLocal if self.transient_local
             else Policy.Durability.Volatile),
            # XCDR1 ("plain CDR"), the representation ROS 2's rmw_cyclonedds_cpp uses.
            Policy.DataRepresentation(use_cdrv0_representation=True),
        ]
        if ignore_local:
            policies.append(Policy.IgnoreLocal.Participant)
        return Qos(*policies, *extra)


#: The default QoS of each topic (see the module docstring for why).
DEFAULT_QOS: Mapping[str, TopicQos] = MappingProxyType(
    {
        "control": TopicQos(reliable=True, depth=32),
        "pose": TopicQos(reliable=False, depth=64),
        "state": TopicQos(reliable=False, depth=64),
        "cmd": TopicQos(reliable=False, depth=64),
    }
)


def config_xml(config: str | os.PathLike[str] | None) -> str | None:
    """The Cyclone configuration text for ``config``.

    Parameters
    ----------
    config
        ``"local"`` or ``"robots"`` (the files shipped with buvc), a path to an XML file,
        an XML string (starting with ``<``), or ``None`` for Cyclone's own defaults (which
        honour ``CYCLONEDDS_URI``).

    Raises
    ------
    FileNotFoundError
        If the file does not exist.
    ValueError
        If the text is not ASCII (the Cyclone Python binding passes it as ASCII).
    """
    if config is None:
        return None
    if isinstance(config, str) and config.lstrip().startswith("<"):
        text = config
    else:
        name = CONFIGS.get(str(config))
        path = Path(str(files(__package__) / name)) if name else Path(config)
        if not path.is_file():
            raise FileNotFoundError(
                f"Cyclone DDS config {str(config)!r} is neither {sorted(CONFIGS)} nor a file"
            )
        text = path.read_text(encoding="utf-8")
    if not text.isascii():
        raise ValueError("Cyclone DDS configuration must be ASCII (check comments)")
    return text


def pid_domain_id(pid: int | None = None, low: int = 120, high: int = MAX_DOMAIN_ID) -> int:
    """A domain id in ``[low, high]`` derived from a process id (default: this process).

    Parallel test runs on one machine then use different domains and do not hear each
    other. The default range stays clear of the low ids people use for ROS 2.

    >>> pid_domain_id(1000, low=120, high=219)
    120
    """
    pid = os.getpid() if pid is None else pid
    return low + pid % (high - low + 1)


def check_domain_id(domain_id: int) -> int:
    """``domain_id`` as an int, checked to be a DDS domain id (``ValueError`` if not)."""
    if int(domain_id) != domain_id or not 0 <= domain_id <= MAX_DOMAIN_ID:
        raise ValueError(f"domain_id must be an integer in [0, {MAX_DOMAIN_ID}], got {domain_id!r}")
    return int(domain_id)


_check_domain_id = check_domain_id  # the former private name


def secure_config_xml(xml: str | None, keystore: str | os.PathLike[str], enclave: str,
                      domain_id: int) -> str:
    """``xml`` (``None``: Cyclone's defaults) with the DDS Security of ``enclave`` of
    ``keystore`` (:mod:`buvc.comms.security`), for a participant in ``domain_id``.

    Raises
    ------
    ValueError
        If ``domain_id`` is beyond what the access-control plugin accepts.
    ~buvc.comms.security.SecurityError
        If the keystore is incomplete or the security plugins are missing.
    """
    from .security import MAX_SECURE_DOMAIN, with_security

    if check_domain_id(domain_id) > MAX_SECURE_DOMAIN:
        raise ValueError(f"a secure domain id must be in [0, {MAX_SECURE_DOMAIN}], got {domain_id}")
    return with_security(xml or _EMPTY_CONFIG, keystore, enclave)


def open_domain(domain_id: int, xml: str | None) -> Domain | None:
    """Create this process's domain ``domain_id`` with configuration ``xml``.

    Returns ``None`` if ``xml`` is ``None`` or the domain is already open in this process
    (the first configuration then stays in force). Shared by every DDS participant of
    buvc (this transport and the ROS 2 nodes of :mod:`buvc.ros2`).
    """
    check_domain_id(domain_id)
    if xml is None:
        return None
    try:
        return Domain(domain_id, xml)
    except DDSException as exc:
        if exc.code == DDSException.DDS_RETCODE_PRECONDITION_NOT_MET:
            return None
        raise


class DdsTransport:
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
        Per-topic overrides of :data:`DEFAULT_QOS`.
    name
        Participant name shown by DDS tools (default ``buvc-<pid>``).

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
    ) -> None:
        self._domain_id = check_domain_id(domain_id)
        self._topics = check_topics(topics)
        overrides = dict(qos or {})
        check_topics(overrides)
        self._qos = {t: overrides.get(t, DEFAULT_QOS[t]) for t in self._topics}
        self._closed = False
        self._rejections: dict[str, int] = {}
        self._session = session
        self._trusted: dict[int, bool] = {}
        self._secure = secure is not None
        xml = config_xml(config)
        if secure is not None:
            from .security import WORLD, robot_enclave

            enclave = WORLD if robot_id is None else robot_enclave(robot_id)
            xml = secure_config_xml(xml, secure, enclave, self._domain_id)
        # Entity handles; close() drops them (None) so that DDS deletes the entities.
        self._domain: Any = self._open_domain(xml)
        user = [Policy.Userdata(session)] if session else []
        self._participant: Any = DomainParticipant(
            self._domain_id, qos=Qos(Policy.EntityName(name or f"buvc-{os.getpid()}"))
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
        ids = sorted({int(i) for i in roster} | ({robot_id} if robot_id is not None else set()))
        for topic, rid, write, read in self._endpoints(robot_id, ids):
            if self._secure:
                from .security import secure_topic_name

                topic_name = secure_topic_name(topic, rid, namespace)
            else:
                topic_name = dds_topic_name(topic, namespace)
            dds_topic: Topic = Topic(self._participant, topic_name, types[topic])
            self._dds_topics[(topic, rid)] = dds_topic
            topic_qos = self._qos[topic].qos()
            if write:
                wqos = self._qos[topic].qos(extra=user) if topic == "control" else topic_qos
                self._writers[(topic, rid)] = DataWriter(self._participant, dds_topic, qos=wqos)
            if read:
                reader = DataReader(self._participant, dds_topic, qos=topic_qos)
                self._readers[(topic, rid)] = reader
                condition = ReadCondition(reader, mask)
                self._waitset.attach(condition)
                self._conditions.append(condition)

    def _endpoints(self, robot_id: int | None, ids: list[int]):
        """``(topic, robot id or None, write?, read?)`` of each topic endpoint to create.

        Shared topics: a reader and a writer per topic. Secure: what the permissions of
        ``buvc.comms.security`` grant (the world: poses and controls out, commands and
        states in; robot ``i``: its state and commands out, its pose, the others' states
        and the controls in).
        """
        for topic in self._topics:
            if not self._secure:
                yield topic, None, True, True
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

    def _open_domain(self, xml: str | None) -> Domain | None:
        return open_domain(self._domain_id, xml)

    def __repr__(self) -> str:
        state = "closed" if self._closed else "open"
        return f"<DdsTransport domain={self._domain_id} topics={list(self._topics)} {state}>"

    @property
    def domain_id(self) -> int:
        return self._domain_id

    @property
    def topics(self) -> tuple[str, ...]:
        """The topics this transport publishes and receives."""
        return self._topics

    @property
    def qos(self) -> Mapping[str, TopicQos]:
        """The QoS in force, per topic."""
        return MappingProxyType(self._qos)

    @property
    def closed(self) -> bool:
        return self._closed

    @property
    def rejected(self) -> int:
        """Samples received but discarded (see :attr:`rejections`)."""
        return sum(self._rejections.values())

    @property
    def rejections(self) -> dict[str, int]:
        """Discarded samples by reason: ``decode`` (not a valid message of its topic),
        ``wrong_sender`` (a control from a writer without this run's session, or, secure,
        a message whose id is not its topic's robot)."""
        return dict(sorted(self._rejections.items()))

    @property
    def secure(self) -> bool:
        """Whether this participant uses DDS Security (per-robot topics)."""
        return self._secure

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
        """
        self._check_open()
        topic = topic_of(msg)
        key = (topic, msg.id if self._secure and topic != "control" else None)
        if key not in self._writers:
            what = f"robot {key[1]}'s {topic!r}" if key[1] is not None else f"no topic {topic!r}"
            raise ValueError(f"transport may not publish {what} (topics {list(self._topics)})")
        self._writers[key].write(msg.to_idl())

    def poll(self) -> list[Message]:
        """Take every sample received since the last call; never blocks.

        Messages are grouped by topic, in :data:`~.messages.TOPICS` order (``control``
        first), and within a topic in reception order. Samples that do not decode to a
        valid message, controls from another session and (secure) messages on another
        robot's topic are dropped and counted in :attr:`rejections`.
        """
        self._check_open()
        out: list[Message] = []
        for (topic, rid), reader in self._readers.items():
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
                    try:
                        msg = decode(topic, data)
                    except MessageError:
                        self._reject("decode")
                        continue
                    if (rid is not None and msg.id != rid) or (
                            topic == "control" and not self._trusted_writer(reader, info)):
                        self._reject("wrong_sender")
                        continue
                    out.append(msg)
                if len(batch) < _TAKE_BATCH:
                    break
        return out

    def _trusted_writer(self, reader: DataReader, info: Any) -> bool:
        """Whether a control sample comes from a writer of this run's session."""
        if self._session is None or self._secure:
            return True  # secure: the permissions let only the world publish controls
        handle = int(info.publication_handle)
        if handle not in self._trusted:
            try:
                data = writer_user_data(reader, handle)
            except Exception:  # noqa: BLE001 - unknown: not trusted
                data = None
            if data is None:
                return False  # not matched (yet): ask again next time
            self._trusted[handle] = data == self._session
        return self._trusted[handle]

    def wait(self, timeout: float) -> bool:
        """Block up to ``timeout`` seconds until something can be polled; ``True`` if so."""
        self._check_open()
        if not self._conditions:
            time.sleep(max(timeout, 0.0))
            return False
        return self._waitset.wait(duration(seconds=max(timeout, 0.0))) > 0

    def matched(self, topic: str) -> tuple[int, int]:
        """``(remote readers matching our writer, remote writers matching our reader)``."""
        self._check_open()
        if topic not in self._topics:
            raise ValueError(f"transport has no topic {topic!r}")
        return (
            sum(matched_count(w) for (t, _), w in self._writers.items() if t == topic),
            sum(matched_count(r) for (t, _), r in self._readers.items() if t == topic),
        )

    def _peered(self, topic: str, count: int) -> bool:
        """Whether each direction this transport has on ``topic`` has ``count`` peers (a
        secure participant may only write, or only read, a topic)."""
        out, into = self.matched(topic)
        writes = any(t == topic for t, _ in self._writers)
        reads = any(t == topic for t, _ in self._readers)
        return (not writes or out >= count) and (not reads or into >= count)

    def wait_for_peers(
        self, count: int = 1, timeout: float = 10.0, topics: Iterable[str] | None = None
    ) -> bool:
        """Wait until each topic has ``count`` remote readers and ``count`` remote writers.

        DDS discovery takes a moment, and a best-effort sample written before a reader is
        matched is simply not sent. Call this once at start-up. Returns ``False`` on timeout.
        """
        chosen = self._topics if topics is None else check_topics(topics)
        deadline = time.monotonic() + timeout
        while True:
            if all(self._peered(t, count) for t in chosen):
                return True
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.01)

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
        self._waitset = None
        self._conditions = []
        self._readers = {}
        self._writers = {}
        self._dds_topics = {}
        self._participant = None
        self._domain = None

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    def _check_open(self) -> None:
        if self._closed:
            raise TransportClosedError(f"DDS transport on domain {self._domain_id} is closed")


def echo(
    transport: DdsTransport,
    *,
    count: int | None = None,
    lifetime: float = 30.0,
    parent_pid: int | None = None,
) -> int:
    """Publish back every message ``transport`` receives; return how many were echoed.

    Stops after ``count`` messages, after ``lifetime`` seconds, when a ``Control('kill')``
    arrives (it is echoed first, as an acknowledgement), or when the process whose pid is
    ``parent_pid`` is no longer this process's parent (it died), so an echo never outlives
    the test or benchmark that started it.
    """
    deadline = time.monotonic() + lifetime
    echoed = 0
    while time.monotonic() < deadline:
        if parent_pid is not None and os.getppid() != parent_pid:
            break
        if not transport.wait(0.1):
            continue
        for msg in transport.poll():
            transport.publish(msg)
            echoed += 1
            if (isinstance(msg, Control) and msg.kind == "kill") or echoed == count:
                return echoed
    return echoed

