"""The deployment across hosts (issue 21): ``buvc world`` and each ``buvc agent`` in its
own network namespace, Cyclone DDS with unicast peers only, 20 % random loss on every
host (``benchmarks/across_hosts.py`` makes the hosts; the sweep over loss is there).

Skipped where network namespaces cannot be made (not root, no ``ip`` or ``nft``).
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))

from across_hosts import Hosts, available, run_across  # noqa: E402

WHY = available()


@pytest.mark.dds
@pytest.mark.skipif(WHY is not None, reason=WHY or "")
def test_a_team_across_hosts_converges_at_20_percent_loss(tmp_path):
    # dt 0.25 s: the same room in fewer, longer steps (the test stays well under a minute).
    with Hosts(5, loss=20, folder=tmp_path) as hosts:
        names = list(hosts.names)
        xml = Path(hosts.config).read_text()
        s, seconds, reports = run_across(
            hosts, overrides=("grid.resolution=0.05", "controller.dt=0.25"), timeout=120
        )
    assert "<AllowMulticast>false</AllowMulticast>" in xml and xml.count("<Peer ") == 5
    assert s is not None, reports
    assert s["converged"] and s["alive"] == [0, 1, 2, 3], (s["outcome"], s["events"])
    assert s["min_pair_gap"] >= 0 and s["lost"] == []
    assert all(r.get("stopped") in ("kill", "world_gone") for r in reports), reports
    left = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    assert not any(name in left for name in names)  # every namespace removed
    print(f"\nacross 5 hosts at 20 % loss: {s['iterations']} steps in {seconds:.1f} s")
