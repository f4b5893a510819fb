"""ROS 2 message definitions, per distro, and the DDS types built from them.

The definitions are those ``rosbags`` ships for each ROS 2 distro (its type stores
``ROS2_JAZZY`` and ``ROS2_HUMBLE``, generated from the distros' own interface packages),
plus the project's package ``buvc_msgs``, registered from the ``.msg`` files of the
interface package (:data:`INTERFACE_DIR`). From one type store per distro come

- :func:`fields`, a type's fields in wire order;
- :func:`schema_text`, the ``ros2msg`` schema a bag stores for a type (the type's fields
  and constants, then every type it uses, each after a line of ``=`` and
  ``MSG: pkg/Name``);
- :func:`type_hash`, the type's ``RIHS01_…`` hash (REP-2011), as rosidl computes it;
- :func:`idl_type`, the Cyclone DDS struct with ROS 2's wire name
  (``nav_msgs::msg::dds_::Odometry_``) and layout (``@final``: plain CDR, XCDR1, what
  ``rmw_cyclonedds_cpp`` writes), so its ``serialize()`` bytes are what a ROS 2 node sends.

Most types are the same in both distros; ``rmw_dds_common/msg/Gid`` is not (16 bytes on
Jazzy, 24 on Humble), and each distro then gets its own struct.

Examples
--------
>>> [f.name for f in fields("builtin_interfaces/msg/Time")]
['sec', 'nanosec']
>>> print(schema_text("std_msgs/msg/Header"))  # doctest: +NORMALIZE_WHITESPACE
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
>>> type_hash("std_msgs/msg/String")
'RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18'
>>> [f.size for f in fields("rmw_dds_common/msg/Gid", "humble")]
[24]
"""

from __future__ import annotations

import dataclasses
import types
from dataclasses import dataclass
from functools import cache
from importlib.resources import files
from pathlib import Path
from typing import Any

from ..errors import BuvcError

#: The ROS 2 interface package of the project's own messages (package.xml, msg/*.msg).
INTERFACE_DIR = Path(str(files(__package__) / "buvc_msgs"))
#: The ROS 2 distros whose definitions are known, newest first (the default first).
DISTROS = ("jazzy", "humble")
DEFAULT_DISTRO = DISTROS[0]

#: The standard types the project puts on the wire or in bags (and, through them, every
#: type they use).
STANDARD_TYPES = (
    "geometry_msgs/msg/PoseArray",
    "geometry_msgs/msg/PoseWithCovarianceStamped",
    "geometry_msgs/msg/Twist",
    "geometry_msgs/msg/TwistStamped",
    "nav_msgs/msg/Odometry",
    "nav_msgs/msg/OccupancyGrid",
    "visualization_msgs/msg/MarkerArray",
    "tf2_msgs/msg/TFMessage",
    "rmw_dds_common/msg/ParticipantEntitiesInfo",
)

# Field defaults of the .msg files that the type stores do not keep (common_interfaces:
# geometry_msgs/msg/Quaternion.msg gives ``float64 w 1``, the identity rotation).
_DEFAULTS = {("geometry_msgs/msg/Quaternion", "w"): 1.0}

# rosbags' names of the primitive types; ``char`` and ``byte`` are ``uint8`` and
# ``octet`` in ROS 2's IDL, both one unsigned byte on the wire.
_PRIMITIVES = frozenset(
    {
        "bool",
        "byte",
        "char",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "float32",
        "float64",
        "string",
    }
)


class MessageDefinitionError(BuvcError):
    """An unknown message type or distro, or a ``.msg`` file that does not parse."""


@dataclass(frozen=True)
class Field:
    """One field of a message definition.

    Attributes
    ----------
    type
        A primitive (``float64``, ``string``, ...) or a full type name ``pkg/msg/Name``.
    name
        The field's name.
    size
        ``None`` for a single value, ``-1`` for an unbounded sequence ``T[]``, ``N`` for a
        fixed array ``T[N]``.
    bound
        The largest length of a bounded string (``string<=N``), else 0.
    """

    type: str
    name: str
    size: int | None = None
    bound: int = 0

    @property
    def primitive(self) -> bool:
        return self.type in _PRIMITIVES


