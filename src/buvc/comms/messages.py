"""Messages exchanged between the world process and the robot agents.

Four small immutable message types travel over a :class:`~buvc.comms.transport.Transport`:

================  ==============  =========================================================
message           topic           direction and meaning
================  ==============  =========================================================
:class:`RobotState` ``state``     agent → agents: what a robot tells its neighbours (the
                                  inputs of their BUVC cells: position, radius, uncertainty)
:class:`Pose`     ``pose``        world → agent: the measured pose of one robot
:class:`Command`  ``cmd``         agent → world: the target and velocity a robot drives to
:class:`Control`  ``control``     operator/world → agents: ``start``, ``stop`` or ``kill``
================  ==============  =========================================================

Each message has a ``topic`` class attribute and ``to_idl()`` / ``from_idl()``
conversions to a Cyclone DDS IDL struct that follows ROS 2's wire conventions
(type ``buvc_msgs::msg::dds_::RobotState_`` on DDS topic ``rt/buvc/state`` is what ROS 2
calls the message ``buvc_msgs/msg/RobotState`` on topic ``/buvc/state``); see
``docs/dds.md``. The IDL structs are built only when first asked for, so this module
imports without ``cyclonedds``.

Examples
--------
>>> s = RobotState(3, (1.0, 2.0), radius=0.2, uncertainty=0.5, seq=7)
>>> s.position, s.topic
((1.0, 2.0), 'state')
>>> RobotState.from_idl(s.to_idl()) == s  # doctest: +SKIP
True
"""

from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from types import MappingProxyType
from typing import Any, ClassVar, Self, TypeAlias

Vec2: TypeAlias = tuple[float, float]

#: The recipient id of a :class:`Control` meant for every robot.
ALL_ROBOTS = -1

#: The valid :attr:`Control.kind` values.
CONTROL_KINDS = frozenset({"start", "stop", "kill"})

_INT32 = (-(2**31), 2**31 - 1)
_UINT32 = (0, 2**32 - 1)


def _vec2(value: Any, name: str) -> Vec2:
    """``value`` as a tuple of two Python floats (accepts sequences and numpy arrays)."""
    try:
        items = [float(v) for v in value]
    except TypeError as exc:
        raise TypeError(f"{name} must be a pair of numbers, got {value!r}") from exc
    if len(items) != 2:
        raise ValueError(f"{name} must have 2 components, got {len(items)}")
    return (items[0], items[1])


def _int(value: Any, name: str, bounds: tuple[int, int]) -> int:
    """``value`` as a Python int inside the inclusive ``bounds`` (the wire type's range)."""
    if isinstance(value, bool) or int(value) != value:
        raise TypeError(f"{name} must be an integer, got {value!r}")
    out = int(value)
    if not bounds[0] <= out <= bounds[1]:
        raise ValueError(f"{name} must be in [{bounds[0]}, {bounds[1]}], got {out}")
    return out


def _set(obj: object, **values: Any) -> None:
    for key, val in values.items():
        object.__setattr__(obj, key, val)


@dataclass(frozen=True)
class RobotState:
    """What a robot broadcasts to its neighbours each control step.

    Parameters
    ----------
    id
        Robot id (``>= 0``).
    position, velocity
        ``(x, y)`` centre and ``(vx, vy)`` velocity in region units.
    radius
        Body radius ``r_i >= 0``.
    uncertainty
        Positioning-uncertainty factor ``lambda_i`` in ``[0, 1]``.
    seq
        Sender's sequence number (``uint32``); lets receivers drop stale samples.
    stamp
        Sender's time in seconds (the simulation time, or ``time.time()`` on robots).
    """

    id: int
    position: Vec2
    velocity: Vec2 = (0.0, 0.0)
    radius: float = 0.0
    uncertainty: float = 0.0
    seq: int = 0
    stamp: float = 0.0

    topic: ClassVar[str] = "state"

    def __post_init__(self) -> None:
        _set(
            self,
            id=_int(self.id, "id", (0, _INT32[1])),
            position=_vec2(self.position, "position"),
            velocity=_vec2(self.velocity, "velocity"),
            radius=float(self.radius),
            uncertainty=float(self.uncertainty),
            seq=_int(self.seq, "seq", _UINT32),
            stamp=float(self.stamp),
        )
        if not self.radius >= 0:
            raise ValueError(f"radius must be >= 0, got {self.radius}")
        if not 0.0 <= self.uncertainty <= 1.0:
            raise ValueError(f"uncertainty must be in [0, 1], got {self.uncertainty}")

    def to_idl(self) -> Any:
        """The ``buvc_msgs::msg::dds_::RobotState_`` DDS sample of this message."""
        return idl_types()["state"](
            id=self.id,
            position=list(self.position),
            velocity=list(self.velocity),
            radius=self.radius,
            uncertainty=self.uncertainty,
            seq=self.seq,
            stamp=self.stamp,
        )

    @classmethod
    def from_idl(cls, sample: Any) -> Self:
        """The message carried by a ``RobotState_`` DDS sample."""
        return cls(
            sample.id,
            tuple(sample.position),
            tuple(sample.velocity),
            sample.radius,
            sample.uncertainty,
            sample.seq,
            sample.stamp,
        )


