"""``buvc keys``: two authorities, enclaves that hold no CA key, old keystores refused,
no silent overwrite, ROS 2 node grants. openssl (an implementation independent of the
``cryptography`` package that made the files) checks the signatures."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest
from cryptography import x509
from cryptography.hazmat.primitives import serialization
from cryptography.x509.oid import ExtendedKeyUsageOID

from buvc.cli import main
from buvc.comms.keystore import KeystoreExists, keystore_changes, make_keystore, smime_sign
from buvc.comms.security import SecurityError, enclave_dir, grants, permissions_xml

NAMES = ("world", "robot_0", "robot_1")


def _cert(path: Path) -> x509.Certificate:
    return x509.load_pem_x509_certificate(path.read_bytes())


def _openssl_verify(document: Path, ca: Path, *extra: str) -> bool:
    """openssl smime -verify of ``document`` against the trust anchor ``ca`` (S/MIME
    purpose, chain checked: what Cyclone DDS 0.10.2's access control does)."""
    run = subprocess.run(
        ["openssl", "smime", "-verify", "-in", str(document), "-CAfile", str(ca), "-text"]
        + list(extra),
        capture_output=True,
        text=True,
    )
    return run.returncode == 0 and "Verification successful" in run.stderr


@pytest.fixture(scope="module")
def team(tmp_path_factory):
    keys = tmp_path_factory.mktemp("keys")
    assert make_keystore(keys, 2) == list(NAMES)
    return keys


def test_two_authorities_and_enclaves_hold_no_ca_key(team):
    ident = _cert(team / "public/identity_ca.cert.pem")
    perm = _cert(team / "public/permissions_ca.cert.pem")
    assert ident.public_key() != perm.public_key() and ident.subject != perm.subject
    assert not (team / "public/ca.cert.pem").exists()  # the one-CA layout's file
    ca_keys = [
        serialization.load_pem_private_key((team / f"private/{n}.key.pem").read_bytes(), None)
        for n in ("identity_ca", "permissions_ca")
    ]
    for name in NAMES:
        d = enclave_dir(team, name)
        cert = _cert(d / "cert.pem")
        assert cert.subject.rfc4514_string() == f"CN=/buvc/{name}"
        cert.verify_directly_issued_by(ident)
        with pytest.raises(ValueError):  # another issuer
            cert.verify_directly_issued_by(perm)
        assert (d / "key.pem").stat().st_mode & 0o077 == 0
        # authentication only: a digital signature, no certificate or CRL signing, no CA,
        # no e-mail protection (the S/MIME purpose)
        ku = cert.extensions.get_extension_for_class(x509.KeyUsage)
        assert ku.critical and ku.value.digital_signature
        assert not (ku.value.key_cert_sign or ku.value.crl_sign)
        assert not cert.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
        eku = cert.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value
        assert ExtendedKeyUsageOID.EMAIL_PROTECTION not in eku
        assert _cert(d / "identity_ca.cert.pem") == ident
        assert _cert(d / "permissions_ca.cert.pem") == perm
        # no file of the enclave is (or contains) either CA's private key
        for f in d.iterdir():
            text = f.read_bytes()
            if b"PRIVATE KEY" in text:
                key = serialization.load_pem_private_key(text, None)
                assert all(key.public_key() != k.public_key() for k in ca_keys), f
        # governance and permissions verify against the permissions CA, not the identity CA
        for doc in ("governance.p7s", "permissions.p7s"):
            assert _openssl_verify(d / doc, team / "public/permissions_ca.cert.pem")
            assert not _openssl_verify(d / doc, team / "public/identity_ca.cert.pem")
        assert "<default>DENY</default>" in (d / "permissions.xml").read_text()


def test_a_robot_key_makes_no_signature_the_team_accepts(team, tmp_path):
    """Robot 1 widens its permissions and signs them with its own key: openssl, checking
    as Cyclone 0.10.2's access control does (chain to the permissions CA, S/MIME purpose),
    refuses it; and even against the identity CA that issued it, the S/MIME purpose
    refuses a certificate for authentication only."""
    d = enclave_dir(team, "robot_1")
    wide = permissions_xml("robot_1").replace("rt/*/robot_1/cmd", "*")
    key = serialization.load_pem_private_key((d / "key.pem").read_bytes(), None)
    forged = tmp_path / "permissions.p7s"
    forged.write_bytes(smime_sign(wide, _cert(d / "cert.pem"), key))
    assert not _openssl_verify(forged, team / "public/permissions_ca.cert.pem")
    assert not _openssl_verify(forged, team / "public/identity_ca.cert.pem")
    # (the signature itself is sound: without the purpose check the identity CA chain holds)
    assert _openssl_verify(forged, team / "public/identity_ca.cert.pem", "-purpose", "any")


def _one_ca_keystore(root: Path) -> None:
    """A keystore as the earlier ``buvc keys`` left it: one CA, identity = permissions."""
    make_keystore(root, 1)
    ca = (root / "public/identity_ca.cert.pem").read_bytes()
    (root / "public/ca.cert.pem").write_bytes(ca)
    (root / "public/permissions_ca.cert.pem").write_bytes(ca)
    for name in ("world", "robot_0"):
        (root / f"enclaves/buvc/{name}/permissions_ca.cert.pem").write_bytes(ca)


def test_a_one_ca_keystore_is_refused_in_one_line_with_the_remedy(tmp_path, capsys):
    old = tmp_path / "old"
    _one_ca_keystore(old)
    with pytest.raises(SecurityError, match=r"one CA for identities and permissions.*--force"):
        enclave_dir(old, "robot_0")
    # every command that takes --secure checks the enclave first: one line, exit 2
    argv = ["agent", "turtlebot-room", "--id", "0", "--ros", "tb3_0", "--secure", str(old)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"buvc keys {old} --robots N --force" in err, err
    # a missing permissions CA is refused too
    gone = tmp_path / "gone"
    make_keystore(gone, 1)
    (gone / "enclaves/buvc/robot_0/permissions_ca.cert.pem").unlink()
    with pytest.raises(SecurityError, match="lacks permissions_ca.cert.pem"):
        enclave_dir(gone, "robot_0")
    # `buvc keys` says the same of the keystore, and --force remakes it with two CAs
    assert main(["keys", str(old), "--robots", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "one CA for identities and permissions" in err
    assert main(["keys", str(old), "--robots", "1", "--force"]) == 0
    capsys.readouterr()
    assert not (old / "public/ca.cert.pem").exists()
    d = enclave_dir(old, "robot_0")  # accepted now
    assert _openssl_verify(d / "permissions.p7s", old / "public/permissions_ca.cert.pem")


def test_keys_never_overwrites_silently(tmp_path, capsys):
    keys = tmp_path / "k"
    assert main(["keys", str(keys), "--robots", "2", "--ros", "tb3_0,tb3_1"]) == 0
    capsys.readouterr()
    files = {p: p.read_bytes() for p in keys.rglob("*") if p.is_file()}
    # the same again: nothing to do, nothing written
    assert main(["keys", str(keys), "--robots", "2", "--ros", "tb3_0,tb3_1"]) == 0
    assert "unchanged" in capsys.readouterr().out
    # without --ros: the ROS grants would go; refused in one line that names them
    assert main(["keys", str(keys), "--robots", "2"]) == 2
    err = capsys.readouterr().err
    assert (
        err.startswith(f"buvc: error: keys: {keys} exists; --force would:") and err.count("\n") == 1
    )
    assert (
        "robot_0 loses 22 topics (rt/tb3_0/amcl_pose, rt/tb3_0/buvc/cmd_vel, rt/tb3_0/cmd_vel"
        in err
    )
    assert "robot_1 loses" in err and "world loses" in err
    assert {p: p.read_bytes() for p in keys.rglob("*") if p.is_file()} == files
    # another robot: "add robot_2"; the API refuses the same way
    with pytest.raises(KeystoreExists, match=r"add robot_2"):
        make_keystore(keys, 3, ros_namespaces=["tb3_0", "tb3_1", "tb3_2"])
    assert keystore_changes(keys, 3, ros_namespaces=["tb3_0", "tb3_1", "tb3_2"]) == ("add robot_2",)
    # --force: the CAs and the valid identities are kept, only the permissions change
    assert main(["keys", str(keys), "--robots", "2", "--force"]) == 0
    assert "changed" in capsys.readouterr().out
    for kept in ("public/identity_ca.cert.pem", "enclaves/buvc/robot_0/cert.pem"):
        assert (keys / kept).read_bytes() == files[keys / kept]
    perms = (keys / "enclaves/buvc/robot_0/permissions.xml").read_text()
    assert "tb3_0" not in perms and "ros_discovery_info" not in perms
    assert keystore_changes(keys, 2) == ()
    # an identity no longer issued by the identity CA is named and renewed
    shutil.copy(tmp_path / "k/enclaves/buvc/robot_0/cert.pem", tmp_path / "robot_0.pem")
    (keys / "enclaves/buvc/robot_1/cert.pem").write_bytes((tmp_path / "robot_0.pem").read_bytes())
    assert keystore_changes(keys, 2) == ("new identity for robot_1",)
    make_keystore(keys, 2, force=True)
    assert keystore_changes(keys, 2) == ()


def test_ros_enclaves_get_what_a_ros2_node_needs(tmp_path):
    """rmw_cyclonedds's DDS names: ``ros_discovery_info`` (the graph), ``rt/rosout``,
    ``rt/parameter_events``, ``rt/clock`` and the node's parameter and type-description
    services as ``rq/<node>/<srv>Request`` / ``rr/<node>/<srv>Reply`` (as SROS2 grants a
    node's own services: served and called)."""
    make_keystore(tmp_path, 2, ros_namespaces=["tb3_0", "tb3_1"])
    robot = grants((tmp_path / "enclaves/buvc/robot_0/permissions.xml").read_text())
    world = grants((tmp_path / "enclaves/buvc/world/permissions.xml").read_text())
    for kind in ("publish", "subscribe"):
        assert f"{kind} ros_discovery_info" in robot and f"{kind} ros_discovery_info" in world
        assert f"{kind} rt/parameter_events" in robot
        for srv in ("get_parameters", "set_parameters", "list_parameters", "get_type_description"):
            assert f"{kind} rq/tb3_0/*/{srv}Request" in robot
            assert f"{kind} rr/tb3_0/*/{srv}Reply" in robot
            assert f"{kind} rq/*/{srv}Request" in world
    assert "publish rt/rosout" in robot and "subscribe rt/clock" in robot
    assert "subscribe rt/rosout" not in robot and "subscribe rt/rosout" in world
    # nothing of the other robot's namespace, and no node grants without --ros
    assert not any("tb3_1" in g for g in robot)
    plain = grants(permissions_xml("robot_0"))
    assert not any("ros_discovery_info" in g or "rosout" in g for g in plain)
    # the signed document is the readable one
    d = enclave_dir(tmp_path, "robot_0")
    run = subprocess.run(
        [
            "openssl",
            "smime",
            "-verify",
            "-in",
            str(d / "permissions.p7s"),
            "-CAfile",
            str(tmp_path / "public/permissions_ca.cert.pem"),
            "-text",
        ],
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0 and run.stdout == (d / "permissions.xml").read_text()