def check_distro(distro: str) -> str:
    """``distro`` if it is one of :data:`DISTROS`.

    >>> check_distro("iron")
    Traceback (most recent call last):
    ...
    buvc.ros2.msgdefs.MessageDefinitionError: unknown ROS 2 distro 'iron' (jazzy, humble)
    """
    if distro not in DISTROS:
        raise MessageDefinitionError(f"unknown ROS 2 distro {distro!r} ({', '.join(DISTROS)})")
    return distro


@cache
def typestore(distro: str = DEFAULT_DISTRO) -> Any:
    """The ``rosbags`` type store of ``distro`` with ``buvc_msgs`` registered in it.

    Raises
    ------
    ImportError
        If ``rosbags`` is not installed (the ``ros`` extra).
    """
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    from rosbags.typesys.base import TypesysError

    store = get_typestore({"jazzy": Stores.ROS2_JAZZY, "humble": Stores.ROS2_HUMBLE}[distro])
    project: dict[str, Any] = {}
    for name, text in project_definitions().items():
        try:
            project.update(get_types_from_msg(text, name))
        except TypesysError as e:
            raise MessageDefinitionError(f"{name}: {e}") from None
    store.register(project)
    return store


@cache
def project_definitions() -> dict[str, str]:
    """``buvc_msgs/msg/Name`` → the text of ``msg/Name.msg`` of the interface package."""
    return {
        f"buvc_msgs/msg/{path.stem}": path.read_text(encoding="utf-8")
        for path in sorted((INTERFACE_DIR / "msg").glob("*.msg"))
    }


def _fielddefs(typename: str, distro: str) -> Any:
    try:
        return typestore(check_distro(distro)).fielddefs[typename]
    except KeyError:
        raise MessageDefinitionError(f"unknown message type {typename!r} in {distro}") from None


def _field(name: str, desc: Any) -> Field:
    from rosbags.interfaces import Nodetype

    kind, arg = desc
    size = None
    if kind in (Nodetype.ARRAY, Nodetype.SEQUENCE):
        (kind, arg), count = arg
        size = count if Nodetype(desc[0]) == Nodetype.ARRAY else -1
        if Nodetype(desc[0]) == Nodetype.SEQUENCE and count:
            raise MessageDefinitionError(f"field {name!r}: bounded sequences are not supported")
    if kind == Nodetype.NAME:
        return Field(arg, name, size)
    base, bound = arg
    return Field(base, name, size, int(bound or 0) if base == "string" else 0)


def fields(typename: str, distro: str = DEFAULT_DISTRO) -> list[Field]:
    """The fields of message type ``typename`` (``pkg/msg/Name``) in ``distro``, in order."""
    return [_field(name, desc) for name, desc in _fielddefs(typename, distro)[1]]


def dependencies(typename: str, distro: str = DEFAULT_DISTRO) -> list[str]:
    """The message types ``typename`` uses, depth first, each once.

    >>> dependencies("geometry_msgs/msg/Pose")
    ['geometry_msgs/msg/Point', 'geometry_msgs/msg/Quaternion']
    """
    seen: list[str] = []

    def visit(name: str) -> None:
        for f in fields(name, distro):
            if not f.primitive and f.type not in seen:
                seen.append(f.type)
                visit(f.type)

    visit(typename)
    return seen


def used_types(distro: str = DEFAULT_DISTRO) -> list[str]:
    """Every type the project uses: :data:`STANDARD_TYPES`, ``buvc_msgs`` and theirs."""
    top = [*STANDARD_TYPES, *project_definitions()]
    out = list(top)
    for name in top:
        out += [d for d in dependencies(name, distro) if d not in out]
    return sorted(out)


def schema_text(typename: str, distro: str = DEFAULT_DISTRO) -> str:
    """The ``ros2msg`` schema of ``typename`` as ROS 2 bags and MCAP files store it."""
    parts = [_own_text(typename, distro)]
    for dep in dependencies(typename, distro):
        pkg, _, name = dep.split("/")
        parts.append("=" * 80 + f"\nMSG: {pkg}/{name}\n" + _own_text(dep, distro))
    return "\n".join(parts) + "\n"


