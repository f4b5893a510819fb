"""An insider robot that forges its permissions, over real secure Cyclone DDS processes.

Robot 1 keeps its valid certificate and key, widens its ``permissions.xml`` to every
topic and signs it (and the governance) with a key of its own choosing: its own robot
key, or a look-alike CA it made with the permissions CA's name. It points its own
``PermissionsCA`` at whatever verifies its signature, so its participant can start; the
others check its permissions against the team's permissions CA. With one CA for
identities and permissions (the earlier ``buvc keys``) the world took its forged
``robot_0`` commands, robot 0 its poses and kill, and it read robot 0's poses: Cyclone DDS
0.10.2 verifies a permissions signature as a certificate chain to the permissions CA, and
a robot's certificate chains to the CA that issued it.

Credentials refused at creation (expired, not yet valid, tampered, foreign) are checked
in one secure process. Secure processes run under ``$BUVC_SECURE_PYTHON`` (see
tests/test_dds_security.py); without it these tests are skipped, except under CI.
"""

from __future__ import annotations

import datetime
import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest
from cryptography import x509
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.hazmat.primitives.serialization import pkcs7

from buvc.comms.dds import pid_domain_id
from buvc.comms.security import MAX_SECURE_DOMAIN, governance_xml, permissions_xml

SECURE_PYTHON = os.environ.get("BUVC_SECURE_PYTHON")
PROBE = str(Path(__file__).with_name("dds_probe.py"))
SRC = str(Path(__file__).resolve().parents[1] / "src")

needs_secure = pytest.mark.skipif(
    not SECURE_PYTHON and not os.environ.get("CI"),
    reason="BUVC_SECURE_PYTHON (a cyclonedds with the security plugins) is not set",
)


def _domain(offset: int) -> int:
    worker = os.environ.get("PYTEST_XDIST_WORKER", "gw0")
    base = pid_domain_id(low=120, high=MAX_SECURE_DOMAIN - 8)
    return base + (offset + (4 if worker.endswith("1") else 0)) % 8


def _smime(text: str, cert, key) -> bytes:
    """The attacker's own signer (the ``cryptography`` package, as anyone can)."""
    return (
        pkcs7.PKCS7SignatureBuilder()
        .set_data(text.encode())
        .add_signer(cert, key, hashes.SHA256())
        .sign(
            serialization.Encoding.SMIME,
            [pkcs7.PKCS7Options.Text, pkcs7.PKCS7Options.DetachedSignature],
        )
    )


def _lookalike_ca(template: x509.Certificate):
    """A self-signed CA with the subject of ``template`` and a key of the attacker's."""
    key = ec.generate_private_key(ec.SECP256R1())
    now = datetime.datetime.now(datetime.UTC) - datetime.timedelta(days=1)
    cert = (
        x509.CertificateBuilder()
        .subject_name(template.subject)
        .issuer_name(template.subject)
        .public_key(key.public_key())
        .serial_number(template.serial_number)
        .not_valid_before(now)
        .not_valid_after(now + datetime.timedelta(days=365))
        .add_extension(x509.BasicConstraints(ca=True, path_length=None), critical=True)
        .sign(key, hashes.SHA256())
    )
    return cert, key


def wide_permissions(enclave: str) -> str:
    """``enclave``'s permissions with every topic to publish and read."""
    return re.sub(
        r"<topics>.*?</topics>", "<topics><topic>*</topic></topics>", permissions_xml(enclave)
    )


def forge(team: Path, out: Path, signer: str) -> Path:
    """A keystore as robot 1 holds it (no ``private/``), with every-topic permissions
    signed by ``signer``: ``"own"`` (robot 1's key; its permissions CA the identity CA
    that issued it, the one chain it has) or ``"lookalike"`` (a CA of its own named as the
    team's permissions CA)."""
    shutil.copytree(team / "enclaves", out / "enclaves")
    d = out / "enclaves/buvc/robot_1"
    if signer == "own":
        cert = x509.load_pem_x509_certificate((d / "cert.pem").read_bytes())
        key = serialization.load_pem_private_key((d / "key.pem").read_bytes(), None)
        trust = (d / "identity_ca.cert.pem").read_bytes()
    else:
        real = x509.load_pem_x509_certificate((d / "permissions_ca.cert.pem").read_bytes())
        cert, key = _lookalike_ca(real)
        trust = cert.public_bytes(serialization.Encoding.PEM)
    wide = wide_permissions("robot_1")
    (d / "permissions.xml").write_text(wide)
    (d / "permissions.p7s").write_bytes(_smime(wide, cert, key))
    (d / "governance.p7s").write_bytes(_smime(governance_xml(), cert, key))
    (d / "permissions_ca.cert.pem").write_bytes(trust)
    return out


