"""ROS 2 message definitions: the ``.msg`` text, its parser, and the DDS types built from it.

One text per message type is the single source of truth here: the ROS 2 ``.msg``
definitions of the standard messages the TurtleBot3 experiment needs (fields and
constants only; comments dropped) and those of the project's own package ``buvc_msgs``
(the ``.msg`` files of the interface package, :data:`INTERFACE_DIR`). From it come

- :func:`schema_text`, the ``ros2msg`` schema an MCAP file stores for a type (the type's
  text, then every type it uses, each after a line of ``=`` and ``MSG: pkg/Name``);
- :func:`idl_type`, the Cyclone DDS struct with ROS 2's wire name
  (``nav_msgs::msg::dds_::Odometry_``) and layout (``@final``: plain CDR, XCDR1, what
  ``rmw_cyclonedds_cpp`` writes), so its ``serialize()`` bytes are what a ROS 2 node sends.

The tests compare both with independent implementations (the Humble and Jazzy definitions
that ``rosbags`` ships, decoded and encoded by ``mcap-ros2-support``).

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
"""

from __future__ import annotations

import dataclasses
import re
import types
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from importlib.resources import files
from pathlib import Path
from types import MappingProxyType
from typing import Any

from ..errors import BuvcError

#: The ROS 2 interface package of the project's own messages (package.xml, msg/*.msg).
INTERFACE_DIR = Path(str(files(__package__) / "buvc_msgs"))

_STANDARD = {
    "builtin_interfaces/msg/Time": "int32 sec\nuint32 nanosec\n",
    "builtin_interfaces/msg/Duration": "int32 sec\nuint32 nanosec\n",
    "std_msgs/msg/Header": "builtin_interfaces/Time stamp\nstring frame_id\n",
    "std_msgs/msg/ColorRGBA": "float32 r\nfloat32 g\nfloat32 b\nfloat32 a\n",
    "geometry_msgs/msg/Point": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/msg/Vector3": "float64 x\nfloat64 y\nfloat64 z\n",
    "geometry_msgs/msg/Quaternion": "float64 x 0\nfloat64 y 0\nfloat64 z 0\nfloat64 w 1\n",
    "geometry_msgs/msg/Pose": "Point position\nQuaternion orientation\n",
    "geometry_msgs/msg/PoseArray": "std_msgs/Header header\nPose[] poses\n",
    "geometry_msgs/msg/PoseWithCovariance": "Pose pose\nfloat64[36] covariance\n",
    "geometry_msgs/msg/PoseWithCovarianceStamped": (
        "std_msgs/Header header\nPoseWithCovariance pose\n"
    ),
    "geometry_msgs/msg/Twist": "Vector3 linear\nVector3 angular\n",
    "geometry_msgs/msg/TwistStamped": "std_msgs/Header header\nTwist twist\n",
    "geometry_msgs/msg/TwistWithCovariance": "Twist twist\nfloat64[36] covariance\n",
    "nav_msgs/msg/Odometry": (
        "std_msgs/Header header\nstring child_frame_id\n"
        "geometry_msgs/PoseWithCovariance pose\ngeometry_msgs/TwistWithCovariance twist\n"
    ),
    "nav_msgs/msg/MapMetaData": (
        "builtin_interfaces/Time map_load_time\nfloat32 resolution\nuint32 width\n"
        "uint32 height\ngeometry_msgs/Pose origin\n"
    ),
    "nav_msgs/msg/OccupancyGrid": "std_msgs/Header header\nMapMetaData info\nint8[] data\n",
    "sensor_msgs/msg/CompressedImage": "std_msgs/Header header\nstring format\nuint8[] data\n",
    "visualization_msgs/msg/UVCoordinate": "float32 u\nfloat32 v\n",
    "visualization_msgs/msg/MeshFile": "string filename\nuint8[] data\n",
    "visualization_msgs/msg/Marker": (
        "int32 ARROW=0\nint32 CUBE=1\nint32 SPHERE=2\nint32 CYLINDER=3\nint32 LINE_STRIP=4\n"
        "int32 LINE_LIST=5\nint32 CUBE_LIST=6\nint32 SPHERE_LIST=7\nint32 POINTS=8\n"
        "int32 TEXT_VIEW_FACING=9\nint32 MESH_RESOURCE=10\nint32 TRIANGLE_LIST=11\n"
        "int32 ADD=0\nint32 MODIFY=0\nint32 DELETE=2\nint32 DELETEALL=3\n"
        "std_msgs/Header header\nstring ns\nint32 id\nint32 type\nint32 action\n"
        "geometry_msgs/Pose pose\ngeometry_msgs/Vector3 scale\nstd_msgs/ColorRGBA color\n"
        "builtin_interfaces/Duration lifetime\nbool frame_locked\ngeometry_msgs/Point[] points\n"
        "std_msgs/ColorRGBA[] colors\nstring texture_resource\n"
        "sensor_msgs/CompressedImage texture\nUVCoordinate[] uv_coordinates\nstring text\n"
        "string mesh_resource\nMeshFile mesh_file\nbool mesh_use_embedded_materials\n"
    ),
    "visualization_msgs/msg/MarkerArray": "Marker[] markers\n",
}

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

