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
USED = sorted(set(msgdefs.used_types("jazzy")) | set(msgdefs.used_types("humble")))
STANDARD = [n for n in USED if not n.startswith("buvc_msgs/")]
PROJECT = [n for n in USED if n.startswith("buvc_msgs/")]
#: Hashes printed by ``ros2 topic info --verbose`` on Jazzy (docs.ros.org's turtlesim
#: tutorial and others): rosidl's own, not rosbags'.
JAZZY_HASHES = {
    "geometry_msgs/msg/Twist": (
        "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a"
    ),
    "std_msgs/msg/String": (
        "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18"
    ),
}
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
    # rosidl maps char to uint8; mcap-ros2-support decodes it as int8: values both read alike
    "char": (0, 127),
}
NUMPY = {
    "float32": np.float32,
    "float64": np.float64,
    "bool": np.bool_,
    **{k: getattr(np, k) for k in INTS if k not in ("byte", "char")},
    "byte": np.uint8,
    "char": np.uint8,
}


class Ref:
    """A distro's reference type store: rosbags' own, with buvc_msgs registered from the
    interface package's .msg files here (not through buvc.ros2.msgdefs)."""

    def __init__(self, distro: str) -> None:
        self.distro = distro
        self.store = rosbags_typesys.get_typestore(STORES[distro])
        types = {}
        for path in sorted((msgdefs.INTERFACE_DIR / "msg").glob("*.msg")):
            types.update(
                rosbags_typesys.get_types_from_msg(path.read_text(), f"buvc_msgs/msg/{path.stem}")
            )
        self.store.register(types)


@pytest.fixture(scope="module", params=sorted(STORES))
def ref(request):
    return Ref(request.param)


def _scalar(f, rng: np.random.Generator):
    typ = f.type
    if typ == "string":
        n = int(rng.integers(0, min(9, f.bound or 9)))
        return "".join(rng.choice(list("abcxyz_/ é"), size=n))
    if typ == "bool":
        return bool(rng.integers(0, 2))
    if typ.startswith("float"):
        return float(rng.integers(-4000, 4000)) / 8.0  # exact in float32 too
    lo, hi = INTS[typ]
    return int(rng.integers(lo, hi, endpoint=True))


def _value(typename: str, rng: np.random.Generator, distro: str = "jazzy") -> dict:
    """Random field values of ``typename`` as nested dicts and lists."""
    out = {}
    for f in msgdefs.fields(typename, distro):

        def one(f=f):
            return _scalar(f, rng) if f.primitive else _value(f.type, rng, distro)

        if f.size is None:
            out[f.name] = one()
        else:
            out[f.name] = [one() for _ in range(f.size if f.size >= 0 else int(rng.integers(0, 4)))]
    return out


def _ours(typename: str, value: dict, distro: str = "jazzy"):
    kwargs = {}
    for f in msgdefs.fields(typename, distro):
        v = value[f.name]
        if not f.primitive:
            v = (
                [_ours(f.type, x, distro) for x in v]
                if f.size is not None
                else _ours(f.type, v, distro)
            )
        kwargs[f.name] = v
    return msgdefs.idl_type(typename, distro)(**kwargs)


def _rosbags(ref: Ref, typename: str, value: dict):
    kwargs = {}
    for f in msgdefs.fields(typename, ref.distro):
        v = value[f.name]
        if f.primitive and f.size is not None and f.type != "string":
            v = np.array(v, dtype=NUMPY[f.type])
        elif not f.primitive:
            v = (
                [_rosbags(ref, f.type, x) for x in v]
                if f.size is not None
                else _rosbags(ref, f.type, v)
            )
        kwargs[f.name] = v
    return ref.store.types[typename](**kwargs)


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


def _reference_text(ref: Ref, typename: str) -> str:
    return ref.store.generate_msgdef(typename, ros_version=2)[0]


@pytest.mark.parametrize("typename", USED)
def test_structs_have_the_fields_of_ros(ref, typename):
    """Our struct's fields: the names, in order, of the distro's definition; fixed arrays
    of its length (``Gid``: 16 bytes on Jazzy, 24 on Humble)."""
    struct = msgdefs.idl_type(typename, ref.distro)
    reference = ref.store.fielddefs[typename][1]
    assert list(struct.__annotations__) == [name for name, _ in reference]
    zero = struct()
    for name, (kind, arg) in reference:
        if kind == 3:  # Nodetype.ARRAY
            assert len(getattr(zero, name)) == arg[1]
    if typename == "rmw_dds_common/msg/Gid":
        assert len(zero.data) == {"jazzy": 16, "humble": 24}[ref.distro]
    assert struct.__idl_typename__ == msgdefs.dds_typename(typename)


