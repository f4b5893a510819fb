"""What the Fast DDS robot tests share (tests/test_fastdds_robots.py,
tests/test_fastdds_lab.py): the robot's binary, a robot process, one command and the
odometry that follows it, and a two-host lab in network namespaces."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent  # tests/
SOURCE = HERE / "fastdds" / "tb3_fastdds.cpp"
ROBOT = Path(os.environ.get("BUVC_FASTDDS_ROBOT", HERE / "fastdds" / "build" / "tb3_fastdds"))
needs_robot = pytest.mark.skipif(
    not os.access(ROBOT, os.X_OK),
    reason=f"the Fast DDS robot {ROBOT} is not built: run .ci/fastdds.sh (Debian's "
    "libfastrtps-dev, libfastcdr-dev, fastddsgen, cmake, g++)",
)


class FastBot:
    """One ``tb3_fastdds`` process on loopback; its truth in ``tmp_path/NS.json``."""

    def __init__(self, ns: str, domain: int, tmp_path: Path, *options: str) -> None:
        self.ns = ns
        self.truth = tmp_path / f"{ns}.json"
        argv = [str(ROBOT), "--namespace", ns, "--local", "--domain", str(domain)]
        self.proc = subprocess.Popen(
            [*argv, "--truth", str(self.truth), *options],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )
        self.lines: list[str] = []  # its event lines, as they come
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.proc.stderr is not None
        for line in self.proc.stderr:
            self.lines.append(line.rstrip("\n"))

    @property
    def log(self) -> str:
        return "\n".join(self.lines)

    def wait_for(self, line: str, timeout: float = 10.0) -> bool:
        """Wait until the robot has printed ``line``."""
        end = time.monotonic() + timeout
        while line not in self.lines and time.monotonic() < end:
            time.sleep(0.02)
        return line in self.lines

    def stop(self) -> dict:
        """SIGTERM it; its truth summary."""
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
        self.proc.wait(timeout=20)
        self._reader.join(5)
        assert self.proc.returncode == 0, self.log
        return json.loads(self.truth.read_text())


def domain_for(offset: int) -> int:
    from buvc.comms.dds import pid_domain_id

    return pid_domain_id(os.getpid() + offset)


def drive(odom, cmd, stamped: bool, v: float, w: float, seconds: float) -> list:
    """Send one command, then take the odometry for ``seconds`` (every 0.1 s: the
    reader keeps the last 10)."""
    from buvc.ros2 import msgs

    cmd.write(msgs.twist_stamped(time.time(), v, w) if stamped else msgs.twist(v, w))
    got: list = []
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        time.sleep(0.1)
        got += odom.take()
    return got


def netns_available() -> str | None:
    """Why a two-host lab in network namespaces cannot run here (``None``: it can)."""
    if os.geteuid() != 0 or not shutil.which("ip"):
        return "needs root and iproute2 (ip netns) for a two-host lab"
    probe = f"bfdp{os.getpid()}"
    made = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True)
    if made.returncode:
        return f"ip netns add failed: {made.stderr.strip()}"
    subprocess.run(["ip", "netns", "del", probe], capture_output=True)
    return None


class TwoHosts:
    """A robot host and a terminal host: two network namespaces joined by a veth link
    (10.231.0.2 and 10.231.0.1), multicast on the link or not (Wi-Fi that drops it)."""

    def __init__(self, tag: str, multicast: bool) -> None:
        self.robot, self.terminal = f"bfd{tag}r", f"bfd{tag}t"
        cmds = [
            ["netns", "add", self.robot],
            ["netns", "add", self.terminal],
            ["link", "add", "vr", "netns", self.robot, "type", "veth", "peer", "vt", "netns"]
            + [self.terminal],
            ["-n", self.robot, "addr", "add", "10.231.0.2/24", "dev", "vr"],
            ["-n", self.terminal, "addr", "add", "10.231.0.1/24", "dev", "vt"],
        ]
        for ns, dev in ((self.robot, "vr"), (self.terminal, "vt")):
            cmds += [["-n", ns, "link", "set", "lo", "up"], ["-n", ns, "link", "set", dev, "up"]]
            if not multicast:
                cmds.append(["-n", ns, "link", "set", dev, "multicast", "off"])
        try:
            for c in cmds:
                subprocess.run(["ip", *c], check=True, capture_output=True)
        except subprocess.CalledProcessError:
            self.close()
            raise

    def run_in(self, host: str) -> list[str]:
        return ["ip", "netns", "exec", host]

    def close(self) -> None:
        for ns in (self.robot, self.terminal):
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)


#: buvc's cyclonedds-robots.xml as a lab fills it in: the terminal's interface, no
#: multicast, one peer per robot machine, 10 participant indices pinged per peer.
UNICAST = (
    '<CycloneDDS><Domain id="any"><General><Interfaces><NetworkInterface '
    'address="10.231.0.1"/></Interfaces><AllowMulticast>false</AllowMulticast></General>'
    "<Discovery><ParticipantIndex>auto</ParticipantIndex><MaxAutoParticipantIndex>9"
    '</MaxAutoParticipantIndex><Peers><Peer address="10.231.0.2"/></Peers><SPDPInterval>'
    "2s</SPDPInterval></Discovery></Domain></CycloneDDS>"
)
