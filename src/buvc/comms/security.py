"""DDS Security for the runtime: the permissions documents and the Cyclone ``<Security>``.

A team keystore (made by :func:`buvc.comms.keystore.make_keystore`, ``buvc keys``) has
ROS 2's SROS2 layout, so a ROS 2 node can use the same files (``ROS_SECURITY_KEYSTORE=DIR``,
``ROS_SECURITY_ENCLAVE=/buvc/robot_0``; see ``docs/dds.md``). It holds **two
authorities**: the identity CA signs each enclave's certificate (who a participant is),
the permissions CA signs the governance and each enclave's permissions (what it may
publish and read). Cyclone's access-control plugin accepts a permissions document only
if its S/MIME signature verifies against the permissions CA, so a robot, whose
certificate comes from the identity CA, cannot sign permissions of its own. An enclave
holds both CAs' certificates and neither CA's key.

Enclaves are ``world`` (the world, which is also the operator's terminal: the only
identity allowed to publish ``pose`` and ``control``) and ``robot_<i>`` for each robot.

**Who may publish what.** In a secure run each robot has its own topics
(:func:`secure_topic_name`: ``rt/<ns>/robot_<i>/state``, ``.../cmd``, ``.../pose``) and
the permissions say that only ``robot_<i>`` may publish its ``state`` and ``cmd`` and
only ``world`` may publish poses and controls; receivers check that a message's ``id`` is
the one of the topic it came on. A robot's identity therefore cannot speak for another
robot, and a participant without a certificate of the identity CA is not authenticated
at all (the governance allows no unauthenticated participant and encrypts every topic).

Examples
--------
>>> secure_topic_name("cmd", 3)
'rt/buvc/robot_3/cmd'
>>> secure_topic_name("control", None, "team")
'rt/team/control'
"""

from __future__ import annotations

import datetime
import os
from collections.abc import Iterable
from pathlib import Path
from xml.sax.saxutils import escape

from ..errors import BuvcError

#: The enclave of the world (and operator terminal).
WORLD = "world"

#: Largest domain id Cyclone's access-control plugin accepts in governance/permissions.
MAX_SECURE_DOMAIN = 230

#: Years a generated certificate is valid.
VALID_YEARS = 10

#: Where Debian's ``libddsc0debian`` puts the security plugins (relative to libddsc).
_PLUGIN_SUBDIRS = ("", "libddsc0debian")
_PLUGINS = ("dds_security_auth", "dds_security_ac", "dds_security_crypto")


class SecurityError(BuvcError):
    """A keystore is missing, incomplete, or the security plugins are not available."""


def robot_enclave(robot_id: int) -> str:
    """The enclave name of robot ``robot_id``.

    >>> robot_enclave(2)
    'robot_2'
    """
    return f"robot_{int(robot_id)}"


def secure_topic_name(topic: str, robot_id: int | None, namespace: str = "buvc") -> str:
    """The DDS topic of ``topic`` in a secure run: per robot for ``state``/``pose``/``cmd``."""
    ns = namespace.strip("/")
    base = f"rt/{ns}" if ns else "rt"
    if topic == "control" or robot_id is None:
        return f"{base}/{topic}"
    return f"{base}/{robot_enclave(robot_id)}/{topic}"


def governance_xml() -> str:
    """The governance document: authenticated, access-controlled and encrypted everything."""
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_governance.xsd">
  <domain_access_rules>
    <domain_rule>
      <domains><id_range><min>0</min><max>{MAX_SECURE_DOMAIN}</max></id_range></domains>
      <allow_unauthenticated_participants>false</allow_unauthenticated_participants>
      <enable_join_access_control>true</enable_join_access_control>
      <discovery_protection_kind>ENCRYPT</discovery_protection_kind>
      <liveliness_protection_kind>ENCRYPT</liveliness_protection_kind>
      <rtps_protection_kind>ENCRYPT</rtps_protection_kind>
      <topic_access_rules>
        <topic_rule>
          <topic_expression>*</topic_expression>
          <enable_discovery_protection>true</enable_discovery_protection>
          <enable_liveliness_protection>true</enable_liveliness_protection>
          <enable_read_access_control>true</enable_read_access_control>
          <enable_write_access_control>true</enable_write_access_control>
          <metadata_protection_kind>ENCRYPT</metadata_protection_kind>
          <data_protection_kind>ENCRYPT</data_protection_kind>
        </topic_rule>
      </topic_access_rules>
    </domain_rule>
  </domain_access_rules>
