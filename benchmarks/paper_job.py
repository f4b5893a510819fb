"""Benchmark: the main job's CPU with figures and animations against ``--no-figures``.

Runs ``buvc paper --out D`` and ``buvc paper --no-figures --out D2`` one after
the other in this one run, each in its own process tree, and prints a table of
their CPU time (user + sys of the whole tree: the ``buvc`` process and its pool
workers, from ``getrusage(RUSAGE_CHILDREN)``), wall time, and the ratio of the
two CPU times (the goal: at most 2). The machine's load average is printed
before and after: on a shared machine CPU time is the robust figure, wall time
is not.

With ``--sandwich`` the ``--no-figures`` job runs both before and after the one
with figures, and the ratio is taken to their mean: a load that changes during
the run (the machine is shared) then weighs on both sides alike.

Run: ``python benchmarks/paper_job.py [--jobs 2] [--sandwich] [--keep DIR] [-- EXTRA ARGS]``;
arguments after ``--`` go to both ``buvc paper`` commands (e.g. ``--no-campaign``).
The ``buvc`` imported is the one the ``PYTHONPATH`` of this script names.
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def measure(args: list[str]) -> dict:
    """CPU (user, sys) and wall seconds of ``python -m buvc ARGS`` and its descendants."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "buvc", *args], capture_output=True, text=True)
    wall = time.perf_counter() - t
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        sys.exit(f"buvc {' '.join(args)} failed ({proc.returncode}): {proc.stderr.strip()}")
    user = after.ru_utime - before.ru_utime
    system = after.ru_stime - before.ru_stime
    return {"user": user, "sys": system, "cpu": user + system, "wall": wall}


def load() -> str:
    return " / ".join(f"{x:.2f}" for x in os.getloadavg())


def main(argv: list[str] | None = None) -> None:
    argv = sys.argv[1:] if argv is None else argv
    extra: list[str] = []
    if "--" in argv:
        cut = argv.index("--")
        argv, extra = argv[:cut], argv[cut + 1 :]
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--jobs", type=int, default=2, help="buvc paper --jobs (default 2)")
    p.add_argument("--keep", metavar="DIR", help="keep the output folders in DIR")
    p.add_argument(
        "--sandwich", action="store_true", help="run --no-figures before and after, take the mean"
    )
    a = p.parse_args(argv)
    base = Path(a.keep) if a.keep else Path(tempfile.mkdtemp(prefix="buvc-paper-job."))
    common = ["paper", "--quiet", "--force", "--jobs", str(a.jobs), *extra]
    print(f"load average (1 / 5 / 15 min) before: {load()}  ({os.cpu_count()} cores)")
    plain = [*common, "--no-figures", "--out", str(base / "no-figures")]
    rows = {}
    if a.sandwich:
        rows["--no-figures (before)"] = measure(plain)
    rows["figures + animations"] = measure([*common, "--out", str(base / "figures")])
    rows["--no-figures (after)" if a.sandwich else "--no-figures"] = measure(plain)
    print(f"load average (1 / 5 / 15 min) after:  {load()}")
    print()
    print("| buvc paper | CPU user + sys (s) | user | sys | wall (s) |")
    print("|---|---:|---:|---:|---:|")
    for name, r in rows.items():
        print(f"| {name} | {r['cpu']:.1f} | {r['user']:.1f} | {r['sys']:.1f} | {r['wall']:.1f} |")
    without = [r["cpu"] for name, r in rows.items() if name.startswith("--no-figures")]
    ratio = rows["figures + animations"]["cpu"] / (sum(without) / len(without))
    verdict = "met" if ratio <= 2.0 else "NOT met"
    print()
    print(f"CPU with figures / CPU without: {ratio:.2f} (goal at most 2: {verdict})")
    if not a.keep:
        import shutil

        shutil.rmtree(base, ignore_errors=True)


if __name__ == "__main__":
    main()
