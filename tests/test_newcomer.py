"""What a newcomer trips on (issue: tracebacks, unchecked memory, defaults, outputs)."""

from __future__ import annotations

import json

import numpy as np
import pytest

import buvc
from buvc.cli import main

pytest.importorskip("matplotlib")


@pytest.mark.parametrize(
    ("suffix", "magic"), [(".svg", b"<?xml"), (".pdf", b"%PDF"), (".png", b"\x89PNG")]
)
def test_cells_plot_honours_the_suffix(tmp_path, suffix, magic, capsys):
    path = tmp_path / f"cells{suffix}"
    assert main(["cells", "paper-6", "--resolution", "0.05", "--plot", str(path)]) == 0
    assert path.read_bytes().startswith(magic)


def test_cells_plot_refuses_other_suffixes_before_work(tmp_path, capsys):
    assert main(["cells", "paper-6", "--plot", str(tmp_path / "cells.jpg")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and ".png, .svg or .pdf" in err[0]
    assert not (tmp_path / "cells.jpg").exists()


def test_cells_legend_inside_the_figure():
    from buvc.viz import plot_cells

    sc = buvc.load("paper-6", ["grid.resolution=0.05"])
    fig, art = plot_cells(buvc.partition(sc), sc)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    width, height = fig.canvas.get_width_height()
    for artist in (art["legend"], art["axes"].yaxis.label, art["axes"].xaxis.label):
        box = artist.get_window_extent(renderer)
        assert box.x0 >= 0 and box.x1 <= width and box.y0 >= 0 and box.y1 <= height


def test_summary_says_which_ranges_apply(tmp_path):
    out = tmp_path / "o"
    assert main(["run", "paper-6", "--quiet", "--max-iterations", "2", "--out", str(out)]) == 0
    text = (out / "summary.md").read_text()
    assert "None" not in text
    assert "cell range 0.8 (default r_c/2 - r_i)" in text


def test_seconds_are_two_named_clocks(capsys):
    assert main(["run", "paper-2", "--quiet", "--max-iterations", "7", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert "seconds" not in s
    dt = buvc.load("paper-2").controller.dt
    assert s["simulated_seconds"] == pytest.approx(7 * dt)
    assert 0 < s["compute_seconds"] < 60


def test_empty_override_value_refused(capsys):
    assert main(["run", "paper-2", "--set", "grid.resolution="]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "grid.resolution=null" in err[0]


def test_map_with_swapped_thresholds_refused(tmp_path, capsys):
    from buvc.config.maps import paper_room, write_map

    write_map(paper_room(), tmp_path / "room.yaml")
    text = (tmp_path / "room.yaml").read_text()
    text = text.replace("occupied_thresh: 0.65", "occupied_thresh: 0.1")
    text = text.replace("free_thresh: 0.196", "free_thresh: 0.9")
    assert "occupied_thresh: 0.1" in text and "free_thresh: 0.9" in text
    (tmp_path / "room.yaml").write_text(text)
    sc = tmp_path / "s.yaml"
    sc.write_text("domain: {map: room.yaml}\nrobots: {positions: [[1, 1]]}\n")
    assert main(["cells", str(sc)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "free_thresh" in err[0] and "below" in err[0]


def test_api_checks_placement_as_the_cli():
    from buvc.errors import ScenarioError
    from buvc.world.robots import Robots

    sc = buvc.load("paper-6")
    with pytest.raises(ScenarioError, match="inside obstacles"):
        buvc.partition(sc, robots=Robots.make([[2.5, 3.0], [1.0, 1.0]]))
    with pytest.raises(ScenarioError, match="overlap"):
        buvc.partition(sc, robots=Robots.make([[1.0, 1.0], [1.1, 1.0]], radius=0.1))
    assert buvc.partition(sc, robots=Robots.make([[1.0, 1.0], [4.0, 1.0]])).n == 2


def test_many_tiny_circle_obstacles_are_fast(tmp_path):
    import time

    rng = np.random.default_rng(0)
    pts = rng.uniform(0.5, 9.5, (20_000, 2))
    lines = ["domain: {rectangle: [0, 0, 10, 10]}", "robots: {positions: [[1, 1], [5, 5]]}"]
    lines += ["grid: {resolution: 0.05}", "obstacles:"]
    lines += [f"  - circle: {{center: [{x:.6f}, {y:.6f}], radius: 1.0e-9}}" for x, y in pts]
    path = tmp_path / "dust.yaml"
    path.write_text("\n".join(lines) + "\n")
    sc = buvc.load(str(path))
    t0 = time.process_time()
    part = buvc.partition(sc)
    assert time.process_time() - t0 < 10.0
    assert part.areas.sum() == pytest.approx(100.0, rel=1e-2)  # grid points


def test_circle_test_by_tree_equals_the_loop():
    from buvc.world.environment import _in_circles

    rng = np.random.default_rng(1)
    centres = rng.uniform(0, 10, (300, 2))
    radii = rng.uniform(0.01, 0.6, 300)
    x, y = rng.uniform(0, 10, (2, 5000))
    # points exactly on a circle count as outside, as the loop's >= says
    x[:300], y[:300] = centres[:, 0] + radii, centres[:, 1]
    loop = np.zeros(x.shape, bool)
    for c, r in zip(centres, radii, strict=True):
        loop |= (x - c[0]) ** 2 + (y - c[1]) ** 2 < r * r
    assert np.array_equal(_in_circles(x, y, centres, radii), loop)


def test_a_500_m_site_with_default_settings(tmp_path, capsys):
    path = tmp_path / "site.yaml"
    path.write_text(
        "domain: {rectangle: [0, 0, 500, 300]}\n"
        "robots: {positions: [[50, 50], [250, 150], [400, 250]]}\n"
    )
    sc = buvc.load(str(path))
    assert sc.resolution == 0.5 and sc.stop.tolerance == pytest.approx(0.1)
    assert main(["run", str(path), "--quiet", "--max-iterations", "20", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["iterations"] == 20 and s["min_pair_gap"] > 0


def test_too_fine_a_grid_names_one_that_fits(capsys):
    from buvc.config.checks import MAX_GRID_POINTS

    assert main(["cells", "paper-2", "--set", "grid.resolution=1e-5"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "or coarser" in err[0]
    fit = float(err[0].split("use ")[1].split()[0])
    sc = buvc.load("paper-2")
    w = sc.environment.bounds[2] - sc.environment.bounds[0]
    d = sc.environment.bounds[3] - sc.environment.bounds[1]
    assert np.ceil(w / fit) * np.ceil(d / fit) <= MAX_GRID_POINTS


def test_robust_example_converges_with_a_tolerance_above_the_error(capsys):
    args = ["run", "paper-2", "--quiet", "--json", "--set", "localization.model=uniform"]
    args += ["--set", "localization.bound=0.4", "--set", "cells.kind=robust"]
    assert main([*args, "--set", "stop.tolerance=0.15"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["converged"] and s["iterations"] < 200 and s["min_pair_gap"] >= 0
    # The default tolerance is below what the error lets the stop rule see.
    assert main([*args, "--max-iterations", "150"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert not s["converged"] and "0.005" in s["outcome"]


def test_a_team_too_large_for_the_memory_is_refused_before_work(tmp_path):
    import os
    import subprocess
    import sys
    import time

    k = 70  # 4900 robots on a 1 m lattice
    g = np.arange(k) + 0.5
    xy = np.array(np.meshgrid(g, g)).reshape(2, -1).T
    lines = [f"domain: {{rectangle: [0, 0, {k}, {k}]}}", "grid: {resolution: 0.5}"]
    lines += ["robots:", "  positions:"] + [f"    - [{x}, {y}]" for x, y in xy]
    path = tmp_path / "crowd.yaml"
    path.write_text("\n".join(lines) + "\n")
    env = {**os.environ, "BUVC_MEMORY_LIMIT": "200M"}
    t0 = time.monotonic()
    done = subprocess.run(
        [sys.executable, "-m", "buvc", "run", str(path)], env=env, capture_output=True, text=True
    )
    assert time.monotonic() - t0 < 30  # the load; no iteration runs
    assert done.returncode == 2 and "Traceback" not in done.stderr
    err = done.stderr.strip().splitlines()
    assert len(err) == 1 and "a team of 4900 robots" in err[0] and "robots fit" in err[0]
    fit = int(err[0].split("at most ")[1].split()[0])
    from buvc.preflight import team_bytes

    assert team_bytes(fit, 500) <= 200 * 2**20 < team_bytes(4900, 500)


def test_report_footer_counts_the_runs_kept(tmp_path, capsys):
    out = tmp_path / "p"
    base = ["paper", "--out", str(out), "--no-figures", "--no-campaign", "--quiet", "--jobs", "1"]
    assert main([*base, "--only", "paper-2", "--only", "paper-1"]) == 0
    assert "_This job ran all 2 runs in" in (out / "report.md").read_text()
    assert main([*base, "--force", "--only", "paper-1"]) == 0
    footer = (out / "report.md").read_text().strip().splitlines()[-1]
    assert footer.startswith("_This job ran 1 of these 2 runs, in ") and "1 were kept" in footer


def test_the_two_strategies_figures_have_different_titles():
    from buvc.viz.figure import _title

    titles = {
        s: _title(
            buvc.run(buvc.load("u-turn", [f"obstacle_strategy={s}", "stop.max_iterations=2"])), 200
        )
        for s in ("paper", "project")
    }
    assert titles["paper"] != titles["project"] and "paper strategy" in titles["paper"]


def test_progress_bar_and_run_lines_do_not_share_a_terminal_line(tmp_path):
    """In a terminal (a pty: stdout and stderr on one screen) each run's line starts on a
    line of its own, not after the bar's text."""
    import os
    import pty
    import subprocess
    import sys

    leader, follower = pty.openpty()
    cmd = [sys.executable, "-m", "buvc", "paper", "--out", str(tmp_path / "p"), "--no-figures"]
    cmd += ["--no-campaign", "--only", "paper-2", "--only", "paper-1", "--jobs", "1"]
    proc = subprocess.Popen(cmd, stdin=follower, stdout=follower, stderr=follower)
    os.close(follower)
    chunks = []
    while True:
        try:
            data = os.read(leader, 4096)
        except OSError:
            break
        if not data:
            break
        chunks.append(data)
    assert proc.wait(timeout=120) == 0
    screen = b"".join(chunks).decode()
    # What a terminal shows of each line: the text after its last carriage return.
    lines = [line.rsplit("\r", 1)[-1] for line in screen.replace("\r\n", "\n").split("\n")]
    runs = [line for line in lines if "iterations, cost" in line]
    assert len(runs) == 2 and all(line.startswith("[") for line in runs), lines


@pytest.mark.parametrize("after", [0.0, 0.15])
def test_ctrl_c_while_buvc_swarm_itself_loads(after):
    """Ctrl-C while ``buvc swarm`` itself loads (its command modules are importing numpy,
    seen in /proc/PID/maps, and ``after`` s later) is one line and status 130: no
    import's traceback. (Before, an early Ctrl-C printed the import's traceback.)"""
    import os
    import signal
    import subprocess
    import sys
    import time

    ns = f"early{os.getpid()}x{int(after * 100)}"
    cmd = [sys.executable, "-m", "buvc", "swarm", "turtlebot-buvc", "--local", "--quiet"]
    swarm = subprocess.Popen(
        [*cmd, "--namespace", ns], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    maps = f"/proc/{swarm.pid}/maps"
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and swarm.poll() is None:
        try:
            with open(maps) as f:
                if "numpy" in f.read():
                    break
        except OSError:
            break
        time.sleep(0.002)
    time.sleep(after)
    swarm.send_signal(signal.SIGINT)
    _, err = swarm.communicate(timeout=60)
    assert swarm.returncode == 130 and "Traceback" not in err, err
    assert err.strip().splitlines() == ["buvc: interrupted"], err