# The forger's own program: tests/dds_probe.py without buvc's keystore checks (which
# refuse a permissions CA equal to the identity CA), so Cyclone's plugins decide.
_UNCHECKED = """
import runpy, sys
from pathlib import Path
import buvc.comms.security as security
security.enclave_dir = lambda keys, enclave: Path(keys) / "enclaves" / "buvc" / enclave
sys.argv = sys.argv[1:]
runpy.run_path(sys.argv[0], run_name="__main__")
"""


def _start(spec: dict, src: str = SRC, *, checked: bool = True) -> subprocess.Popen:
    assert SECURE_PYTHON
    cmd = [PROBE] if checked else ["-c", _UNCHECKED, PROBE]
    return subprocess.Popen(
        [SECURE_PYTHON, *cmd, json.dumps(spec)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "PYTHONPATH": src},
    )


def _outcome(p: subprocess.Popen) -> dict:
    """The probe's JSON line, or ``{"joined": False, "error": ...}`` if it could not
    create its participant."""
    out, err = p.communicate(timeout=90)
    if p.returncode == 0:
        return {"joined": True, **json.loads(out.strip().splitlines()[-1])}
    assert "DomainParticipant" in err or "DDS_RETCODE" in err, err[-3000:]
    return {"joined": False, "error": err.strip().splitlines()[-1]}


def insider_attack(team: Path, work: Path, domain: int, src: str = SRC) -> dict:
    """The world, robot 0 and the two forgers of robot 1 for 6 s; each one's outcome."""
    ns = f"forge{os.getpid()}"
    cmd0, pose0 = f"rt/{ns}/robot_0/cmd", f"rt/{ns}/robot_0/pose"
    control = f"rt/{ns}/control"
    base = {"domain": domain, "seconds": 6.0}
    cmd = {"id": 0, "target": [1.0, 1.0], "velocity": [0.1, 0.0], "stamp": 1.0, "seq": 1}
    pose = {
        "id": 0,
        "position": [1.0, 1.0],
        "heading": 0.0,
        "stamp": 2.0,
        "seq": 1,
        "velocity": [0.0, 0.0],
    }

    def forger(signer: str, stamp: float) -> dict:
        return {
            **base,
            "keystore": str(forge(team, work / signer, signer)),
            "enclave": "robot_1",
            "listen": [pose0],
            "send": [
                [cmd0, "cmd", {**cmd, "velocity": [3.0, 0.0], "stamp": stamp}],
                [pose0, "pose", {**pose, "position": [9.0, 9.0], "stamp": stamp}],
                [control, "control", {"kind": "kill", "id": 0, "stamp": stamp}],
            ],
        }

    specs = {
        "world": {
            **base,
            "keystore": str(team),
            "enclave": "world",
            "listen": [cmd0],
            "send": [[pose0, "pose", pose]],
        },
        "robot_0": {
            **base,
            "keystore": str(team),
            "enclave": "robot_0",
            "listen": [pose0, control],
            "send": [[cmd0, "cmd", cmd]],
        },
        "own": forger("own", 666.0),
        "lookalike": forger("lookalike", 667.0),
    }
    procs = {
        name: _start(spec, src, checked=name in ("world", "robot_0"))
        for name, spec in specs.items()
    }
    res = {name: _outcome(p) for name, p in procs.items()}
    res["topics"] = {"cmd0": cmd0, "pose0": pose0, "control": control}
    return res


@pytest.fixture(scope="module")
def team(tmp_path_factory):
    from buvc.comms.keystore import make_keystore

    keys = tmp_path_factory.mktemp("team")
    make_keystore(keys, 2)
    return keys