@dataclass(frozen=True)
class Pose:
    """The world's measurement of one robot, sent to that robot's agent.

    Parameters
    ----------
    id
        Robot id (``>= 0``).
    position
        ``(x, y)`` centre.
    heading
        Orientation in radians (used by unicycle robots; 0 for point-mass models).
    stamp
        World time in seconds.
    seq
        World step number (``uint32``).
    velocity
        ``(vx, vy)``, needed by the double-integrator controller (``K_d`` term).
    """

    id: int
    position: Vec2
    heading: float = 0.0
    stamp: float = 0.0
    seq: int = 0
    velocity: Vec2 = (0.0, 0.0)

    topic: ClassVar[str] = "pose"

    def __post_init__(self) -> None:
        _set(
            self,
            id=_int(self.id, "id", (0, _INT32[1])),
            position=_vec2(self.position, "position"),
            heading=float(self.heading),
            stamp=float(self.stamp),
            seq=_int(self.seq, "seq", _UINT32),
            velocity=_vec2(self.velocity, "velocity"),
        )

    def to_idl(self) -> Any:
        """The ``buvc_msgs::msg::dds_::Pose_`` DDS sample of this message."""
        return idl_types()["pose"](
            id=self.id,
            position=list(self.position),
            heading=self.heading,
            stamp=self.stamp,
            seq=self.seq,
            velocity=list(self.velocity),
        )

    @classmethod
    def from_idl(cls, sample: Any) -> Self:
        """The message carried by a ``Pose_`` DDS sample."""
        return cls(
            sample.id,
            tuple(sample.position),
            sample.heading,
            sample.stamp,
            sample.seq,
            tuple(sample.velocity),
        )


@dataclass(frozen=True)
class Command:
    """An agent's order to the world (or to the robot's base controller).

    Parameters
    ----------
    id
        Robot id (``>= 0``).
    target
        ``(x, y)`` point the robot drives to (its cell's centroid or a substitute).
    velocity
        ``(vx, vy)`` commanded velocity (the controller's output for this step).
    stamp
        Agent's time in seconds.
    seq
        Usually the :attr:`Pose.seq` this command answers (``uint32``).
    """

    id: int
    target: Vec2
    velocity: Vec2 = (0.0, 0.0)
    stamp: float = 0.0
    seq: int = 0

    topic: ClassVar[str] = "cmd"

    def __post_init__(self) -> None:
        _set(
            self,
            id=_int(self.id, "id", (0, _INT32[1])),
            target=_vec2(self.target, "target"),
            velocity=_vec2(self.velocity, "velocity"),
            stamp=float(self.stamp),
            seq=_int(self.seq, "seq", _UINT32),
        )

    def to_idl(self) -> Any:
        """The ``buvc_msgs::msg::dds_::Command_`` DDS sample of this message."""
        return idl_types()["cmd"](
            id=self.id,
            target=list(self.target),
            velocity=list(self.velocity),
            stamp=self.stamp,
            seq=self.seq,
        )

    @classmethod
    def from_idl(cls, sample: Any) -> Self:
        """The message carried by a ``Command_`` DDS sample."""
        return cls(
            sample.id, tuple(sample.target), tuple(sample.velocity), sample.stamp, sample.seq
        )


@dataclass(frozen=True)
class Control:
    """A lifecycle order: ``start`` moving, ``stop`` (hold position) or ``kill`` (exit).

    Parameters
    ----------
    kind
        One of :data:`CONTROL_KINDS`.
    id
        The robot it is for, or :data:`ALL_ROBOTS` (``-1``, the default) for every robot.
    stamp
        Sender's time in seconds.
    """

    kind: str
    id: int = ALL_ROBOTS
    stamp: float = 0.0

    topic: ClassVar[str] = "control"

    def __post_init__(self) -> None:
        if self.kind not in CONTROL_KINDS:
            raise ValueError(f"kind must be one of {sorted(CONTROL_KINDS)}, got {self.kind!r}")
        _set(self, id=_int(self.id, "id", (ALL_ROBOTS, _INT32[1])), stamp=float(self.stamp))

    def applies_to(self, robot_id: int) -> bool:
        """Whether robot ``robot_id`` must obey this order."""
        return self.id in (ALL_ROBOTS, robot_id)

    def to_idl(self) -> Any:
        """The ``buvc_msgs::msg::dds_::Control_`` DDS sample of this message."""
        return idl_types()["control"](kind=self.kind, id=self.id, stamp=self.stamp)

    @classmethod
    def from_idl(cls, sample: Any) -> Self:
        """The message carried by a ``Control_`` DDS sample."""
        return cls(sample.kind, sample.id, sample.stamp)


Message: TypeAlias = RobotState | Pose | Command | Control

#: Topic name → message class, in the order transports report them (control first, so a
#: ``stop`` is seen before the commands that arrived with it).
TOPICS: Mapping[str, type[Message]] = MappingProxyType(
    {"control": Control, "pose": Pose, "state": RobotState, "cmd": Command}
)

