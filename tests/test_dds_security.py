"""DDS Security over real Cyclone DDS on loopback: who can read and who can inject.

The secure participants run under ``$BUVC_SECURE_PYTHON``: a Python whose ``cyclonedds``
binding is built against a Cyclone DDS with the security plugins (Debian's
``libddsc0debian``; ``.ci/run`` builds it, see docs/dds.md). Without it these tests are
skipped, except under CI, where they fail.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

from buvc.comms.dds import pid_domain_id
from buvc.comms.keystore import make_keystore
from buvc.comms.security import (
    MAX_SECURE_DOMAIN,
    SecurityError,
    enclave_dir,
    with_security,
)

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
    return base + offset + (4 if worker.endswith("1") else 0) % 8


def _start(python: str, spec: dict) -> subprocess.Popen:
    env = {**os.environ, "PYTHONPATH": SRC}
    return subprocess.Popen(
        [python, PROBE, json.dumps(spec)],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
        env=env,
    )


def _result(p: subprocess.Popen) -> dict:
    out, _ = p.communicate(timeout=60)
    assert p.returncode == 0, out
    return json.loads(out.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def keystores(tmp_path_factory):
    team = tmp_path_factory.mktemp("keys")
    other = tmp_path_factory.mktemp("other-keys")
    assert make_keystore(team, 2) == ["world", "robot_0", "robot_1"]
    make_keystore(other, 2)  # same names, another CA
    return team, other


def test_incomplete_keystore_is_one_clear_error(tmp_path):
    with pytest.raises(SecurityError, match="lacks"):
        enclave_dir(tmp_path, "robot_0")
    with pytest.raises(SecurityError):
        with_security("<CycloneDDS/>", tmp_path, "world")


@needs_secure
@pytest.mark.dds
def test_only_the_team_can_read_and_write_and_a_robot_only_its_own_topics(keystores):
    assert SECURE_PYTHON, "CI must set BUVC_SECURE_PYTHON (see .ci/run)"
    team, other = keystores
    dom, ns = _domain(0), f"sec{os.getpid()}"
    cmd0, pose0 = f"rt/{ns}/robot_0/cmd", f"rt/{ns}/robot_0/pose"
    good = {"id": 0, "target": [1.0, 1.0], "velocity": [0.1, 0.0], "stamp": 1.0, "seq": 1}
    forged = {**good, "velocity": [3.0, 0.0], "stamp": 666.0}
    pose = {
        "id": 0,
        "position": [1.0, 1.0],
        "heading": 0.0,
        "stamp": 2.0,
        "seq": 1,
        "velocity": [0.0, 0.0],
    }
    base = {"domain": dom, "seconds": 6.0}
    procs = {
        "world": _start(
            SECURE_PYTHON,
            {
                **base,
                "keystore": str(team),
                "enclave": "world",
                "listen": [cmd0],
                "send": [[pose0, "pose", pose]],
            },
        ),
        "robot_0": _start(
            SECURE_PYTHON,
            {
                **base,
                "keystore": str(team),
                "enclave": "robot_0",
                "listen": [pose0],
                "send": [[cmd0, "cmd", good]],
            },
        ),
        # robot_1's identity tries to command robot 0 and to read robot 0's poses.
        "robot_1": _start(
            SECURE_PYTHON,
            {
                **base,
                "keystore": str(team),
                "enclave": "robot_1",
                "listen": [pose0],
                "send": [[cmd0, "cmd", forged]],
            },
        ),
        # No credentials at all (the PyPI binding) and an identity of another CA.
        "plain": _start(
            sys.executable, {**base, "listen": [cmd0, pose0], "send": [[cmd0, "cmd", forged]]}
        ),
        "other_ca": _start(
            SECURE_PYTHON,
            {
                **base,
                "keystore": str(other),
                "enclave": "robot_0",
                "listen": [cmd0, pose0],
                "send": [[cmd0, "cmd", forged]],
            },
        ),
    }
    res = {name: _result(p) for name, p in procs.items()}
    assert res["world"]["received"][cmd0].get("1.0", 0) > 10  # the team talks
    assert res["robot_0"]["received"][pose0].get("2.0", 0) > 10
    assert "666.0" not in res["world"]["received"][cmd0]  # nobody else injects
    assert res["robot_1"]["created"] == {f"read {pose0}": False, f"write {cmd0}": False}
    for rogue in ("plain", "other_ca"):  # ... nor reads
        assert res[rogue]["received"].get(cmd0, {}) == {}
        assert res[rogue]["received"].get(pose0, {}) == {}


@needs_secure
@pytest.mark.dds
@pytest.mark.slow
def test_a_secure_swarm_converges_and_an_outsider_changes_nothing(keystores, tmp_path):
    assert SECURE_PYTHON, "CI must set BUVC_SECURE_PYTHON (see .ci/run)"
    keys = tmp_path / "keys"
    assert make_keystore(keys, 4)[-1] == "robot_3"
    dom, ns = _domain(1), f"secswarm{os.getpid()}"
    env = {**os.environ, "PYTHONPATH": SRC}
    swarm = subprocess.Popen(
        [
            SECURE_PYTHON,
            "-m",
            "buvc",
            "swarm",
            "turtlebot-buvc",
            "--local",
            "--secure",
            str(keys),
            "--domain",
            str(dom),
            "--namespace",
            ns,
            "--json",
            "--timeout",
            "150",
            "--set",
            "grid.resolution=0.02",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    forged = {"id": 0, "target": [2.5, 2.5], "velocity": [0.2, 0.0], "stamp": 0.0, "seq": 0}
    topics = [f"rt/{ns}/robot_0/cmd", f"rt/{ns}/robot_0/pose", f"rt/{ns}/robot_1/state"]
    rogue = _start(
        sys.executable,
        {
            "domain": dom,
            "seconds": 10.0,
            "listen": topics,
            "send": [
                [f"rt/{ns}/robot_0/cmd", "cmd", forged],
                [f"rt/{ns}/control", "control", {"kind": "kill", "id": -1, "stamp": 0.0}],
            ],
        },
    )
    try:
        out, err = swarm.communicate(timeout=170)
    finally:
        if swarm.poll() is None:
            swarm.kill()
    probe = _result(rogue)
    assert swarm.returncode == 0, err[-2000:]
    s = json.loads(out)
    assert s["converged"] and s["alive"] == [0, 1, 2, 3] and s["min_pair_gap"] >= 0
    # Nothing of the outsider arrived: its kill and commands would have been refused as
    # from the wrong sender (session) or clipped by the guard; and it read nothing.
    assert "wrong_sender" not in s["rejected"], s["rejected"]
    assert "transport_wrong_sender" not in s["agents_rejected"], s["agents_rejected"]
    assert s["guarded"] == {}, s["guarded"]
    assert probe["sent"] > 50 and all(v == {} for v in probe["received"].values())
    print(
        f"\nsecure swarm: {s['iterations']} steps, rejected {s['rejected']}, agents "
        f"{s['agents_rejected']}"
    )