_FIELD = re.compile(
    r"^(?P<type>[A-Za-z][\w/]*)(?P<array>\[(?P<size>\d*)\])?\s+(?P<name>\w+)"
    r"(?:\s*(?P<const>=)?\s*(?P<value>\S.*))?$"
)


class MessageDefinitionError(BuvcError):
    """A ``.msg`` text that cannot be parsed, or an unknown message type."""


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
    default
        The default value's text (``None`` when the definition gives none).
    """

    type: str
    name: str
    size: int | None = None
    default: str | None = None

    @property
    def primitive(self) -> bool:
        return self.type in _PRIMITIVES


def _full_name(typ: str, package: str) -> str:
    if typ in _PRIMITIVES:
        return typ
    parts = typ.split("/")
    if len(parts) == 1:
        return f"{package}/msg/{typ}"
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    return typ


def parse(text: str, package: str) -> tuple[list[Field], dict[str, str]]:
    """The fields and constants of a ``.msg`` text of package ``package``.

    >>> parse("int32 A=1\\nfloat64[2] p  # position\\nPose q", "buvc_msgs")
    ([Field(type='float64', name='p', size=2, default=None), \
Field(type='buvc_msgs/msg/Pose', name='q', size=None, default=None)], {'A': '1'})
    """
    out: list[Field] = []
    constants: dict[str, str] = {}
    for number, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        m = _FIELD.match(line)
        if m is None:
            raise MessageDefinitionError(f"{package}: line {number}: cannot parse {raw!r}")
        if m["const"]:
            constants[m["name"]] = m["value"].strip()
            continue
        size = None if m["array"] is None else (int(m["size"]) if m["size"] else -1)
        out.append(Field(_full_name(m["type"], package), m["name"], size, m["value"]))
    return out, constants


@cache
def definitions() -> Mapping[str, str]:
    """Full type name → ``.msg`` text, for every type this package knows."""
    defs = dict(_STANDARD)
    for path in sorted((INTERFACE_DIR / "msg").glob("*.msg")):
        defs[f"buvc_msgs/msg/{path.stem}"] = path.read_text(encoding="utf-8")
    return MappingProxyType(defs)


def _text(typename: str) -> str:
    try:
        return definitions()[typename]
    except KeyError:
        raise MessageDefinitionError(f"unknown message type {typename!r}") from None


def fields(typename: str) -> list[Field]:
    """The fields of message type ``typename`` (``pkg/msg/Name``), in wire order."""
    return parse(_text(typename), typename.split("/")[0])[0]


def _dependencies(typename: str) -> list[str]:
    """The message types used by ``typename``, depth first, each once."""
    seen: list[str] = []

    def visit(name: str) -> None:
        for f in fields(name):
            if not f.primitive and f.type not in seen:
                seen.append(f.type)
                visit(f.type)

    visit(typename)
    return seen


def schema_text(typename: str) -> str:
    """The ``ros2msg`` schema of ``typename`` as ROS 2 bags and MCAP files store it."""
    parts = [_text(typename).rstrip("\n")]
    for dep in _dependencies(typename):
        pkg, _, name = dep.split("/")
        parts.append("=" * 80 + f"\nMSG: {pkg}/{name}\n" + _text(dep).rstrip("\n"))
    return "\n".join(parts) + "\n"


def dds_typename(typename: str) -> str:
    """The DDS type name ROS 2 gives ``pkg/msg/Name``: ``pkg::msg::dds_::Name_``.

    >>> dds_typename("nav_msgs/msg/Odometry")
    'nav_msgs::msg::dds_::Odometry_'
    """
    pkg, sub, name = typename.split("/")
    return f"{pkg}::{sub}::dds_::{name}_"


def _scalar_default(typ: str, text: str | None) -> Any:
    if typ == "string":
        return "" if text is None else text.strip("'\"")
    if typ == "bool":
        return text is not None and text.lower() in ("true", "1")
    if typ.startswith("float"):
        return 0.0 if text is None else float(text)
    return 0 if text is None else int(text)


@cache
def idl_type(typename: str) -> type:
    """The Cyclone DDS struct of ``typename``, built once from its definition.

    Every field has a default (zero, empty, the ``.msg`` default, or a default nested
    message), so ``idl_type("geometry_msgs/msg/Twist")()`` is a valid zero command.

    Raises
    ------
    ImportError
        If ``cyclonedds`` is not installed.
    """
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
    for f in fields(typename):
        base = primitive[f.type] if f.primitive else idl_type(f.type)
        if f.size is None:
            annotations[f.name] = base
            if f.primitive:
                namespace[f.name] = _scalar_default(f.type, f.default)
            else:
                namespace[f.name] = dataclasses.field(default_factory=base)
        elif f.size < 0:
            annotations[f.name] = t.sequence[base]  # type: ignore[misc]
            namespace[f.name] = dataclasses.field(default_factory=list)
        else:
            annotations[f.name] = t.array[base, f.size]  # type: ignore[misc]
            zero = None if not f.primitive else _scalar_default(f.type, None)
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
