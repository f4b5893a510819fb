"""A team's DDS Security keystore: two authorities, one enclave per participant.

The layout is SROS2's (``ros2 security create_keystore``, whose ``create_enclave`` signs
certificates with the identity CA and permissions with the permissions CA)::

    DIR/public/identity_ca.cert.pem       the identity CA: signs the enclaves' certificates
    DIR/public/permissions_ca.cert.pem    the permissions CA: signs governance, permissions
    DIR/private/identity_ca.key.pem       their keys: keep them on the operator's machine
    DIR/private/permissions_ca.key.pem
    DIR/enclaves/governance.p7s (+ .xml)  the governance, signed by the permissions CA
    DIR/enclaves/buvc/<name>/cert.pem     the enclave's identity (identity CA)
    DIR/enclaves/buvc/<name>/key.pem      its private key
    DIR/enclaves/buvc/<name>/identity_ca.cert.pem, permissions_ca.cert.pem (certificates only)
    DIR/enclaves/buvc/<name>/governance.p7s, permissions.p7s (+ permissions.xml)

Why two: Cyclone DDS 0.10.2's access-control plugin checks a permissions document by
verifying its S/MIME signature against the permissions CA *as a chain*, so with one CA
for both a robot's own certificate and key make a signature it accepts, and a robot could
grant itself every topic. Enclave certificates also carry key usage for authentication
only (``digitalSignature``; extended usage client and server authentication, not e-mail
protection), so even a verifier that trusts their issuer refuses them as S/MIME signers.

Everything cryptographic is done by the ``cryptography`` package (EC P-256 keys, X.509,
S/MIME signatures as SROS2 makes them); nothing here implements crypto itself.
"""

from __future__ import annotations

import datetime
import os
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from .security import (
    VALID_YEARS,
    WORLD,
    SecurityError,
    governance_xml,
    grants,
    permissions_xml,
    robot_enclave,
)

if TYPE_CHECKING:
    from cryptography import x509
    from cryptography.hazmat.primitives.asymmetric import ec
    from cryptography.hazmat.primitives.asymmetric.types import (
        CertificateIssuerPrivateKeyTypes,
        PrivateKeyTypes,
    )

__all__ = [
    "KeystoreExists",
    "certificate",
    "keystore_changes",
    "make_keystore",
    "pem",
    "smime_sign",
]

#: The common names of the two authorities.
IDENTITY_CA, PERMISSIONS_CA = "buvc identity CA", "buvc permissions CA"

#: What a rerun shows of the topics an enclave would gain or lose.
_SHOWN = 3


class KeystoreExists(SecurityError):
    """``buvc keys`` would change an existing keystore and ``force`` was not given."""


def _name(common_name: str) -> x509.Name:
    from cryptography import x509
    from cryptography.x509.oid import NameOID

    return x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, common_name)])


def certificate(
    subject: str,
    key: CertificateIssuerPrivateKeyTypes,
    issuer: str,
    issuer_key: CertificateIssuerPrivateKeyTypes,
    *,
    kind: str,
    not_before: datetime.datetime | None = None,
    not_after: datetime.datetime | None = None,
) -> x509.Certificate:
    """An X.509 certificate of ``kind`` ``"identity_ca"``, ``"permissions_ca"`` or
    ``"enclave"`` (key usage for authentication only), valid for :data:`VALID_YEARS`
    from a day ago unless ``not_before``/``not_after`` say otherwise."""
    from cryptography import x509
    from cryptography.hazmat.primitives import hashes
    from cryptography.x509.oid import ExtendedKeyUsageOID

    start = not_before or datetime.datetime.now(datetime.UTC) - datetime.timedelta(days=1)
    end = not_after or start + datetime.timedelta(days=365 * VALID_YEARS)
    ca = kind != "enclave"
    usage = dict.fromkeys(
        (
            "digital_signature",
            "content_commitment",
            "key_encipherment",
            "data_encipherment",
            "key_agreement",
            "key_cert_sign",
            "crl_sign",
            "encipher_only",
            "decipher_only",
        ),
        False,
    )
    # A CA signs certificates (a self-signed one at least its own: OpenSSL wants
    # keyCertSign for that); the permissions CA also signs S/MIME documents.
    usage.update(
        digital_signature=kind != "identity_ca", key_cert_sign=ca, crl_sign=kind == "identity_ca"
    )
    builder = (
        x509.CertificateBuilder()
        .subject_name(_name(subject))
        .issuer_name(_name(issuer))
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(start)
        .not_valid_after(end)
        .add_extension(x509.BasicConstraints(ca=ca, path_length=0 if ca else None), True)
        .add_extension(x509.KeyUsage(**usage), critical=True)
        .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), False)
        .add_extension(
            x509.AuthorityKeyIdentifier.from_issuer_public_key(issuer_key.public_key()), False
        )
    )
    if not ca:
        eku = [ExtendedKeyUsageOID.CLIENT_AUTH, ExtendedKeyUsageOID.SERVER_AUTH]
        builder = builder.add_extension(x509.ExtendedKeyUsage(eku), critical=False)
    return builder.sign(issuer_key, hashes.SHA256())