</dds>
"""


def _topics_xml(names: Iterable[str]) -> str:
    return "".join(f"<topic>{escape(t)}</topic>" for t in names)


#: The services every rclcpp node offers (``~/<name>``): its parameters and, from Iron
#: on, its type descriptions. rmw_cyclonedds names their DDS topics
#: ``rq/<node>/<name>Request`` and ``rr/<node>/<name>Reply``.
NODE_SERVICES = (
    "describe_parameters",
    "get_parameter_types",
    "get_parameters",
    "list_parameters",
    "set_parameters",
    "set_parameters_atomically",
    "get_type_description",
)


def ros_node_topics(ros_namespace: str) -> tuple[list[str], list[str]]:
    """``(publish, subscribe)`` DDS topics a ROS 2 node in ``ros_namespace`` needs to start.

    As SROS2's node profile (logging, time, parameters) grants them, with
    ``ros_discovery_info`` (rmw_cyclonedds's graph topic, no ``rt/`` prefix) both ways: a
    node serves and may call its own services, publishes ``/rosout``, publishes and reads
    ``/parameter_events`` and reads ``/clock``. ``ros_namespace`` ``""`` is the root
    namespace of the world's terminal, where any node name is granted and ``/rosout`` is
    also read (the operator's console of every node's log); otherwise the services of
    any node under ``/<ros_namespace>/``.

    >>> pub, sub = ros_node_topics("tb3_0")
    >>> "rt/rosout" in pub and "rt/rosout" not in sub
    True
    >>> "rq/tb3_0/*/get_parametersRequest" in pub and "ros_discovery_info" in sub
    True
    """
    node = f"{ros_namespace}/*" if ros_namespace else "*"
    services = [f"rq/{node}/{s}Request" for s in NODE_SERVICES]
    services += [f"rr/{node}/{s}Reply" for s in NODE_SERVICES]
    both = ["ros_discovery_info", "rt/parameter_events", *services]
    console = [] if ros_namespace else ["rt/rosout"]
    return [*both, "rt/rosout"], [*both, "rt/clock", *console]


def _rules(enclave: str, ros_namespace: str | None = None) -> tuple[list[str], list[str]]:
    """``(publish, subscribe)`` topic patterns of an enclave (any namespace: ``*``).

    The world is also ``buvc ros``, the terminal of ROS 2 robots: it reads every robot's
    ``odom`` and ``amcl_pose``, sends ``cmd_vel`` and publishes its views. A robot given
    a ROS namespace is everything buvc runs on that robot: its drivers (``buvc
    turtlebot``: publish ``odom`` and ``amcl_pose``, read ``cmd_vel``) and its own agent
    (``buvc agent --ros``: read ``odom`` and ``amcl_pose``, publish ``cmd_vel``, besides
    its ``state``), so it may publish and read those three topics of that namespace, and
    the watchdog's relay ``<ns>/buvc/cmd_vel`` (the agent writes it, ``buvc watchdog``
    reads it), and nothing of another namespace. The world may write every robot's
    ``cmd_vel`` and relay (``rt/*/cmd_vel`` matches both: Cyclone's ``*`` spans ``/``) and
    read them (to see who else writes there). With a ROS namespace (``""`` for the world) an enclave
    also gets what a ROS 2 node needs to start (:func:`ros_node_topics`).
    """
    node: tuple[list[str], list[str]] = (
        ([], []) if ros_namespace is None else ros_node_topics(ros_namespace)
    )
    if enclave == WORLD:
        return (
            [
                "rt/*/robot_*/pose",
                "rt/*/control",
                "rt/*/cmd_vel",
                "rt/buvc/cells",
                "rt/buvc/poses",
                "rt/buvc/map",
                *node[0],
            ],
            [
                "rt/*/robot_*/cmd",
                "rt/*/robot_*/state",
                "rt/*/control",
                "rt/*/odom",
                "rt/*/amcl_pose",
                "rt/*/cmd_vel",
                *node[1],
            ],
        )
    ros = (
        []
        if not ros_namespace
        # buvc/cmd_vel: the relay its `buvc watchdog` reads
        else [f"rt/{ros_namespace}/{t}" for t in ("odom", "amcl_pose", "cmd_vel", "buvc/cmd_vel")]
    )
    return (
        [f"rt/*/{enclave}/state", f"rt/*/{enclave}/cmd", *ros, *node[0]],
        ["rt/*/robot_*/state", f"rt/*/{enclave}/pose", "rt/*/control", *ros, *node[1]],
    )


