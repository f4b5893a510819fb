"""A ROS 2 node without ROS: one Cyclone DDS participant with typed ROS 2 topics.

:class:`RosNode` opens its domain exactly as :class:`buvc.comms.dds.DdsTransport` does
(:func:`buvc.comms.dds.open_domain`, the same ``local``/``robots`` configurations) and
creates, per :class:`~buvc.ros2.topics.RosTopic`, a writer or a reader of the struct
that :func:`~buvc.ros2.msgdefs.idl_type` builds from the topic's ROS 2 definition in the
node's distro, on the DDS topic ``rt/<ns>/<name>``. Those are the names, types,
representation (XCDR1), QoS and USER_DATA (the type hash, on Jazzy) a ROS 2 node using
``rmw_cyclonedds_cpp`` puts on the wire.

Given a ``node`` name (``/buvc_terminal``, ``/tb3_0/buvc_agent``), it is also a node of
the ROS 2 graph (:mod:`buvc.ros2.graph`): it publishes ``ros_discovery_info`` naming the
node and its endpoints when it starts and again after each endpoint it creates, so
``ros2 node list`` and ``ros2 node info`` show it.

Examples
--------
>>> from buvc.ros2.topics import ODOM
>>> with RosNode(pid_domain_id(), node="/tb3_0/buvc_agent") as node:  # doctest: +SKIP
...     out = node.writer(ODOM, "tb3_0")
...     out.write(out.type())
"""

from __future__ import annotations

import os
import time
import warnings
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
from cyclonedds.internal import InvalidSample
from cyclonedds.pub import DataWriter
from cyclonedds.qos import Policy, Qos
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from ..closing import Closing
from ..comms._cyclone import matched_count
from ..comms.dds import (
    TopicQos,
    check_domain_id,
    config_xml,
    open_domain,
    pid_domain_id,
    secure_config_xml,
)
from ..errors import BuvcError
from . import graph
from .msgdefs import DEFAULT_DISTRO, check_distro, idl_type
from .topics import RosTopic, dds_topic

__all__ = ["RosNode", "Publisher", "Subscription", "pid_domain_id"]

_TAKE_BATCH = 256


class _Endpoint:
    """A writer or reader of one ROS 2 topic, with its message type."""

    def __init__(
        self, entity: DataWriter | DataReader, topic: RosTopic, name: str, distro: str
    ) -> None:
        self._entity = entity
        self.topic = topic
        self.name = name
        self.type = idl_type(topic.typename, distro)

    @property
    def guid(self) -> Any:
        """The DDS GUID (a :class:`uuid.UUID`) of the reader or writer."""
        return self._entity.guid

    def matched(self) -> int:
        """The number of remote endpoints matched (readers of a writer, writers of a reader).

        Read from the C library (:func:`buvc.comms._cyclone.matched_count`): the Python
        bindings' ``get_matched_*`` are missing (0.10.2) or race with discovery (11.x).
        """
        return matched_count(self._entity)


class Publisher(_Endpoint):
    """A writer of one ROS 2 topic (made by :meth:`RosNode.writer`)."""

    def __init__(self, writer: DataWriter, topic: RosTopic, name: str, distro: str) -> None:
        super().__init__(writer, topic, name, distro)
        self._writer = writer
        self.published = 0

    def write(self, sample: Any) -> None:
        """Publish ``sample`` (an instance of :attr:`type`)."""
        self._writer.write(sample)
        self.published += 1

    def flush(self, timeout: float = 0.5) -> None:
        """Wait up to ``timeout`` s for the matched readers to acknowledge (reliable only)."""
        try:
            if self.topic.qos.reliable and self.matched():
                self._writer.wait_for_acks(duration(seconds=timeout))
        except (DDSException, AttributeError):
            # A reader that left, or a timeout: both bindings (0.10.2, 11.0.1) raise
            # AttributeError on a timeout (DDS_RETCODE_TIMEOUT looked up on Exception).
            pass


class Subscription(_Endpoint):
    """A reader of one ROS 2 topic (made by :meth:`RosNode.reader`)."""

    def __init__(self, reader: DataReader, topic: RosTopic, name: str, distro: str) -> None:
        super().__init__(reader, topic, name, distro)
        self._reader = reader
        self.received = 0

    def take(self) -> list[Any]:
        """Every sample received since the last call, oldest first; never blocks."""
        out: list[Any] = []
        while True:
            batch = self._reader.take(N=_TAKE_BATCH)
            out.extend(s for s in batch if not isinstance(s, InvalidSample))
            if len(batch) < _TAKE_BATCH:
                break
        self.received += len(out)
        return out