def pem(obj: x509.Certificate | PrivateKeyTypes) -> bytes:
    """PEM bytes of a certificate or (unencrypted PKCS#8) private key."""
    from cryptography import x509
    from cryptography.hazmat.primitives import serialization

    if isinstance(obj, x509.Certificate):
        return obj.public_bytes(serialization.Encoding.PEM)
    return obj.private_bytes(
        serialization.Encoding.PEM,
        serialization.PrivateFormat.PKCS8,
        serialization.NoEncryption(),
    )


def smime_sign(text: str, cert: x509.Certificate, key: ec.EllipticCurvePrivateKey) -> bytes:
    """An S/MIME (PKCS#7, text mode, detached) signature of ``text`` by ``cert``'s key."""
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


def _write(path: Path, data: bytes, private: bool = False) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_bytes(data)
    if private:
        tmp.chmod(0o600)
    tmp.replace(path)


def _plan(robots: int, ros_namespaces: Sequence[str]) -> dict[str, str | None]:
    """Each enclave's ROS namespace (``None``: no ROS grants; ``""``: the world's root)."""
    if isinstance(robots, bool) or int(robots) != robots or robots < 1:
        raise SecurityError(f"keys: --robots must be an integer >= 1, got {robots!r}")
    if ros_namespaces and len(ros_namespaces) != robots:
        raise SecurityError(f"keys: --ros: {len(ros_namespaces)} namespaces for {robots} robots")
    plan: dict[str, str | None] = {WORLD: "" if ros_namespaces else None}
    for i in range(int(robots)):
        plan[robot_enclave(i)] = ros_namespaces[i] if ros_namespaces else None
    return plan


def _layout(root: Path) -> str:
    """``"none"`` (no keystore), ``"one-ca"`` (the earlier ``buvc keys``) or ``"two-ca"``."""
    pub = root / "public"
    ident, perm = pub / "identity_ca.cert.pem", pub / "permissions_ca.cert.pem"
    if ident.is_file() and perm.is_file():
        same = ident.read_bytes().strip() == perm.read_bytes().strip()
        return "one-ca" if same else "two-ca"
    if (pub / "ca.cert.pem").exists() or (root / "enclaves").exists() or ident.exists():
        return "one-ca"
    return "none"


def _listing(what: str, lost_or_gained: set[str]) -> str:
    # the topics of the application first, then the ROS 2 node's (rq/, rr/, rosout ...)
    node = ("ros_discovery_info", "rq/", "rr/", "rt/rosout", "rt/parameter_events", "rt/clock")
    topics = sorted(
        {g.split(" ", 1)[1] for g in lost_or_gained}, key=lambda t: (t.startswith(node), t)
    )
    shown = ", ".join(topics[:_SHOWN])
    more = f" and {len(topics) - _SHOWN} more" if len(topics) > _SHOWN else ""
    return f"{what} {len(topics)} topic{'s' * (len(topics) != 1)} ({shown}{more})"


def keystore_changes(
    directory: str | os.PathLike[str], robots: int, *, ros_namespaces: Sequence[str] = ()
) -> tuple[str, ...] | None:
    """What :func:`make_keystore` with these arguments would change in ``directory``.

    ``None`` if there is no keystore yet, ``()`` if it would change nothing, else one
    phrase per change: an enclave added, a new identity, grants gained or lost (as a
    rerun without ``--ros`` would lose every ROS topic), or every authority and enclave
    new for a keystore of the earlier ``buvc keys``. Enclaves beyond ``robots`` are left
    as they are.

    Raises
    ------
    SecurityError
        If ``robots`` or ``ros_namespaces`` are invalid.
    """
    plan = _plan(robots, ros_namespaces)
    root = Path(directory)
    layout = _layout(root)
    if layout == "none":
        return None
    if layout == "one-ca":
        return (
            "it has one CA for identities and permissions (an earlier `buvc keys`): both "
            "authorities and every enclave would be new",
        )
    changes = []
    for name, ros_namespace in plan.items():
        d = root / "enclaves" / "buvc" / name
        if not (d / "permissions.xml").is_file():
            changes.append(f"add {name}")
            continue
        if _identity(root, d) is None:
            changes.append(f"new identity for {name}")
        try:
            old = set(grants((d / "permissions.xml").read_text()))
        except (SecurityError, UnicodeDecodeError):
            old = set()
        new = set(grants(permissions_xml(name, ros_namespace)))
        if old - new:
            changes.append(_listing(f"{name} loses", old - new))
        if new - old:
            changes.append(_listing(f"{name} gains", new - old))
    return tuple(changes)


