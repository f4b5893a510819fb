"""DDS Security for the runtime: a team keystore and the Cyclone ``<Security>`` settings.

The keystore follows the layout of ROS 2's SROS2 (``ros2 security create_keystore``),
so a ROS 2 node can use the same files (``ROS_SECURITY_KEYSTORE=DIR``,
``ROS_SECURITY_ENCLAVE=/buvc/robot_0``; see ``docs/dds.md``)::

    DIR/public/ca.cert.pem                 the team CA (identity CA = permissions CA;
                                           also as identity_ca/permissions_ca.cert.pem)
    DIR/private/ca.key.pem                 its key (keep it off the robots)
    DIR/enclaves/governance.p7s (+ .xml)   the signed governance
    DIR/enclaves/buvc/<name>/cert.pem      the enclave's X.509 identity, signed by the CA
    DIR/enclaves/buvc/<name>/key.pem       its private key
    DIR/enclaves/buvc/<name>/governance.p7s, permissions.p7s (+ .xml)   signed by the CA
    DIR/enclaves/buvc/<name>/identity_ca.cert.pem, permissions_ca.cert.pem

Enclaves are ``world`` (the world, which is also the operator's terminal: the only
identity allowed to publish ``pose`` and ``control``) and ``robot_<i>`` for each robot.

**Who may publish what.** In a secure run each robot has its own topics
(:func:`secure_topic_name`: ``rt/<ns>/robot_<i>/state``, ``.../cmd``, ``.../pose``) and
the permissions say that only ``robot_<i>`` may publish its ``state`` and ``cmd`` and
only ``world`` may publish poses and controls; receivers check that a message's ``id`` is
the one of the topic it came on. A robot's identity therefore cannot speak for another
robot, and a participant without a certificate of the team CA is not authenticated at
all (the governance allows no unauthenticated participant and encrypts every topic).

Everything cryptographic is done by the ``cryptography`` package (EC P-256 keys, X.509,
S/MIME signatures as SROS2 makes them); nothing here implements crypto itself.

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
from collections.abc import Iterable, Sequence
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


def _subject(name: str):
    from cryptography import x509
    from cryptography.x509.oid import NameOID

    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)])


def _subject_dn(name: str) -> str:
    # The DN as written in the permissions document (RFC 4514, as SROS2 writes it).
    return f"CN={name}"


def _cert(subject: str, key, issuer: str, issuer_key, *, ca: bool):
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes

    now = datetime.datetime.now(datetime.UTC) - datetime.timedelta(days=1)
    builder = (
        x509.CertificateBuilder()
        .subject_name(_subject(subject))
        .issuer_name(_subject(issuer))
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(now)
        .not_valid_after(now + datetime.timedelta(days=365 * VALID_YEARS))
        .add_extension(x509.BasicConstraints(ca=ca, path_length=None), critical=True)
    )
    return builder.sign(issuer_key, hashes.SHA256())


def _pem(obj) -> bytes:
    from cryptography.hazmat.primitives import serialization

    if hasattr(obj, "private_bytes"):
        return obj.private_bytes(
            serialization.Encoding.PEM,
            serialization.PrivateFormat.PKCS8,
            serialization.NoEncryption(),
        )
    return obj.public_bytes(serialization.Encoding.PEM)


def _sign(text: str, cert, key) -> bytes:
    """An S/MIME (PKCS#7, text mode, detached) signature of ``text`` by the CA."""
    from cryptography.hazmat.primitives import hashes, serialization
    from cryptography.hazmat.primitives.serialization import pkcs7

    return (
        pkcs7.PKCS7SignatureBuilder()
        .set_data(text.encode())
        .add_signer(cert, key, hashes.SHA256())
        .sign(
            serialization.Encoding.SMIME,
            [pkcs7.PKCS7Options.Text, pkcs7.PKCS7Options.DetachedSignature],
        )
    )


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


def _rules(enclave: str, ros_namespace: str | None = None) -> tuple[list[str], list[str]]:
    """``(publish, subscribe)`` topic patterns of an enclave (any namespace: ``*``).

    The world is also ``buvc ros``, the terminal of ROS 2 robots: it reads every robot's
    ``odom`` and ``amcl_pose``, sends ``cmd_vel`` and publishes its views. A robot given
    a ROS namespace is everything buvc runs on that robot: its drivers (``buvc
    turtlebot``: publish ``odom`` and ``amcl_pose``, read ``cmd_vel``) and its own agent
    (``buvc agent --ros``: read ``odom`` and ``amcl_pose``, publish ``cmd_vel``, besides
    its ``state``), so it may publish and read those three topics of that namespace, and
    nothing of another namespace.
    """
    if enclave == WORLD:
        return (
            [
                "rt/*/robot_*/pose",
                "rt/*/control",
                "rt/*/cmd_vel",
                "rt/buvc/cells",
                "rt/buvc/poses",
                "rt/buvc/map",
            ],
            [
                "rt/*/robot_*/cmd",
                "rt/*/robot_*/state",
                "rt/*/control",
                "rt/*/odom",
                "rt/*/amcl_pose",
            ],
        )
    ros = (
        []
        if ros_namespace is None
        # buvc/cmd_vel: the relay its `buvc watchdog` reads (the world's rt/*/cmd_vel
        # pattern already covers it: fnmatch's * matches '/')
        else [f"rt/{ros_namespace}/{t}" for t in ("odom", "amcl_pose", "cmd_vel", "buvc/cmd_vel")]
    )
    return (
        [f"rt/*/{enclave}/state", f"rt/*/{enclave}/cmd", *ros],
        ["rt/*/robot_*/state", f"rt/*/{enclave}/pose", "rt/*/control", *ros],
    )


def permissions_xml(enclave: str, ros_namespace: str | None = None) -> str:
    """The permissions document of one enclave (subject ``CN=/buvc/<enclave>``), with the
    ROS 2 topics of ``ros_namespace`` for a robot (:func:`_rules`)."""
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
      <subject_name>{_subject_dn("/buvc/" + enclave)}</subject_name>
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


def make_keystore(
    directory: str | os.PathLike[str],
    robots: int,
    ca_name: str = "buvc team CA",
    *,
    ros_namespaces: Sequence[str] = (),
) -> list[str]:
    """Create a team CA, the ``world`` identity and ``robots`` robot identities.

    Returns the enclave names. An existing CA in ``directory`` is reused (so robots can
    be added later); existing enclaves are overwritten. ``ros_namespaces`` (one per
    robot, or none) are the robots' ROS 2 namespaces for ``buvc ros --secure``.

    Raises
    ------
    SecurityError
        If ``robots`` is not an integer >= 1, or the namespaces are not one per robot.
    """
    from cryptography import x509
    from cryptography.hazmat.primitives import serialization
    from cryptography.hazmat.primitives.asymmetric import ec

    if isinstance(robots, bool) or int(robots) != robots or robots < 1:
        raise SecurityError(f"keys: --robots must be an integer >= 1, got {robots!r}")
    if ros_namespaces and len(ros_namespaces) != robots:
        raise SecurityError(f"keys: --ros: {len(ros_namespaces)} namespaces for {robots} robots")
    root = Path(directory)
    (root / "public").mkdir(parents=True, exist_ok=True)
    (root / "private").mkdir(parents=True, exist_ok=True)
    ca_cert_path, ca_key_path = root / "public/ca.cert.pem", root / "private/ca.key.pem"
    if ca_cert_path.is_file() and ca_key_path.is_file():
        ca_cert = x509.load_pem_x509_certificate(ca_cert_path.read_bytes())
        ca_key = serialization.load_pem_private_key(ca_key_path.read_bytes(), None)
    else:
        ca_key = ec.generate_private_key(ec.SECP256R1())
        ca_cert = _cert(ca_name, ca_key, ca_name, ca_key, ca=True)
        _write(ca_key_path, _pem(ca_key), private=True)
        _write(ca_cert_path, _pem(ca_cert))
    for link in ("identity_ca", "permissions_ca"):  # SROS2's names for the same CA
        _write(root / "public" / f"{link}.cert.pem", _pem(ca_cert))
        _write(root / "private" / f"{link}.key.pem", _pem(ca_key), private=True)
    governance = governance_xml()
    signed_gov = _sign(governance, ca_cert, ca_key)
    (root / "enclaves").mkdir(exist_ok=True)
    _write(root / "enclaves/governance.xml", governance.encode())
    _write(root / "enclaves/governance.p7s", signed_gov)
    names = [WORLD, *(robot_enclave(i) for i in range(int(robots)))]
    spaces: list[str | None] = [None]  # the world's
    spaces += list(ros_namespaces) if ros_namespaces else [None] * int(robots)
    for name, ros_namespace in zip(names, spaces, strict=True):
        d = root / "enclaves" / "buvc" / name
        d.mkdir(parents=True, exist_ok=True)
        key = ec.generate_private_key(ec.SECP256R1())
        cert = _cert("/buvc/" + name, key, ca_name, ca_key, ca=False)
        _write(d / "key.pem", _pem(key), private=True)
        _write(d / "cert.pem", _pem(cert))
        for link in ("identity_ca.cert.pem", "permissions_ca.cert.pem"):
            _write(d / link, _pem(ca_cert))
        _write(d / "governance.p7s", signed_gov)
        perms = permissions_xml(name, ros_namespace)
        _write(d / "permissions.xml", perms.encode())
        _write(d / "permissions.p7s", _sign(perms, ca_cert, ca_key))
    return names


def _write(path: Path, data: bytes, private: bool = False) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    if private:
        tmp.chmod(0o600)
    tmp.replace(path)


def enclave_dir(keystore: str | os.PathLike[str], enclave: str) -> Path:
    """The folder of ``enclave`` in ``keystore``, checked to hold every file Cyclone needs.

    Raises
    ------
    SecurityError
        If a file is missing.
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
            f" (make the keystore with `buvc keys {keystore} --robots N`)"
        )
    return d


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