#: Topic name → ROS 2 message type name (package ``buvc_msgs``).
ROS_TYPES: Mapping[str, str] = MappingProxyType(
    {"control": "Control", "pose": "Pose", "state": "RobotState", "cmd": "Command"}
)


class MessageError(ValueError):
    """Bytes or a sample that are not a valid message of their topic."""


def decode(topic: str, data: bytes) -> Message:
    """The message of ``topic`` carried by the CDR bytes ``data`` (a DDS sample's payload).

    Whatever the bytes, this either returns a message or raises :class:`MessageError`
    (the Cyclone deserializer itself may raise many kinds of error on malformed input).

    Raises
    ------
    MessageError
        If ``data`` does not decode to a valid message.
    """
    check_topics((topic,))
    try:
        sample = idl_types()[topic].deserialize(bytes(data))
        return TOPICS[topic].from_idl(sample)
    except Exception as exc:  # noqa: BLE001 - untrusted input: any failure is a rejection
        raise MessageError(f"not a {topic} message: {type(exc).__name__}: {exc}") from None


def topic_of(msg: object) -> str:
    """The topic name of message ``msg``.

    Raises
    ------
    TypeError
        If ``msg`` is not one of the four message types.
    """
    topic = getattr(type(msg), "topic", None)
    if not isinstance(topic, str) or topic not in TOPICS or not isinstance(msg, TOPICS[topic]):
        raise TypeError(f"not a buvc runtime message: {msg!r}")
    return topic


def check_topics(topics: object) -> tuple[str, ...]:
    """Validate a collection of topic names (``None`` means all), in :data:`TOPICS` order."""
    if topics is None:
        return tuple(TOPICS)
    if isinstance(topics, str):
        topics = (topics,)
    chosen = set(topics)  # type: ignore[call-overload]
    unknown = chosen - set(TOPICS)
    if unknown:
        raise ValueError(f"unknown topic(s) {sorted(unknown)}; valid: {list(TOPICS)}")
    return tuple(t for t in TOPICS if t in chosen)


def dds_topic_name(topic: str, namespace: str = "buvc") -> str:
    """The DDS topic name ROS 2 uses for ROS topic ``/<namespace>/<topic>``.

    >>> dds_topic_name("state")
    'rt/buvc/state'
    """
    check_topics((topic,))
    ns = namespace.strip("/")
    return f"rt/{ns}/{topic}" if ns else f"rt/{topic}"


def idl_typename(topic: str) -> str:
    """The ROS 2 DDS type name of a topic's message, e.g. ``buvc_msgs::msg::dds_::Pose_``."""
    return f"buvc_msgs::msg::dds_::{ROS_TYPES[topic]}_"


@cache
def idl_types() -> Mapping[str, Any]:
    """Topic name → Cyclone DDS IDL struct class (built once, on first use).

    The structs are ``@final`` (plain CDR, XCDR1 — what ROS 2's ``rmw_cyclonedds_cpp``
    writes), keyless (ROS 2 topics have no keys) and named like ROS 2's generated types.
    Field order is the wire order and matches the ``.msg`` files of ``docs/dds.md``.
    (This module deliberately has no ``from __future__ import annotations``: Cyclone DDS
    resolves string annotations as module paths, so the field types must be real objects.)

    Raises
    ------
    ImportError
        If ``cyclonedds`` is not installed (``pip install 'buvc[dds]'``).
    """
    from dataclasses import dataclass as idl_dataclass

    from cyclonedds.idl import IdlStruct
    from cyclonedds.idl import types as t
    from cyclonedds.idl.annotations import final

    vec2 = t.array[t.float64, 2]  # type: ignore[type-arg, valid-type]  # an IDL annotation

    @final
    @idl_dataclass
    class RobotStateIdl(IdlStruct, typename=idl_typename("state")):
        id: t.int32
        position: vec2
        velocity: vec2
        radius: t.float64
        uncertainty: t.float64
        seq: t.uint32
        stamp: t.float64

    @final
    @idl_dataclass
    class PoseIdl(IdlStruct, typename=idl_typename("pose")):
        id: t.int32
        position: vec2
        heading: t.float64
        stamp: t.float64
        seq: t.uint32
        velocity: vec2

    @final
    @idl_dataclass
    class CommandIdl(IdlStruct, typename=idl_typename("cmd")):
        id: t.int32
        target: vec2
        velocity: vec2
        stamp: t.float64
        seq: t.uint32

    @final
    @idl_dataclass
    class ControlIdl(IdlStruct, typename=idl_typename("control")):
        kind: str
        id: t.int32
        stamp: t.float64

    return MappingProxyType(
        {"control": ControlIdl, "pose": PoseIdl, "state": RobotStateIdl, "cmd": CommandIdl}
    )


_IDL_NAMES = MappingProxyType(
    {"RobotStateIdl": "state", "PoseIdl": "pose", "CommandIdl": "cmd", "ControlIdl": "control"}
)


def __getattr__(name: str) -> Any:
    """Lazy access to the IDL structs as ``messages.RobotStateIdl`` etc. (PEP 562)."""
    if name in _IDL_NAMES:
        return idl_types()[_IDL_NAMES[name]]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