def permissions_xml(enclave: str, ros_namespace: str | None = None) -> str:
    """The permissions document of one enclave (subject ``CN=/buvc/<enclave>``), with the
    ROS 2 topics of ``ros_namespace`` (:func:`_rules`)."""
    pub, sub = _rules(enclave, ros_namespace)
    start = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%dT%H:%M:%S")
    end = (
        datetime.datetime.now(datetime.UTC) + datetime.timedelta(days=365 * VALID_YEARS)
    ).strftime("%Y-%m-%dT%H:%M:%S")
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<dds xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance"
     xsi:noNamespaceSchemaLocation="http://www.omg.org/spec/DDS-SECURITY/20170901/omg_shared_ca_permissions.xsd">
  <permissions>
    <grant name="/buvc/{enclave}">
      <subject_name>CN=/buvc/{enclave}</subject_name>
      <validity><not_before>{start}</not_before><not_after>{end}</not_after></validity>
      <allow_rule>
        <domains><id_range><min>0</min><max>{MAX_SECURE_DOMAIN}</max></id_range></domains>
        <publish><topics>{_topics_xml(pub)}</topics></publish>
        <subscribe><topics>{_topics_xml(sub)}</topics></subscribe>
      </allow_rule>
      <default>DENY</default>
    </grant>
  </permissions>