def _identity(root: Path, d: Path) -> tuple[PrivateKeyTypes, x509.Certificate] | None:
    """The enclave's ``(key, certificate)`` if they are a pair, issued by the keystore's
    identity CA and valid now; else ``None``."""
    from cryptography import x509
    from cryptography.exceptions import InvalidSignature
    from cryptography.hazmat.primitives import serialization

    try:
        ca = x509.load_pem_x509_certificate((root / "public/identity_ca.cert.pem").read_bytes())
        cert = x509.load_pem_x509_certificate((d / "cert.pem").read_bytes())
        key = serialization.load_pem_private_key((d / "key.pem").read_bytes(), None)
        cert.verify_directly_issued_by(ca)
    except (OSError, ValueError, TypeError, InvalidSignature):
        return None
    now = datetime.datetime.now(datetime.UTC)
    if not cert.not_valid_before_utc <= now < cert.not_valid_after_utc:
        return None
    if cert.public_key() != key.public_key():
        return None
    return key, cert


def _authority(
    root: Path, stem: str, common_name: str, fresh: bool
) -> tuple[x509.Certificate, ec.EllipticCurvePrivateKey]:
    from cryptography import x509
    from cryptography.hazmat.primitives import serialization
    from cryptography.hazmat.primitives.asymmetric import ec

    cert_path, key_path = root / f"public/{stem}.cert.pem", root / f"private/{stem}.key.pem"
    if not fresh:
        cert = x509.load_pem_x509_certificate(cert_path.read_bytes())
        loaded = serialization.load_pem_private_key(key_path.read_bytes(), None)
        if not isinstance(loaded, ec.EllipticCurvePrivateKey):  # buvc keys makes P-256 keys
            raise SecurityError(f"keys: {key_path} is not an elliptic-curve private key")
        return cert, loaded
    key = ec.generate_private_key(ec.SECP256R1())
    cert = certificate(common_name, key, common_name, key, kind=stem)
    _write(key_path, pem(key), private=True)
    _write(cert_path, pem(cert))
    return cert, key


def make_keystore(
    directory: str | os.PathLike[str],
    robots: int,
    *,
    ros_namespaces: Sequence[str] = (),
    force: bool = False,
) -> list[str]:
    """Create (or, with ``force``, change) a team keystore: an identity CA, a separate
    permissions CA, the ``world`` enclave and ``robots`` robot enclaves.

    Returns the enclave names. ``ros_namespaces`` (one per robot, or none) are the
    robots' ROS 2 namespaces: each robot may use its namespace's ``odom``, ``amcl_pose``
    and ``cmd_vel``, and each enclave gets what a ROS 2 node needs to start
    (:func:`buvc.comms.security.ros_node_topics`). An existing keystore is changed only
    with ``force`` (:func:`keystore_changes` says how); its authorities and the
    identities still valid under them are kept, so only permissions need copying again.
    A keystore of the earlier ``buvc keys`` (one CA for both) is remade from scratch.

    Raises
    ------
    KeystoreExists
        If the keystore exists, would change, and ``force`` is false.
    SecurityError
        If ``robots`` is not an integer >= 1, or the namespaces are not one per robot.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     make_keystore(d, 1), keystore_changes(d, 1), keystore_changes(d, 2)
    (['world', 'robot_0'], (), ('add robot_1',))
    """
    from cryptography.hazmat.primitives.asymmetric import ec

    plan = _plan(robots, ros_namespaces)
    root = Path(directory)
    changes = keystore_changes(root, robots, ros_namespaces=ros_namespaces)
    if changes == ():
        return list(plan)
    if changes and not force:
        raise KeystoreExists(f"keys: {directory} exists; --force would: {'; '.join(changes)}")
    fresh = _layout(root) != "two-ca"
    (root / "public").mkdir(parents=True, exist_ok=True)
    (root / "private").mkdir(parents=True, exist_ok=True)
    id_cert, id_key = _authority(root, "identity_ca", IDENTITY_CA, fresh)
    perm_cert, perm_key = _authority(root, "permissions_ca", PERMISSIONS_CA, fresh)
    for stale in ("public/ca.cert.pem", "private/ca.key.pem"):  # the one-CA layout's
        (root / stale).unlink(missing_ok=True)
    governance = governance_xml()
    signed_gov = smime_sign(governance, perm_cert, perm_key)
    (root / "enclaves").mkdir(exist_ok=True)
    _write(root / "enclaves/governance.xml", governance.encode())
    _write(root / "enclaves/governance.p7s", signed_gov)
    for name, ros_namespace in plan.items():
        d = root / "enclaves" / "buvc" / name
        d.mkdir(parents=True, exist_ok=True)
        kept = None if fresh else _identity(root, d)
        if kept is None:
            key = ec.generate_private_key(ec.SECP256R1())
            cert = certificate("/buvc/" + name, key, IDENTITY_CA, id_key, kind="enclave")
            _write(d / "key.pem", pem(key), private=True)
            _write(d / "cert.pem", pem(cert))
        _write(d / "identity_ca.cert.pem", pem(id_cert))
        _write(d / "permissions_ca.cert.pem", pem(perm_cert))  # the certificate, never its key
        _write(d / "governance.p7s", signed_gov)
        perms = permissions_xml(name, ros_namespace)
        _write(d / "permissions.xml", perms.encode())
        _write(d / "permissions.p7s", smime_sign(perms, perm_cert, perm_key))
    return list(plan)
