"""``buvc swarm`` and ``buvc agent``: argument errors, and real runs over Cyclone DDS on
loopback (marked ``dds``) that must converge and leave no process behind."""

from __future__ import annotations

import json
import os
import selectors
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from buvc.cli import main

# A small TurtleBot3 run (4 unicycles, as the paper's Sec. 7.2) on a coarse grid with a
# generous tolerance: ~230 steps.
SMALL = """\
name: tb-small
domain: {rectangle: [0, 0, 5, 5]}
density: {constant: 1.0}
robots:
  defaults: {radius: 0.15}
  list:
    - {position: [0.35, 4.65], uncertainty: 0.8}
    - {position: [0.85, 4.65], uncertainty: 0.7}
    - {position: [0.35, 4.15], uncertainty: 0.6}
    - {position: [0.85, 4.15], uncertainty: 0.3}
cells: {kind: buvc}
grid: {resolution: 0.05}
controller: {type: unicycle, k: 1.0, dt: 0.1, max_speed: 0.22, max_turn_rate: 2.84}
stop: {tolerance: 0.02, max_iterations: 1500}
"""


@pytest.mark.parametrize(
    "argv, words",
    [
        (["swarm", "paper-3", "--kill", "x@1"], "kill"),
        (["swarm", "paper-3", "--kill", "9@1"], "no robot 9"),
        (["swarm", "paper-3", "--join", "9,9@1"], "free space"),
        (["swarm", "paper-3", "--drop", "1.5"], "--drop"),
        (["swarm", "paper-3", "--delay", "0.3:0.1"], "delay"),
        (["swarm", "paper-3", "--config", "nosuch.xml"], "--config"),
        (["swarm", "paper-3", "--local", "--domain", "999"], "--domain"),
        (["swarm", "nosuch-scenario"], "nosuch-scenario"),
        (["agent", "paper-3"], "--id"),
        (["agent", "--id", "-1", "paper-3"], "--id"),
        (["agent", "--id", "0", "paper-3", "--delay", "soon"], "--delay"),
        (["agent", "--id", "0", "paper-3", "--config", "nosuch.xml"], "nosuch.xml"),
    ],
)
def test_bad_arguments_give_one_line_and_status_2(argv, words, capsys):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("buvc: error:") and err.count("\n") == 1 and words in err


