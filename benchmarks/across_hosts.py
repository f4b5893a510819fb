"""A distributed run across hosts, as deployed: ``buvc world`` and each ``buvc agent`` in
its own network namespace, with random loss on every host.

Each host is a network namespace with one veth link to a bridge that lives in a namespace
of its own (the "switch"), so nothing is changed outside the namespaces made here. Each
host gets an address on the bridge's private /24 and a Cyclone DDS configuration with
unicast peers only (every host's address) and no multicast, as ``cyclonedds-robots.xml``
describes for a team on Wi-Fi. Loss: nftables drops a share of each host's incoming
packets (``numgen random mod 100 < P drop``), on every host, so a message between two
hosts is lost with probability about ``P``, and a request with its answer about ``2P``.

Needs root, ``ip`` (iproute2) and ``nft`` (Debian's ``nftables``).

Run ``python benchmarks/across_hosts.py [LOSS ...]`` for the sweep of docs/runtime.md
("Across hosts"): one run per loss level in percent (default 0 10 20 30 40 50 60 70),
one line each.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

SRC = str(Path(__file__).resolve().parents[1] / "src")

CONFIG = """<?xml version="1.0" encoding="UTF-8"?>
<CycloneDDS xmlns="https://cdds.io/config">
  <Domain id="any">
    <General>
      <Interfaces><NetworkInterface name="{interface}"/></Interfaces>
      <AllowMulticast>false</AllowMulticast>
      <MaxMessageSize>1400B</MaxMessageSize>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>3</MaxAutoParticipantIndex>
      <Peers>{peers}</Peers>
      <SPDPInterval>1s</SPDPInterval>
      <LeaseDuration>10s</LeaseDuration>
    </Discovery>
  </Domain>
</CycloneDDS>
"""


def _ip(*args: str, ns: str | None = None) -> None:
    argv = ["ip", *(["-n", ns] if ns else []), *args]
    subprocess.run(argv, check=True, capture_output=True, text=True)


def available() -> str | None:
    """Why hosts cannot be made here (``None``: they can)."""
    if os.geteuid() != 0:
        return "network namespaces need root"
    for tool in ("ip", "nft"):
        if shutil.which(tool) is None:
            return f"{tool} is not installed (iproute2, nftables)"
    probe = f"buvcprobe{os.getpid()}"
    try:
        _ip("netns", "add", probe)
    except (subprocess.CalledProcessError, OSError) as e:
        return f"cannot make a network namespace: {getattr(e, 'stderr', e)}".strip()
    _ip("netns", "del", probe)
    return None


@dataclass
class Hosts:
    """``n`` hosts on one bridge, made on ``__enter__`` and removed on ``__exit__``.

    Attributes
    ----------
    names
        The namespaces of the hosts (host 0 runs the world).
    addresses
        Their IPv4 addresses on the bridge.
    """

    n: int
    loss: int = 0
    folder: Path = field(default_factory=lambda: Path("/tmp"))
    tag: str = field(default_factory=lambda: f"{os.getpid() % 100000}")
    names: list[str] = field(default_factory=list)
    addresses: list[str] = field(default_factory=list)

    @property
    def switch(self) -> str:
        return f"bvs{self.tag}"

    def __enter__(self) -> Hosts:
        try:
            self._make()
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def _make(self) -> None:
        net = 10 + int(self.tag) % 200
        _ip("netns", "add", self.switch)
        _ip("link", "add", "br0", "type", "bridge", ns=self.switch)
        _ip("link", "set", "br0", "up", ns=self.switch)
        for k in range(self.n):
            name = f"bvh{self.tag}x{k}"
            _ip("netns", "add", name)
            self.names.append(name)
            # One veth pair per host: "eth0" inside the host, "p<k>" on the switch.
            _ip("link", "add", "eth0", "type", "veth", "peer", "name", f"p{k}", ns=name)
            _ip("link", "set", f"p{k}", "netns", self.switch, ns=name)
            _ip("link", "set", f"p{k}", "master", "br0", ns=self.switch)
            _ip("link", "set", f"p{k}", "up", ns=self.switch)
            address = f"10.{net}.0.{k + 1}"
            _ip("addr", "add", f"{address}/24", "dev", "eth0", ns=name)
            _ip("link", "set", "eth0", "up", ns=name)
            _ip("link", "set", "lo", "up", ns=name)
            self.addresses.append(address)
            if self.loss:
                rules = (
                    "add table inet buvc\n"
                    "add chain inet buvc input { type filter hook input priority 0; }\n"
                    f"add rule inet buvc input iifname eth0 numgen random mod 100 < {self.loss}"
                    " drop\n"
                )
                subprocess.run(
                    ["ip", "netns", "exec", name, "nft", "-f", "-"],
                    input=rules,
                    check=True,
                    capture_output=True,
                    text=True,
                )
        peers = "".join(f'<Peer address="{a}"/>' for a in self.addresses)
        (self.folder / "host.xml").write_text(CONFIG.format(interface="eth0", peers=peers))

    @property
    def config(self) -> str:
        """The Cyclone configuration every host uses (its interface is ``eth0``)."""
        return str(self.folder / "host.xml")

    def start(self, host: int, argv: list[str], **popen) -> subprocess.Popen:
        """``argv`` started inside host ``host``, with this checkout's ``src``."""
        env = {**os.environ, "PYTHONPATH": SRC}
        return subprocess.Popen(["ip", "netns", "exec", self.names[host], *argv], env=env, **popen)

    def __exit__(self, *exc) -> None:
        for name in [*self.names, self.switch]:
            subprocess.run(["ip", "netns", "del", name], capture_output=True)
        self.names = []