def _endpoint_qos(qos: TopicQos, typename: str, distro: str, *, writer: bool) -> Qos:
    """A reader's or writer's QoS as rmw_cyclonedds_cpp makes it: the topic's policies,
    USER_DATA with the type hash (Jazzy), and writers that do not dispose on deletion."""
    user = graph.endpoint_user_data(typename, distro)
    extra: list[Any] = [Policy.Userdata(user)] if user else []
    if writer:
        extra.append(Policy.WriterDataLifecycle(autodispose=False))
    return qos.qos(extra=extra)


class RosNode(Closing):
    """One DDS participant holding ROS 2 publishers and subscriptions.

    Parameters
    ----------
    domain_id
        ``ROS_DOMAIN_ID`` (0..232).
    config
        As for :class:`~buvc.comms.dds.DdsTransport`: ``"local"`` (loopback only),
        ``"robots"``, a path, XML text, or ``None`` (Cyclone defaults / ``CYCLONEDDS_URI``).
    name
        Participant name shown by DDS tools.
    secure
        A keystore (``buvc keys``, :mod:`buvc.comms.security`): the participant joins
        with DDS Security as ``enclave`` (default ``world``, the terminal), and may then
        only create the endpoints its permissions grant.
    enclave
        The keystore's enclave (``world`` or ``robot_<i>``) with ``secure``.
    distro
        The ROS 2 distro whose definitions, type hashes and GID size to use (``jazzy``
        or ``humble``, :data:`~buvc.ros2.msgdefs.DISTROS`).
    node
        The fully qualified ROS node name to announce on ``ros_discovery_info``, or
        ``None`` for a participant outside the ROS graph.
    """

    def __init__(
        self,
        domain_id: int = 0,
        config: str | os.PathLike[str] | None = "local",
        name: str | None = None,
        *,
        secure: str | os.PathLike[str] | None = None,
        enclave: str = "world",
        distro: str = DEFAULT_DISTRO,
        node: str | None = None,
    ) -> None:
        self.distro = check_distro(distro)
        self.node_name = None if node is None else graph.check_node_name(node)
        self._domain_id = check_domain_id(domain_id)
        xml = config_xml(config)
        if secure is not None:
            xml = secure_config_xml(xml, secure, enclave, self._domain_id)
        self._domain: Any = open_domain(self._domain_id, xml)
        self._secure = secure is not None
        self._participant: DomainParticipant | None = DomainParticipant(
            self._domain_id,
            qos=Qos(
                Policy.EntityName(name or f"buvc-ros-{os.getpid()}"),
                Policy.Userdata(graph.participant_user_data(f"/{enclave}" if secure else "/")),
            ),
        )
        if self._domain is None:
            self._domain = self._participant.get_parent()
        self._topics: dict[str, tuple[str, Topic]] = {}
        self._publishers: list[Publisher] = []
        self._subscriptions: list[Subscription] = []
        self._waitset: WaitSet | None = WaitSet(self._participant)
        self._conditions: list[ReadCondition] = []
        self._discovery: DataWriter | None = None
        self.announced = 0
        if self.node_name is not None:
            self.announce()

    @property
    def domain_id(self) -> int:
        return self._domain_id

    @property
    def participant(self) -> DomainParticipant:
        """The DDS participant (for endpoints made outside this class); closed: error."""
        if self._participant is None:
            raise RuntimeError("ROS node is closed")
        return self._participant

    def _topic(self, topic: RosTopic, namespace: str) -> tuple[Topic, str]:
        participant = self.participant
        name = dds_topic(topic.name, namespace)
        if name not in self._topics:
            dds: Topic = Topic(participant, name, idl_type(topic.typename, self.distro))
            self._topics[name] = (topic.typename, dds)
        typename, dds = self._topics[name]
        if typename != topic.typename:
            # One DDS topic has one type in a participant: a second type would be
            # announced as the first and fail only when written.
            raise BuvcError(
                f"ROS topic {name[2:]} is already open as {typename} in this node; "
                f"it cannot also be {topic.typename}"
            )
        return dds, name

    def _qos(self, topic: RosTopic, *, writer: bool) -> Qos:
        return _endpoint_qos(topic.qos, topic.typename, self.distro, writer=writer)

    def writer(self, topic: RosTopic, namespace: str = "") -> Publisher:
        """A publisher of ``topic`` under ``namespace`` (ROS topic ``/<ns>/<name>``)."""
        dds, name = self._topic(topic, namespace)
        writer = DataWriter(self.participant, dds, qos=self._qos(topic, writer=True))
        pub = Publisher(writer, topic, name, self.distro)
        self._publishers.append(pub)
        self._update()
        return pub

    def reader(self, topic: RosTopic, namespace: str = "") -> Subscription:
        """A subscription to ``topic`` under ``namespace``."""
        dds, name = self._topic(topic, namespace)
        reader = DataReader(self.participant, dds, qos=self._qos(topic, writer=False))
        condition = ReadCondition(reader, SampleState.Any | ViewState.Any | InstanceState.Any)
        assert self._waitset is not None
        self._waitset.attach(condition)
        self._conditions.append(condition)
        sub = Subscription(reader, topic, name, self.distro)
        self._subscriptions.append(sub)
        self._update()
        return sub

    @property
    def guid(self) -> Any:
        """The participant's DDS GUID (a :class:`uuid.UUID`)."""
        return self.participant.guid

    def entities(self) -> graph.NodeEntities | None:
        """The node as ``ros_discovery_info`` names it (``None`` without a node name)."""
        if self.node_name is None:
            return None
        return graph.NodeEntities(
            self.node_name,
            readers=tuple(s.guid for s in self._subscriptions),
            writers=tuple(p.guid for p in self._publishers),
        )

    def announce(self, node: str | None = None) -> bool:
        """Publish ``ros_discovery_info``: this participant's node and its endpoints.

        Called by the constructor and after each new endpoint when the node has a name;
        ``node`` gives (or renames) it. Returns ``False`` if the node cannot announce:
        no name, or a secure participant whose permissions do not grant the topic (a
        warning then says so, once).
        """
        if node is not None:
            self.node_name = graph.check_node_name(node)
        entities = self.entities()
        if entities is None:
            return False
        if self._discovery is None:
            qos = _endpoint_qos(graph.DISCOVERY_QOS, graph.DISCOVERY_TYPE, self.distro, writer=True)
            struct = idl_type(graph.DISCOVERY_TYPE, self.distro)
            try:
                topic: Any = Topic(self.participant, graph.DISCOVERY_TOPIC, struct)
                self._discovery = DataWriter(self.participant, topic, qos=qos)
            except DDSException as e:
                if not self._secure:
                    raise
                warnings.warn(
                    f"ROS node {self.node_name}: not announced on {graph.DISCOVERY_TOPIC} "
                    f"(the keystore's permissions do not grant it: {e})",
                    RuntimeWarning,
                    stacklevel=2,
                )
                self.node_name = None
                return False
        self._discovery.write(graph.entities_info(self.guid, [entities], self.distro))
        self.announced += 1
        return True

    def _update(self) -> None:
        if self.node_name is not None:
            self.announce()

    def wait(self, timeout: float) -> bool:
        """Block up to ``timeout`` s until a subscription has data; ``True`` if one has."""
        if self._waitset is None or not self._conditions:
            time.sleep(max(timeout, 0.0))
            return False
        return self._waitset.wait(duration(seconds=max(timeout, 0.0))) > 0

    def wait_matched(
        self, endpoints: list[Publisher | Subscription], count: int = 1, timeout: float = 10.0
    ) -> bool:
        """Wait until each endpoint has ``count`` remote peers; ``False`` on timeout."""
        deadline = time.monotonic() + timeout
        while not all(e.matched() >= count for e in endpoints):
            if time.monotonic() >= deadline:
                return False
            time.sleep(0.01)
        return True

    def close(self, ack_timeout: float = 0.5) -> None:
        """Flush reliable writers (up to ``ack_timeout`` s) and delete the participant."""
        if self._participant is None:
            return
        for pub in self._publishers:
            pub.flush(ack_timeout)
        self._conditions = []
        self._discovery = None
        self._waitset = None
        self._publishers = []
        self._subscriptions = []
        self._topics = {}
        self._participant = None
        self._domain = None
