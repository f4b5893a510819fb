"""End-to-end runs of ``buvc run`` and ``buvc paper`` as a user types them."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
from PIL import Image

import buvc

KEYS = {
    "scenario",
    "converged",
    "iterations",
    "cost",
    "mean_position_error",
    "min_pair_gap",
    "min_obstacle_clearance",
    "final_positions",
    "areas",
}


def buvc_cli(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "buvc", *args], capture_output=True, text=True, cwd=cwd, timeout=600
    )


def test_run_json_is_one_object_matching_the_library(tmp_path):
    p = buvc_cli(
        "run",
        "paper-6",
        "--json",
        "--max-iterations",
        "30",
        "--quiet",
        "--set",
        "grid.resolution=0.02",
        "--out",
        str(tmp_path / "o"),
    )
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)  # exactly one JSON object on stdout
    assert KEYS <= set(out)
    assert out["scenario"] == "paper-6" and out["iterations"] == 30 and not out["converged"]
    lib = buvc.run(buvc.load("paper-6", ["grid.resolution=0.02", "stop.max_iterations=30"]))
    np.testing.assert_allclose(out["final_positions"], lib.final_positions)
    assert out["min_pair_gap"] == lib.pair_gaps.min() and out["min_pair_gap"] > 0
    metrics = json.loads((tmp_path / "o" / "metrics.json").read_text())
    assert len(metrics["trajectories"]) == 31
    assert len(metrics["series"]["cost"]) == 31
    assert (tmp_path / "o" / "summary.md").read_text().startswith("# paper-6")


def test_run_overrides_and_files(tmp_path):
    p = buvc_cli(
        "run",
        "turtlebot-buvc",
        "--controller",
        "lloyd",
        "--obstacle-strategy",
        "paper",
        "--seed",
        "4",
        "--set",
        "grid.resolution=0.02",
        "--out",
        str(tmp_path),
        "--plot",
        "--animate",
        "--quiet",
    )
    assert p.returncode == 0, p.stderr
    assert "converged:" in p.stdout and "wrote" in p.stdout
    summary = json.loads((tmp_path / "metrics.json").read_text())["summary"]
    assert summary["controller"] == "lloyd" and summary["obstacle_strategy"] == "paper"
    fig = Image.open(tmp_path / "figure.png")
    assert fig.size[0] > 1000 and np.asarray(fig.convert("L")).std() > 10
    gif = Image.open(tmp_path / "animation.gif")
    assert gif.n_frames > 5
    assert not p.stderr.strip()  # --quiet and not a terminal: no progress bar


def test_paper_report(tmp_path):
    p = buvc_cli(
        "paper",
        "--only",
        "paper-1",
        "--only",
        "paper-5",
        "--no-animations",
        "--out",
        str(tmp_path),
        "--quiet",
    )
    assert p.returncode == 0, p.stderr
    report = (tmp_path / "report.md").read_text()
    assert "| paper-1 | 140 |" in report  # the paper's Table 2 beside ours
    assert "| paper-5 | paper |" in report and "| paper-5 | project |" in report
    assert "![paper-1](paper-1/figure.png)" in report
    assert (tmp_path / "paper-1" / "figure.png").stat().st_size > 10_000


def test_run_bad_input_is_one_line(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(
        "domain: {rectangle: [0, 0, 5, 5]}\nrobots: {positions: [[1, 1]]}\n"
        "controler: {type: lloyd}\n"
    )
    p = buvc_cli("run", str(bad))
    assert p.returncode == 2
    assert p.stderr.count("\n") == 1 and "controller" in p.stderr and "Traceback" not in p.stderr
    p = buvc_cli("run", "paper-1", "--max-iterations", "0")
    assert p.returncode == 2 and p.stderr.count("\n") == 1
