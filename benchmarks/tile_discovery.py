"""How long a new tile endpoint takes to be matched across processes (DDS discovery).

A child process and this one share a domain (``local`` configuration, loopback). For
each of ``--trials`` new tile topics:

- **new writer**: this process already reads the tile; the child makes a writer and at
  once writes a state every millisecond, each stamped with the writer's creation time
  (wall clock): the latency is the first sample's arrival minus that time;
- **new reader**: the child already writes the tile every millisecond; this process
  makes a reader: the latency is its first sample's arrival minus the reader's creation.

That is the time a robot changing tile needs before its new endpoints carry states
(``docs/runtime.md``, "An agent hears only its neighbours"). Prints the median, 95th
percentile and maximum of each, and the machine's load.

Usage::

    python benchmarks/tile_discovery.py [--trials 20]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

CHILD = r"""
import json, sys, time
from cyclonedds.domain import DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.topic import Topic
from buvc.comms.dds import DEFAULT_QOS, open_domain, config_xml
from buvc.comms.messages import RobotState, idl_types
from buvc.comms.tiles import tile_topic
spec = json.loads(sys.argv[1])
keep = open_domain(spec["domain"], config_xml("local"))
dp = DomainParticipant(spec["domain"])
qos = DEFAULT_QOS["state"].qos()
typ = idl_types()["state"]
print("ready", flush=True)
for line in sys.stdin:
    kind, k = line.split()
    topic = Topic(dp, tile_topic((int(k), 0), spec["ns"]), typ)
    made = time.time()
    w = DataWriter(dp, topic, qos=qos)
    end = made + 3.0
    n = 0
    while time.time() < end:
        w.write(RobotState(1, (0.0, 0.0), seq=n, stamp=made).to_idl())
        n += 1
        time.sleep(0.001)
    del w
    print("done", flush=True)
"""


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--trials", type=int, default=20)
    args = p.parse_args(argv)
    from cyclonedds.core import InstanceState, ReadCondition, SampleState, ViewState, WaitSet
    from cyclonedds.domain import DomainParticipant
    from cyclonedds.sub import DataReader
    from cyclonedds.topic import Topic
    from cyclonedds.util import duration

    from buvc.comms._cyclone import take_raw
    from buvc.comms.dds import DEFAULT_QOS, config_xml, open_domain, pid_domain_id
    from buvc.comms.messages import decode, idl_types
    from buvc.comms.tiles import tile_topic

    domain, ns = pid_domain_id(), f"disc{os.getpid()}"
    keep = open_domain(domain, config_xml("local"))  # noqa: F841 - held for the run
    dp = DomainParticipant(domain)
    qos, typ = DEFAULT_QOS["state"].qos(), idl_types()["state"]
    child = subprocess.Popen(
        [sys.executable, "-c", CHILD, json.dumps({"domain": domain, "ns": ns})],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        text=True,
    )
    assert child.stdin is not None and child.stdout is not None
    assert child.stdout.readline().strip() == "ready"
    time.sleep(2.0)  # the participants discover each other first
    load = os.getloadavg()[0]
    lat: dict[str, list[float]] = {"new writer": [], "new reader": []}
    mask = SampleState.Any | ViewState.Any | InstanceState.Any

    def first_sample(reader, since: float | None) -> float:
        ws = WaitSet(dp)
        ws.attach(ReadCondition(reader, mask))
        end = time.time() + 3.0
        while time.time() < end:
            ws.wait(duration(milliseconds=50))
            for data, info in take_raw(reader, 64):
                if info.valid_data:
                    got = time.time()
                    return got - (decode("state", data).stamp if since is None else since)
        return float("nan")

    for k in range(args.trials):
        for kind in lat:
            if kind == "new writer":
                reader = DataReader(dp, Topic(dp, tile_topic((k, 0), ns), typ), qos=qos)
                time.sleep(0.3)  # the reader is known to the child before its writer exists
                child.stdin.write(f"w {k}\n")
                child.stdin.flush()
                lat[kind].append(first_sample(reader, None))
            else:
                child.stdin.write(f"r {k + 1000}\n")
                child.stdin.flush()
                time.sleep(0.5)  # the child's writer is matched with nobody yet, writing
                made = time.time()
                reader = DataReader(dp, Topic(dp, tile_topic((k + 1000, 0), ns), typ), qos=qos)
                lat[kind].append(first_sample(reader, made))
            assert child.stdout.readline().strip() == "done"
    child.stdin.close()
    child.wait(10)
    print(f"tile endpoint discovery over loopback, {args.trials} trials, load {load:.1f}:")
    for kind, values in lat.items():
        v = np.array(values) * 1e3
        lost = int(np.isnan(v).sum())
        v = v[~np.isnan(v)]
        print(
            f"  {kind}: median {np.median(v):.1f} ms, p95 {np.percentile(v, 95):.1f} ms, "
            f"max {v.max():.1f} ms ({lost} never matched within 3 s)"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