def _own_text(typename: str, distro: str) -> str:
    """The definition of ``typename`` alone: its ``.msg`` file for ``buvc_msgs``, else the
    field and constant lines ``rosbags`` generates from its type store (no comments)."""
    _fielddefs(typename, distro)
    if typename in project_definitions():
        return project_definitions()[typename].rstrip("\n")
    text = str(typestore(distro).generate_msgdef(typename, ros_version=2)[0])
    return text.split("\n" + "=" * 80)[0].rstrip("\n")


def type_hash(typename: str, distro: str = DEFAULT_DISTRO) -> str:
    """``RIHS01_<sha256>``: the type hash of REP-2011 (the same text in both distros; a
    Humble node announces none, but the hash of Humble's definition is still defined)."""
    _fielddefs(typename, distro)
    return str(typestore(distro).hash_rihs01(typename))


def dds_typename(typename: str) -> str:
    """The DDS type name ROS 2 gives ``pkg/msg/Name``: ``pkg::msg::dds_::Name_``.

    >>> dds_typename("nav_msgs/msg/Odometry")
    'nav_msgs::msg::dds_::Odometry_'
    """
    pkg, sub, name = typename.split("/")
    return f"{pkg}::{sub}::dds_::{name}_"


def _same_everywhere(typename: str) -> bool:
    """Whether ``typename`` and every type it uses are defined alike in all distros."""
    names = [typename, *dependencies(typename, DEFAULT_DISTRO)]
    return all(
        _fielddefs(n, d)[1] == _fielddefs(n, DEFAULT_DISTRO)[1] for n in names for d in DISTROS
    )


@cache
def idl_type(typename: str, distro: str = DEFAULT_DISTRO) -> type:
    """The Cyclone DDS struct of ``typename`` in ``distro``, built once.

    A type defined alike in every distro has one struct (so samples of either distro are
    interchangeable). Every field has a default (zero, empty, the ``.msg`` default, or a
    default nested message), so ``idl_type("geometry_msgs/msg/Twist")()`` is a valid zero
    command.

    Raises
    ------
    ImportError
        If ``cyclonedds`` or ``rosbags`` is not installed.
    """
    _fielddefs(typename, distro)
    return _idl_type(typename, DEFAULT_DISTRO if _same_everywhere(typename) else distro)


def _scalar_default(typ: str) -> Any:
    return "" if typ == "string" else False if typ == "bool" else 0.0 if "float" in typ else 0


@cache
def _idl_type(typename: str, distro: str) -> type:
    from cyclonedds.idl import IdlStruct
    from cyclonedds.idl import types as t
    from cyclonedds.idl.annotations import final

    primitive = {
        "bool": bool,
        "byte": t.uint8,
        "char": t.uint8,
        "int8": t.int8,
        "uint8": t.uint8,
        "int16": t.int16,
        "uint16": t.uint16,
        "int32": t.int32,
        "uint32": t.uint32,
        "int64": t.int64,
        "uint64": t.uint64,
        "float32": t.float32,
        "float64": t.float64,
        "string": str,
    }
    annotations: dict[str, Any] = {}
    namespace: dict[str, Any] = {"__module__": __name__}
    for f in fields(typename, distro):
        if f.primitive:
            base: Any = t.bounded_str[f.bound] if f.bound else primitive[f.type]  # type: ignore[misc]
        else:
            base = idl_type(f.type, distro)
        if f.size is None:
            annotations[f.name] = base
            if f.primitive:
                namespace[f.name] = _DEFAULTS.get((typename, f.name), _scalar_default(f.type))
            else:
                namespace[f.name] = dataclasses.field(default_factory=base)
        elif f.size < 0:
            annotations[f.name] = t.sequence[base]  # type: ignore[misc]
            namespace[f.name] = dataclasses.field(default_factory=list)
        else:
            annotations[f.name] = t.array[base, f.size]  # type: ignore[misc]
            zero = _scalar_default(f.type) if f.primitive else None
            namespace[f.name] = dataclasses.field(
                default_factory=lambda n=f.size, b=base, z=zero: (  # type: ignore[misc]
                    [z] * n if z is not None else [b() for _ in range(n)]
                )
            )
    namespace["__annotations__"] = annotations
    name = dds_typename(typename)
    cls = types.new_class(
        name.rsplit("::", 1)[1], (IdlStruct,), {"typename": name}, lambda ns: ns.update(namespace)
    )
    return final(dataclasses.dataclass(cls))