def run_across(
    hosts: Hosts,
    scenario: str = "turtlebot-buvc",
    overrides: tuple[str, ...] = ("grid.resolution=0.05",),
    domain: int = 7,
    timeout: float = 240.0,
) -> tuple[dict | None, float, list[dict]]:
    """``buvc world`` on host 0 and one ``buvc agent`` per further host; returns the
    world's summary (``None`` if it printed none), the wall time, and the agents'
    reports."""
    py = [sys.executable, "-m", "buvc"]
    common = ["--domain", str(domain), "--config", hosts.config, "--namespace", "buvc"]
    for o in overrides:
        common += ["--set", o]
    agents = hosts.n - 1
    t0 = time.monotonic()
    world = hosts.start(
        0,
        [*py, "world", scenario, "--agents", str(agents), *common, "--quiet"]
        + ["--cmd-timeout", "1.0", "--resend", "0.05", "--missing-limit", "10"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    team = [
        hosts.start(
            k + 1,
            [*py, "agent", scenario, "--id", str(k), *common, "--quiet"]
            + ["--state-wait", "0.05", "--orphan-exit"],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for k in range(agents)
    ]
    summary = None
    try:
        out, _ = world.communicate(timeout=timeout)
        lines = [ln for ln in out.splitlines() if ln.startswith("{")]
        summary = json.loads(lines[-1]) if lines else None
    except subprocess.TimeoutExpired:
        pass
    seconds = time.monotonic() - t0
    reports = []
    for p in [world, *team]:
        try:
            out, _ = p.communicate(timeout=20)
        except subprocess.TimeoutExpired:
            p.kill()
            out, _ = p.communicate()
        if p is not world:
            lines = [ln for ln in (out or "").splitlines() if ln.startswith("{")]
            reports.append(json.loads(lines[-1]) if lines else {})
    return summary, seconds, reports


def main(argv: list[str]) -> int:
    why = available()
    if why:
        print(f"across_hosts: {why}", file=sys.stderr)
        return 2
    import tempfile

    print("loss  converged  iterations  alive       min gap  wall s  outcome")
    for loss in [int(a) for a in argv] or [0, 10, 20, 30, 40, 50, 60, 70]:
        with tempfile.TemporaryDirectory() as tmp, Hosts(5, loss, Path(tmp)) as hosts:
            s, seconds, _ = run_across(hosts, timeout=600.0)
        if s is None:
            print(f"{loss:3d} %  (no summary)")
            continue
        gap = s.get("min_pair_gap")
        print(
            f"{loss:3d} %  {s['converged']!s:9}  {s['iterations']:10d}  {s['alive']!s:10}"
            f"  {gap if gap is None else round(gap, 3)!s:7}  {seconds:6.1f}  {s['outcome'][:70]}",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