def test_swarm_local_refuses_more_agents_than_participant_indices(tmp_path, capsys):
    crowd = tmp_path / "crowd.yaml"
    positions = [[0.5 + (k % 12), 0.5 + (k // 12)] for k in range(120)]
    crowd.write_text(
        "name: crowd\ndomain: {rectangle: [0, 0, 12, 10]}\n"
        f"robots: {{defaults: {{radius: 0.1}}, positions: {positions}}}\n"
        "grid: {resolution: 0.1}\n"
    )
    started = time.monotonic()
    assert main(["swarm", str(crowd), "--local"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("buvc: error:") and err.count("\n") == 1, err
    assert "at most 119 agent processes" in err and "has 120" in err, err
    assert time.monotonic() - started < 10  # refused before any process starts


def test_swarm_out_refuses_an_earlier_run_before_any_process_starts(tmp_path, capsys):
    # The same policy as `buvc run --out` (buvc.outputs): refused before the work, one line.
    out = tmp_path / "out"
    out.mkdir()
    (out / "metrics.json").write_text("{}")
    afile = tmp_path / "afile"
    afile.write_text("x")
    started = time.monotonic()
    for target, words in (
        (out, "already holds metrics.json"),
        (afile, "is a file"),
        (afile / "sub", "is a file"),
    ):
        assert main(["swarm", "paper-3", "--local", "--out", str(target)]) == 2
        err = capsys.readouterr().err
        assert err.startswith("buvc: error:") and err.count("\n") == 1 and words in err, err
    assert time.monotonic() - started < 10  # nothing was run
    assert (out / "metrics.json").read_text() == "{}" and afile.read_text() == "x"


def _processes_with(marker: str) -> list[int]:
    """Live (non-zombie) processes whose command line contains ``marker``."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit() or int(entry.name) == os.getpid():
            continue
        try:
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
            state = (entry / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if marker in cmdline and state != "Z":
            found.append(int(entry.name))
    return found


def _swarm(tmp_path: Path, *extra: str) -> tuple[list[str], str]:
    scenario = tmp_path / "small.yaml"
    scenario.write_text(SMALL)
    namespace = f"buvc_test_swarm_{os.getpid()}_{time.monotonic_ns() % 10**6}"
    argv = [
        sys.executable,
        "-m",
        "buvc",
        "swarm",
        str(scenario),
        "--local",
        "--namespace",
        namespace,
        *extra,
    ]
    return argv, namespace


@pytest.mark.dds
def test_swarm_over_dds_converges_and_leaves_no_process(tmp_path):
    # --out into an earlier run's folder, with --force: its files are replaced or removed.
    (tmp_path / "out").mkdir()
    for name in ("metrics.json", "figure.png"):
        (tmp_path / "out" / name).write_text("earlier run")
    argv, namespace = _swarm(tmp_path, "--json", "--out", str(tmp_path / "out"), "--force")
    done = subprocess.run(argv, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert summary["converged"] and summary["scenario"] == "tb-small"
    assert summary["alive"] == [0, 1, 2, 3] and summary["min_pair_gap"] >= 0
    for key in (
        "iterations",
        "cost",
        "mean_position_error",
        "min_obstacle_clearance",
        "final_positions",
        "areas",
        "clipped_steps",
        "compute_seconds",
        "simulated_seconds",
    ):
        assert key in summary
    # Every agent heard every other to the end, and was stopped by the world's kill.
    agents = summary["agents"]
    assert agents["stopped"] == {"kill": 4} and agents["silent"] == {}, agents
    assert 0 <= agents["stale"] <= 4 * summary["iterations"]
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert metrics["summary"]["iterations"] == summary["iterations"]
    assert metrics["summary"]["agents"] == agents
    assert not (tmp_path / "out" / "figure.png").exists()
    assert _processes_with(namespace) == []


@pytest.mark.dds
def test_total_loss_over_dds_never_touches_and_never_converges(tmp_path):
    # --drop 1.0: no agent hears another; robot 3's agent also crashes at t = 1 s. The
    # team must not move into contact (the wreck counts), must not report "converged",
    # and the summary tells who is alive at the end and what the guard clipped.
    argv, namespace = _swarm(
        tmp_path,
        "--json",
        "--drop",
        "1.0",
        "--kill",
        "3@1.0",
        "--set",
        "stop.max_iterations=120",
        "--out",
        str(tmp_path / "out"),
    )
    done = subprocess.run(argv, capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    s = json.loads(done.stdout)
    assert not s["converged"] and s["iterations"] <= 120
    assert s["min_pair_gap"] >= 0, s["min_pair_gap"]
    assert s["alive"] == [0, 1, 2], s["events"]
    assert any("robot 3 removed" in e for e in s["events"])
    for key in ("rejected", "agents_rejected", "guarded", "clipped_steps"):
        assert key in s
    # Nobody heard anybody: each agent reports the three others silent at its last step.
    assert s["agents"]["stopped"] == {"kill": 4}, s["agents"]
    assert s["agents"]["silent"] == {str(i): [j for j in range(4) if j != i] for i in range(4)}, s[
        "agents"
    ]
    m = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert m["summary"]["alive"] == [0, 1, 2] and m["summary"]["guarded"] == s["guarded"]
    assert _processes_with(namespace) == []


@pytest.mark.dds
def test_ctrl_c_stops_every_process(tmp_path):
    argv, namespace = _swarm(tmp_path, "--set", "stop.tolerance=1e-9")
    swarm = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        sel = selectors.DefaultSelector()
        sel.register(swarm.stderr, selectors.EVENT_READ)
        deadline = time.monotonic() + 40
        line = ""
        while "k=50 " not in line and time.monotonic() < deadline:  # the run is under way
            line = swarm.stderr.readline() if sel.select(1.0) else line
        sel.close()
        assert "k=50 " in line
        assert len(_processes_with(namespace)) == 6  # the swarm, its world and four agents
        swarm.send_signal(signal.SIGINT)
        assert swarm.wait(timeout=20) == 130
    finally:
        if swarm.poll() is None:
            swarm.kill()
            swarm.wait()
    deadline = time.monotonic() + 5
    while _processes_with(namespace) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert _processes_with(namespace) == []
