"""The ROS 2 wire format of every message type, checked by independent implementations.

The reference definitions are the ROS 2 Humble and Jazzy ones that ``rosbags`` ships;
the reference codecs are ``mcap-ros2-support`` (CDR from ``.msg`` text) and ``rosbags``'
own CDR serializer. The project's bytes are Cyclone DDS ``serialize()`` of the structs of
``buvc.ros2.msgdefs``: exactly what goes on the wire.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
import zlib

import numpy as np
import pytest

pytest.importorskip("cyclonedds")
rosbags_typesys = pytest.importorskip("rosbags.typesys")
mcap_dynamic = pytest.importorskip("mcap_ros2._dynamic")

from buvc.comms import messages  # noqa: E402
from buvc.ros2 import msgdefs  # noqa: E402

STORES = {"humble": rosbags_typesys.Stores.ROS2_HUMBLE, "jazzy": rosbags_typesys.Stores.ROS2_JAZZY}
STANDARD = [n for n in msgdefs.definitions() if not n.startswith("buvc_msgs/")]
PROJECT = [n for n in msgdefs.definitions() if n.startswith("buvc_msgs/")]
INTS = {
    "int8": (-128, 127),
    "uint8": (0, 255),
    "int16": (-(2**15), 2**15 - 1),
    "uint16": (0, 2**16 - 1),
    "int32": (-(2**31), 2**31 - 1),
    "uint32": (0, 2**32 - 1),
    "int64": (-(2**63), 2**63 - 1),
    "uint64": (0, 2**64 - 1),
    "byte": (0, 255),
    "char": (0, 255),
}
NUMPY = {
    "float32": np.float32,
    "float64": np.float64,
    "bool": np.bool_,
    **{k: getattr(np, k) for k in INTS if k not in ("byte", "char")},
    "byte": np.uint8,
    "char": np.uint8,
}


@pytest.fixture(scope="module", params=sorted(STORES))
def store(request):
    return rosbags_typesys.get_typestore(STORES[request.param])


def _scalar(typ: str, rng: np.random.Generator):
    if typ == "string":
        return "".join(rng.choice(list("abcxyz_/ é"), size=int(rng.integers(0, 9))))
    if typ == "bool":
        return bool(rng.integers(0, 2))
    if typ.startswith("float"):
        return float(rng.integers(-4000, 4000)) / 8.0  # exact in float32 too
    lo, hi = INTS[typ]
    return int(rng.integers(lo, hi, endpoint=True))


def _value(typename: str, rng: np.random.Generator) -> dict:
    """Random field values of ``typename`` as nested dicts and lists."""
    out = {}
    for f in msgdefs.fields(typename):

        def one(f=f):
            return _scalar(f.type, rng) if f.primitive else _value(f.type, rng)

        if f.size is None:
            out[f.name] = one()
        else:
            out[f.name] = [one() for _ in range(f.size if f.size >= 0 else int(rng.integers(0, 4)))]
    return out


def _ours(typename: str, value: dict):
    kwargs = {}
    for f in msgdefs.fields(typename):
        v = value[f.name]
        if not f.primitive:
            v = [_ours(f.type, x) for x in v] if f.size is not None else _ours(f.type, v)
        kwargs[f.name] = v
    return msgdefs.idl_type(typename)(**kwargs)


def _rosbags(store, typename: str, value: dict):
    kwargs = {}
    for f in msgdefs.fields(typename):
        v = value[f.name]
        if f.primitive and f.size is not None and f.type != "string":
            v = np.array(v, dtype=NUMPY[f.type])
        elif not f.primitive:
            v = (
                [_rosbags(store, f.type, x) for x in v]
                if f.size is not None
                else _rosbags(store, f.type, v)
            )
        kwargs[f.name] = v
    return store.types[typename](**kwargs)


def _plain(obj):
    """A decoded message (namespace, struct, numpy array, bytes) as dicts and lists."""
    if isinstance(obj, bytes | bytearray):
        return list(obj)
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, list | tuple):
        return [_plain(x) for x in obj]
    names = (
        getattr(obj, "__dataclass_fields__", None)
        or getattr(obj, "__slots__", None)
        or getattr(obj, "__dict__", None)
    )
    if names is not None:
        return {k: _plain(getattr(obj, k)) for k in names if not k.startswith("_")}
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def _reference_text(store, typename: str) -> str:
    return store.generate_msgdef(typename, ros_version=2)[0]


def _fields_of(text: str, typename: str) -> list[tuple[str, str, int | None]]:
    main = text.split("=" * 80)[0]
    fields, _ = msgdefs.parse(main, typename.split("/")[0])
    return [(f.type, f.name, f.size) for f in fields]


@pytest.mark.parametrize("typename", STANDARD)
def test_definitions_match_ros(store, typename):
    """Field names, types and array sizes are those of ROS 2's definitions, in order."""
    ours = [(f.type, f.name, f.size) for f in msgdefs.fields(typename)]
    assert ours == _fields_of(_reference_text(store, typename), typename)