@pytest.mark.parametrize("typename", USED)
def test_type_hashes_are_rosidls(ref, typename):
    """RIHS01 of every type used, both distros: rosbags' hash of its own store (buvc_msgs
    registered here from the .msg files); two checked against a real Jazzy's output."""
    ours = msgdefs.type_hash(typename, ref.distro)
    assert ours == ref.store.hash_rihs01(typename)
    assert re.fullmatch(r"RIHS01_[0-9a-f]{64}", ours)


def test_type_hashes_known_from_jazzy():
    for typename, expected in JAZZY_HASHES.items():
        assert msgdefs.type_hash(typename, "jazzy") == expected
    # Gid differs between the distros, so its hash does; Marker only by a constant
    # (ARROW_STRIP, Jazzy), which the hash leaves out
    gid, marker = "rmw_dds_common/msg/Gid", "visualization_msgs/msg/Marker"
    assert msgdefs.type_hash(gid, "jazzy") != msgdefs.type_hash(gid, "humble")
    assert msgdefs.type_hash(marker, "jazzy") == msgdefs.type_hash(marker, "humble")
    assert msgdefs.schema_text(marker, "jazzy") != msgdefs.schema_text(marker, "humble")


@pytest.mark.parametrize("typename", STANDARD)
def test_our_bytes_decode_with_ros_definitions(ref, typename):
    """Our wire bytes: decoded by mcap-ros2-support, and equal to rosbags' own CDR."""
    rng = np.random.default_rng(zlib.crc32(typename.encode()))
    decode = mcap_dynamic.generate_dynamic(typename, _reference_text(ref, typename))
    for _ in range(3):
        value = _value(typename, rng, ref.distro)
        data = _ours(typename, value, ref.distro).serialize()
        assert _plain(decode[typename](data)) == value
        assert bytes(ref.store.serialize_cdr(_rosbags(ref, typename, value), typename)) == data


@pytest.mark.parametrize("typename", STANDARD)
def test_ros_bytes_decode_as_ours(ref, typename):
    """The reverse: bytes encoded from ROS 2's definitions decode as our structs."""
    rng = np.random.default_rng(zlib.crc32(typename.encode()) + 1)
    encode = mcap_dynamic.serialize_dynamic(typename, _reference_text(ref, typename))
    value = _value(typename, rng, ref.distro)
    struct = msgdefs.idl_type(typename, ref.distro)
    assert _plain(struct.deserialize(encode[typename](value))) == value
    raw = bytes(ref.store.serialize_cdr(_rosbags(ref, typename, value), typename))
    assert _plain(struct.deserialize(raw)) == value


@pytest.mark.parametrize("typename", USED)
def test_our_mcap_schema_decodes_like_ros(ref, typename):
    """The ``ros2msg`` schema text we store in MCAP files decodes as ROS 2's does."""
    value = _value(typename, np.random.default_rng(7), ref.distro)
    data = _ours(typename, value, ref.distro).serialize()
    schema = msgdefs.schema_text(typename, ref.distro)
    ours = mcap_dynamic.generate_dynamic(typename, schema)[typename]
    theirs = mcap_dynamic.generate_dynamic(typename, _reference_text(ref, typename))[typename]
    assert _plain(ours(data)) == _plain(theirs(data)) == value
    if not typename.startswith("buvc_msgs/"):
        assert schema == _reference_text(ref, typename)


def test_dds_type_names_follow_ros():
    assert msgdefs.idl_type("nav_msgs/msg/Odometry").__idl_typename__ == (
        "nav_msgs::msg::dds_::Odometry_"
    )
    assert msgdefs.dds_typename("visualization_msgs/msg/MarkerArray") == (
        "visualization_msgs::msg::dds_::MarkerArray_"
    )
    # a type alike in both distros has one struct; Gid has one per distro
    assert msgdefs.idl_type("nav_msgs/msg/Odometry", "humble") is msgdefs.idl_type(
        "nav_msgs/msg/Odometry"
    )
    gid = "rmw_dds_common/msg/Gid"
    assert msgdefs.idl_type(gid, "humble") is not msgdefs.idl_type(gid, "jazzy")
    assert msgdefs.idl_type("geometry_msgs/msg/Quaternion")().w == 1.0  # the .msg default


def test_unknown_types_and_distros_are_one_error():
    with pytest.raises(msgdefs.MessageDefinitionError, match="unknown message type"):
        msgdefs.idl_type("nav_msgs/msg/Nope")
    with pytest.raises(msgdefs.MessageDefinitionError, match="unknown ROS 2 distro"):
        msgdefs.type_hash("nav_msgs/msg/Odometry", "rolling")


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
