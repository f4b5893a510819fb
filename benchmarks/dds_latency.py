"""Ping-pong latency of :class:`buvc.comms.dds.DdsTransport` between two processes.

This process sends a ``RobotState`` and waits for a second process
(``python -m buvc.cli._dds echo``) to send it back, ``N`` times, over loopback with the
``local`` configuration. The one-way latency is estimated as half of each round trip
(publish → Cyclone → UDP on ``lo`` → Cyclone → Python ``take`` → and back), so it includes
the Python conversion and the wake-up of a blocked ``wait``, which dominate on loopback.

Usage::

    python benchmarks/dds_latency.py [-n 2000] [--warmup 100] [--reliable] [--domain D]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

import numpy as np

from buvc.comms import Control, RobotState
from buvc.comms.dds import DEFAULT_QOS, DdsTransport, TopicQos, pid_domain_id


def ping_pong(t: DdsTransport, n: int, timeout: float = 1.0) -> tuple[np.ndarray, int]:
    """Round-trip times in seconds of ``n`` pings, and how many got no answer in time."""
    rtts, lost = [], 0
    for seq in range(n):
        msg = RobotState(0, (float(seq), 0.0), (0.0, 0.0), 0.2, 0.5, seq=seq, stamp=time.time())
        start = time.perf_counter()
        t.publish(msg)
        deadline = start + timeout
        answered = False
        while not answered and time.perf_counter() < deadline:
            if t.wait(deadline - time.perf_counter()):
                answered = any(getattr(m, "seq", None) == seq for m in t.poll())
        if answered:
            rtts.append(time.perf_counter() - start)
        else:
            lost += 1
    return np.asarray(rtts), lost


def measure(
    pings: int, warmup: int = 100, reliable: bool = False, domain: int | None = None
) -> tuple[np.ndarray, int, int]:
    """Round trips with a real echo process on loopback: ``(rtts in s, lost, domain)``.

    Starts ``python -m buvc.cli._dds echo``, waits for discovery, runs
    ``warmup`` unmeasured then ``pings`` measured ping-pongs, and always stops
    the echo process.
    """
    domain = pid_domain_id() if domain is None else domain
    namespace = f"buvc_bench_{os.getpid()}"
    cmd = [
        sys.executable,
        "-m",
        "buvc.cli._dds",
        "echo",
        "--domain",
        str(domain),
        "--namespace",
        namespace,
        "--lifetime",
        "300",
        "--orphan-exit",
    ]
    qos = None
    if reliable:
        cmd.append("--reliable")
        qos = {t: TopicQos(reliable=True, depth=q.depth) for t, q in DEFAULT_QOS.items()}
    echo = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    try:
        with DdsTransport(
            domain,
            "local",
            topics=["state", "control"],
            namespace=namespace,
            qos=qos,
            name="buvc-bench",
        ) as t:
            if not echo.stdout.readline().startswith("ready"):
                raise RuntimeError("echo process failed to start")
            if not t.wait_for_peers(timeout=10):
                raise RuntimeError("echo process not discovered within 10 s")
            ping_pong(t, warmup)
            rtts, lost = ping_pong(t, pings)
            t.publish(Control("kill"))
        echo.wait(10)
    finally:
        if echo.poll() is None:
            echo.kill()
            echo.wait()
    return rtts, lost, domain


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("-n", type=int, default=2000, help="measured round trips")
    parser.add_argument("--warmup", type=int, default=100, help="unmeasured round trips first")
    parser.add_argument("--reliable", action="store_true", help="reliable QoS on every topic")
    parser.add_argument("--domain", type=int, default=None, help="default: derived from the pid")
    args = parser.parse_args(argv)
    try:
        rtts, lost, domain = measure(args.n, args.warmup, args.reliable, args.domain)
    except RuntimeError as e:
        raise SystemExit(str(e)) from None
    one_way_us = rtts / 2 * 1e6
    med, p95, p99 = np.percentile(one_way_us, [50, 95, 99])
    kind = "reliable" if args.reliable else "best-effort"
    print(f"DDS loopback ping-pong, {kind}, {len(rtts)} round trips ({lost} lost), domain {domain}")
    print(
        f"one-way latency estimate (RTT/2): median {med:.0f} us, p95 {p95:.0f} us, "
        f"p99 {p99:.0f} us (min {one_way_us.min():.0f}, max {one_way_us.max():.0f})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