@needs_secure
@pytest.mark.dds
def test_a_robot_that_signs_its_own_wider_permissions_is_refused(team, tmp_path):
    res = insider_attack(team, tmp_path, _domain(2))
    t = res["topics"]
    print(f"\ninsider: own {res['own']}; lookalike sent {res['lookalike'].get('sent')}")
    world, robot0 = res["world"], res["robot_0"]
    assert world["joined"] and robot0["joined"]
    assert world["received"][t["cmd0"]].get("1.0", 0) > 10  # the team talks
    assert robot0["received"][t["pose0"]].get("2.0", 0) > 10
    for stamp in ("666.0", "667.0"):  # and takes nothing of the forgers
        assert stamp not in world["received"][t["cmd0"]], world
        assert stamp not in robot0["received"][t["pose0"]], robot0
        assert stamp not in robot0["received"][t["control"]], robot0
    # robot 1's own key is no S/MIME signer of the permissions CA's: not even its own
    # participant starts (its certificate is for authentication only)
    assert not res["own"]["joined"], res["own"]
    # the look-alike CA's participant starts and writes, but no one matches it
    fake = res["lookalike"]
    assert fake["joined"] and all(fake["created"].values()) and fake["sent"] > 50, fake
    assert fake["received"][t["pose0"]] == {}, fake


# Each credential in its own domain, in one secure process: created or refused.
_CREATE = """
import json, sys
from cyclonedds.core import DDSException
from cyclonedds.domain import Domain, DomainParticipant
from buvc.comms.dds import config_xml
from buvc.comms.security import with_security
out = {}
for i, (name, keystore) in enumerate(json.loads(sys.argv[2]).items()):
    dom = int(sys.argv[1]) + i
    try:
        d = Domain(dom, with_security(config_xml("local"), keystore, "robot_0"))
        DomainParticipant(dom)
        out[name] = "created"
    except DDSException as e:
        out[name] = str(e)
print(json.dumps(out))
"""


def _identity(team: Path, out: Path, *, start, end, ca_dir: Path | None = None) -> Path:
    """A copy of ``team`` whose robot_0 has a new certificate from ``start`` to ``end``,
    issued by the identity CA of ``ca_dir`` (default: the team's)."""
    shutil.copytree(team, out)
    ca_dir = ca_dir or team
    ca = x509.load_pem_x509_certificate((ca_dir / "public/identity_ca.cert.pem").read_bytes())
    ca_key = serialization.load_pem_private_key(
        (ca_dir / "private/identity_ca.key.pem").read_bytes(), None
    )
    key = ec.generate_private_key(ec.SECP256R1())
    cert = (
        x509.CertificateBuilder()
        .subject_name(x509.Name.from_rfc4514_string("CN=/buvc/robot_0"))
        .issuer_name(ca.subject)
        .public_key(key.public_key())
        .serial_number(x509.random_serial_number())
        .not_valid_before(start)
        .not_valid_after(end)
        .sign(ca_key, hashes.SHA256())
    )
    d = out / "enclaves/buvc/robot_0"
    (d / "cert.pem").write_bytes(cert.public_bytes(serialization.Encoding.PEM))
    (d / "key.pem").write_bytes(
        key.private_bytes(
            serialization.Encoding.PEM,
            serialization.PrivateFormat.PKCS8,
            serialization.NoEncryption(),
        )
    )
    return out


@needs_secure
@pytest.mark.dds
def test_expired_not_yet_valid_tampered_and_foreign_credentials_are_refused(team, tmp_path):
    from buvc.comms.keystore import make_keystore

    now = datetime.datetime.now(datetime.UTC)
    day = datetime.timedelta(days=1)
    other = tmp_path / "other"
    make_keystore(other, 1)
    tampered = tmp_path / "tampered"
    shutil.copytree(team, tampered)
    p7s = tampered / "enclaves/buvc/robot_0/permissions.p7s"
    signed = p7s.read_text()
    assert "rt/*/robot_0/cmd" in signed
    p7s.write_text(signed.replace("rt/*/robot_0/cmd", "rt/*/robot_*/cmd"))  # widened
    stores = {
        "valid": team,
        "expired": _identity(team, tmp_path / "expired", start=now - 30 * day, end=now - day),
        "not_yet_valid": _identity(team, tmp_path / "not-yet", start=now + day, end=now + 30 * day),
        "foreign": _identity(
            team, tmp_path / "foreign", start=now - day, end=now + day, ca_dir=other
        ),
        "tampered": tampered,
    }
    assert SECURE_PYTHON
    run = subprocess.run(
        [
            SECURE_PYTHON,
            "-c",
            _CREATE,
            str(_domain(3)),
            json.dumps({k: str(v) for k, v in stores.items()}),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PYTHONPATH": SRC},
    )
    assert run.returncode == 0, run.stderr[-3000:]
    created = json.loads(run.stdout.strip().splitlines()[-1])
    assert created["valid"] == "created", created
    print(f"\ncredentials: {created}")
    for name in ("expired", "not_yet_valid", "foreign", "tampered"):
        assert created[name] != "created", (name, created)