@pytest.mark.parametrize("typename", STANDARD)
def test_our_bytes_decode_with_ros_definitions(store, typename):
    """Our wire bytes: decoded by mcap-ros2-support, and equal to rosbags' own CDR."""
    rng = np.random.default_rng(zlib.crc32(typename.encode()))
    for _ in range(3):
        value = _value(typename, rng)
        data = _ours(typename, value).serialize()
        decode = mcap_dynamic.generate_dynamic(typename, _reference_text(store, typename))
        assert _plain(decode[typename](data)) == value
        assert bytes(store.serialize_cdr(_rosbags(store, typename, value), typename)) == data


@pytest.mark.parametrize("typename", STANDARD)
def test_ros_bytes_decode_as_ours(store, typename):
    """The reverse: bytes encoded from ROS 2's definitions decode as our structs."""
    rng = np.random.default_rng(zlib.crc32(typename.encode()) + 1)
    encode = mcap_dynamic.serialize_dynamic(typename, _reference_text(store, typename))
    value = _value(typename, rng)
    decoded = msgdefs.idl_type(typename).deserialize(encode[typename](value))
    assert _plain(decoded) == value
    decoded = msgdefs.idl_type(typename).deserialize(
        bytes(store.serialize_cdr(_rosbags(store, typename, value), typename))
    )
    assert _plain(decoded) == value


@pytest.mark.parametrize("typename", STANDARD)
def test_our_mcap_schema_decodes_like_ros(store, typename):
    """The ``ros2msg`` schema text we store in MCAP files decodes as ROS 2's does."""
    value = _value(typename, np.random.default_rng(7))
    data = _ours(typename, value).serialize()
    ours = mcap_dynamic.generate_dynamic(typename, msgdefs.schema_text(typename))[typename]
    ref = mcap_dynamic.generate_dynamic(typename, _reference_text(store, typename))[typename]
    assert _plain(ours(data)) == _plain(ref(data)) == value


def test_dds_type_names_follow_ros():
    assert msgdefs.idl_type("nav_msgs/msg/Odometry").__idl_typename__ == (
        "nav_msgs::msg::dds_::Odometry_"
    )
    assert msgdefs.dds_typename("visualization_msgs/msg/MarkerArray") == (
        "visualization_msgs::msg::dds_::MarkerArray_"
    )


# -- the project's own package buvc_msgs ------------------------------------------------

COMMS = {
    "buvc_msgs/msg/RobotState": "state",
    "buvc_msgs/msg/Pose": "pose",
    "buvc_msgs/msg/Command": "cmd",
    "buvc_msgs/msg/Control": "control",
}


def test_interface_package_lists_every_message():
    pkg = msgdefs.INTERFACE_DIR
    root = ET.parse(pkg / "package.xml").getroot()
    assert root.findtext("name") == "buvc_msgs"
    assert root.findtext("member_of_group") == "rosidl_interface_packages"
    listed = set(re.findall(r'"msg/(\w+)\.msg"', (pkg / "CMakeLists.txt").read_text()))
    assert listed == {p.stem for p in (pkg / "msg").glob("*.msg")}
    assert set(COMMS) <= set(PROJECT)


@pytest.mark.parametrize("typename", sorted(COMMS))
def test_interface_package_matches_the_wire(typename):
    """buvc.comms' DDS bytes decode with the package's .msg (mcap-ros2-support), and back."""
    topic = COMMS[typename]
    comms_idl = messages.idl_types()[topic]
    assert comms_idl.__idl_typename__ == msgdefs.dds_typename(typename)
    rng = np.random.default_rng(3)
    decode = mcap_dynamic.generate_dynamic(typename, msgdefs.schema_text(typename))[typename]
    encode = mcap_dynamic.serialize_dynamic(typename, msgdefs.schema_text(typename))[typename]
    for _ in range(5):
        value = _value(typename, rng)
        if topic == "control":
            value["kind"] = "stop"
        wire = comms_idl(**value).serialize()
        assert _plain(decode(wire)) == value
        assert _ours(typename, value).serialize() == wire
        assert _plain(comms_idl.deserialize(encode(value))) == value