</dds>
"""


def grants(permissions: str) -> frozenset[str]:
    """What a permissions document allows, as ``"publish <topic>"``/``"subscribe <topic>"``.

    Raises
    ------
    SecurityError
        If ``permissions`` is not XML.

    >>> sorted(grants(permissions_xml("robot_1")))[:2]
    ['publish rt/*/robot_1/cmd', 'publish rt/*/robot_1/state']
    """
    import xml.etree.ElementTree as ET

    try:
        root = ET.fromstring(permissions)
    except ET.ParseError as e:
        raise SecurityError(f"a permissions document is not XML: {e}") from None
    return frozenset(
        f"{kind} {(t.text or '').strip()}"
        for kind in ("publish", "subscribe")
        for t in root.iterfind(f".//allow_rule/{kind}/topics/topic")
    )


def enclave_dir(keystore: str | os.PathLike[str], enclave: str) -> Path:
    """The folder of ``enclave`` in ``keystore``, checked to hold every file Cyclone needs
    and to come from a keystore with two authorities.

    Raises
    ------
    SecurityError
        If a file is missing, or the enclave's identity CA is its permissions CA (a
        keystore of the earlier ``buvc keys``, where a robot's key could sign permissions
        that the team accepted).
    """
    d = Path(keystore) / "enclaves" / "buvc" / enclave
    need = (
        "cert.pem",
        "key.pem",
        "identity_ca.cert.pem",
        "permissions_ca.cert.pem",
        "governance.p7s",
        "permissions.p7s",
    )
    missing = [n for n in need if not (d / n).is_file()]
    if missing:
        raise SecurityError(
            f"--secure {keystore}: enclave {enclave!r} lacks {', '.join(missing)}"
            f" (make the keystore with `buvc keys {keystore} --robots N`, --force to remake"
            " an existing one, and copy each robot its enclave)"
        )
    identity = (d / "identity_ca.cert.pem").read_bytes().strip()
    if identity == (d / "permissions_ca.cert.pem").read_bytes().strip():
        raise SecurityError(f"--secure {keystore}: {ONE_CA_REFUSAL.format(keys=keystore)}")
    return d


#: Why a keystore with one CA for identities and permissions is refused, and the remedy.
ONE_CA_REFUSAL = (
    "made by an earlier `buvc keys`, with one CA for identities and permissions (a robot's "
    "key can sign permissions the team accepts); remake it with `buvc keys {keys} "
    "--robots N --force` (and --ros as before) and copy each enclave to its robot again"
)


def plugin_dir() -> Path:
    """The folder holding Cyclone's security plugins for the loaded ``libddsc``.

    ``$BUVC_DDS_SECURITY_LIBS`` overrides the search. The PyPI wheel of ``cyclonedds``
    has no plugins; Debian's ``libddsc0debian`` has them in ``<libdir>/libddsc0debian``.

    Raises
    ------
    SecurityError
        If no folder with the three plugins is found.
    """
    env = os.environ.get("BUVC_DDS_SECURITY_LIBS")
    candidates: list[Path] = [Path(env)] if env else []
    try:
        from cyclonedds import __library__

        lib = Path(__library__.library_path).resolve().parent
        candidates += [lib / sub for sub in _PLUGIN_SUBDIRS]
    except (ImportError, AttributeError):
        pass
    for d in candidates:
        if all((d / f"lib{p}.so").is_file() for p in _PLUGINS):
            return d
    raise SecurityError(
        "DDS Security needs Cyclone DDS's security plugins (libdds_security_auth/ac/crypto), "
        "which the PyPI cyclonedds wheel lacks: install Debian's cyclonedds-dev and "
        "libddsc0debian and build the binding against them (docs/dds.md, 'DDS Security')"
    )


def security_xml(keystore: str | os.PathLike[str], enclave: str) -> str:
    """The ``<Security>`` element of a Cyclone configuration for ``enclave``."""
    d = enclave_dir(keystore, enclave).resolve()
    libs = plugin_dir()

    def uri(name: str) -> str:
        return "file:" + escape(str(d / name))

    def lib(name: str, init: str) -> str:
        return (
            f'<Library path="{escape(str(libs / f"lib{name}.so"))}" '
            f'initFunction="init_{init}" finalizeFunction="finalize_{init}"/>'
        )

    return f"""<Security>
      <Authentication>
        {lib("dds_security_auth", "authentication")}
        <IdentityCA>{uri("identity_ca.cert.pem")}</IdentityCA>
        <IdentityCertificate>{uri("cert.pem")}</IdentityCertificate>
        <PrivateKey>{uri("key.pem")}</PrivateKey>
      </Authentication>
      <AccessControl>
        {lib("dds_security_ac", "access_control")}
        <PermissionsCA>{uri("permissions_ca.cert.pem")}</PermissionsCA>
        <Governance>{uri("governance.p7s")}</Governance>
        <Permissions>{uri("permissions.p7s")}</Permissions>
      </AccessControl>
      <Cryptographic>
        {lib("dds_security_crypto", "crypto")}
      </Cryptographic>
    </Security>"""


def with_security(config_text: str, keystore: str | os.PathLike[str], enclave: str) -> str:
    """A Cyclone configuration text with the ``<Security>`` of ``enclave`` in its domain.

    Raises
    ------
    SecurityError
        If ``config_text`` has no ``</Domain>`` or the keystore is incomplete.
    """
    end = config_text.rfind("</Domain>")
    if end < 0:
        raise SecurityError("the Cyclone configuration has no <Domain> element to secure")
    return config_text[:end] + security_xml(keystore, enclave) + "\n  " + config_text[end:]
