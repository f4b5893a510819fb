"""Every user mistake through the real CLI: exit 2, one line on stderr, no traceback.

Each bad input runs ``python -m buvc`` in a subprocess (a few at a time, in one
module-scoped fixture, to keep the suite fast). The last section checks the
happy paths of ``buvc cells`` and ``buvc scenarios`` in-process.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field

import numpy as np
import pytest

import buvc
from buvc.cli import main
from buvc.engines.partition import Partition

GOOD = """\
name: good
domain:
  rectangle: [0, 0, 5, 5]
robots:
  defaults: {radius: 0.2, uncertainty: 0.5}
  positions:
    - [1, 1]
    - [2, 2]
    - [3, 3]
    - [4, 1]
"""
LISTED = """\
domain: {rectangle: [0, 0, 5, 5]}
robots:
  defaults: {radius: 0.2}
  list:
    - {position: [1, 1], uncertainty: 0.3}
    - {position: [3, 3], uncertainty: -0.1}
"""
BOWTIE = "[[0, 0], [5, 5], [5, 0], [0, 5]]"


@dataclass(frozen=True)
class Case:
    id: str
    text: str | None  # the scenario file {file}; None: no file is written
    words: tuple[str, ...]  # must all appear in the error line ({file} is substituted)
    args: tuple[str, ...] = ("cells", "{file}")
    files: dict = field(default_factory=dict)  # other files in the same folder


def case(id, text, *words, args=("cells", "{file}"), files=None):
    return Case(id, text, words, tuple(args), files or {})


def sub(old, new):
    assert old in GOOD
    return GOOD.replace(old, new)


FILE = "{file}"
CASES = [
    case("unknown-key", GOOD + "densty: 1\n", FILE, "densty", "did you mean 'density'?"),
    case(
        "unknown-nested-key",
        GOOD + "cells: {knd: buvc}\n",
        FILE,
        "cells.knd",
        "did you mean 'kind'?",
        "line 11",
    ),
    case(
        "wrong-type",
        GOOD + "cells: {communication_range: far}\n",
        FILE,
        "cells.communication_range",
        "must be a number",
    ),
    case("wrong-section-type", GOOD + "stop: 5\n", FILE, "stop", "must be a mapping"),
    case(
        "lambda-above-1",
        sub("uncertainty: 0.5", "uncertainty: 1.5"),
        FILE,
        "robots.defaults.uncertainty",
        "[0, 1]",
    ),
    case("lambda-negative-in-list", LISTED, FILE, "robots.list[1].uncertainty", ">= 0"),
    case(
        "negative-radius",
        sub("radius: 0.2", "radius: -0.2"),
        FILE,
        "robots.defaults.radius",
        ">= 0",
    ),
    case("resolution-zero", GOOD + "grid: {resolution: 0}\n", FILE, "grid.resolution", "> 0"),
    case("nan", GOOD + "controller: {kp: .nan}\n", FILE, "controller.kp", "finite"),
    case(
        "inf",
        GOOD + "obstacles:\n  - circle: {center: [3, 4], radius: .inf}\n",
        FILE,
        "obstacles[0].circle.radius",
        "finite",
    ),
    case(
        "empty-robot-list",
        "domain: {rectangle: [0, 0, 5, 5]}\nrobots: {positions: []}\n",
        FILE,
        "robots.positions",
        "empty",
    ),
    case("no-robots", "domain: {rectangle: [0, 0, 5, 5]}\n", FILE, "missing required key 'robots'"),
    case(
        "robot-outside",
        sub("- [4, 1]", "- [6, 1]"),
        FILE,
        "robots.positions[3]",
        "robot 3 at (6, 1)",
        "outside the region",
        "line 10",
    ),
    case(
        "robot-in-obstacle",
        GOOD + "obstacles:\n  - circle: {center: [3, 3], radius: 0.5}\n",
        FILE,
        "robots.positions[2]",
        "robot 2",
        "inside obstacles[0]",
    ),
    case(
        "robot-overlaps-boundary",
        sub("- [4, 1]", "- [4.9, 1]"),
        FILE,
        "robots.positions[3]",
        "region's boundary",
    ),
    case(
        "robots-overlap",
        sub("- [2, 2]", "- [1.2, 1.1]"),
        FILE,
        "robots.positions[0]",
        "robots 0 and 1 overlap",
        "robots.positions[1]",
    ),
    case(
        "domain-not-simple",
        sub("rectangle: [0, 0, 5, 5]", f"polygon: {BOWTIE}"),
        FILE,
        "domain.polygon",
        "not a simple polygon",
        "Self-intersection",
    ),
    case(
        "obstacle-not-simple",
        GOOD + "obstacles:\n  - polygon: [[1, 3], [2, 4], [2, 3], [1, 4]]\n",
        FILE,
        "obstacles[0].polygon",
        "not a simple polygon",
    ),
    case(
        "hole-outside",
        sub(
            "rectangle: [0, 0, 5, 5]",
            "rectangle: [0, 0, 5, 5]\n  holes: [[[6, 6], [7, 6], [7, 7]]]",
        ),
        FILE,
        "domain.holes[0]",
        "not inside the region",
    ),
    case(
        "cell-kind", GOOD + "cells: {kind: vornoi}\n", FILE, "cells.kind", "did you mean 'voronoi'?"
    ),
    case(
        "controller-type",
        GOOD + "controller: {type: unicycel}\n",
        FILE,
        "controller.type",
        "did you mean 'unicycle'?",
    ),
    case(
        "strategy",
        GOOD + "obstacle_strategy: projct\n",
        FILE,
        "obstacle_strategy",
        "did you mean 'project'?",
    ),
    case("tolerance", GOOD + "stop: {tolerance: 0}\n", FILE, "stop.tolerance", "> 0"),
    case(
        "max-iterations", GOOD + "stop: {max_iterations: 0}\n", FILE, "stop.max_iterations", ">= 1"
    ),
    case(
        "communication-range",
        GOOD + "cells: {communication_range: -2}\n",
        FILE,
        "cells.communication_range",
        "> 0",
    ),
    case(
        "cell-range",
        GOOD + "cells: {communication_range: 2, cell_range: 0}\n",
        FILE,
        "cells.cell_range",
        "> 0",
    ),
    case(
        "yaml-syntax",
        sub("rectangle: [0, 0, 5, 5]", "rectangle: [0, 0, 5, 5"),
        FILE,
        "invalid YAML",
        "line 4",
    ),
    case("duplicate-key", GOOD + "name: twice\n", FILE, "duplicate key 'name'", "line 11"),
    case("top-level-list", "- 1\n- 2\n", FILE, "mapping"),
    case("empty-file", "", FILE, "empty"),
    case("missing-file", None, FILE, "no such file"),
    case("unknown-builtin", None, "papr-2", "did you mean 'paper-2'?", args=("cells", "papr-2")),
    case(
        "missing-array-file",
        GOOD + "density: {array: {file: rho.npy}}\n",
        FILE,
        "density.array.file",
        "no such file",
        "rho.npy",
    ),
    case(
        "bad-array-file",
        GOOD + "density: {array: {file: rho.npy}}\n",
        FILE,
        "density.array.file",
        "cannot read",
        files={"rho.npy": "not numpy"},
    ),
    case(
        "set-unknown-key",
        GOOD,
        "--set",
        "cells.knd",
        "did you mean 'kind'?",
        args=("cells", "{file}", "--set", "cells.knd=voronoi"),
    ),
    case(
        "set-bad-value",
        GOOD,
        "--set",
        "cells.kind",
        "invalid YAML",
        args=("cells", "{file}", "--set", "cells.kind=[1"),
    ),
    case("set-no-equals", GOOD, "--set", "KEY=VALUE", args=("cells", "{file}", "--set", "cells")),
    case(
        "set-bad-kind",
        None,
        "--set",
        "cells.kind",
        "did you mean 'voronoi'?",
        args=("cells", "paper-1", "--set", "cells.kind=vornoi"),
    ),
    case(
        "engine",
        GOOD,
        "--engine",
        "invalid choice: 'fast'",
        args=("cells", "{file}", "--engine", "fast"),
    ),
    case(
        "resolution-negative",
        GOOD,
        "--resolution",
        "> 0",
        args=("cells", "{file}", "--resolution", "-1"),
    ),
    case(
        "resolution-text",
        GOOD,
        "--resolution",
        "expected a number",
        args=("cells", "{file}", "--resolution", "fine"),
    ),
    case(
        "resolution-too-fine",
        GOOD,
        "--resolution",
        "grid points",
        args=("cells", "{file}", "--resolution", "1e-7"),
    ),
    case(
        "plot-no-directory",
        GOOD,
        "--plot",
        "no such directory",
        args=("cells", "{file}", "--plot", "{dir}/missing/cells.png"),
    ),
    case("no-command", None, "missing command", args=()),
    case("unknown-command", None, "invalid choice: 'frobnicate'", args=("frobnicate",)),
    case("missing-scenario-argument", None, "SCENARIO", args=("cells",)),
    case("unknown-option", GOOD, "--bogus", args=("cells", "{file}", "--bogus")),
    case("unknown-builtin-show", None, "paper-9", args=("scenarios", "--show", "paper-9")),
]


def _run(root, c: Case):
    folder = root / c.id
    folder.mkdir()
    path = folder / f"{c.id}.yaml"
    if c.text is not None:
        path.write_text(c.text)
    for name, content in c.files.items():
        (folder / name).write_text(content)
    args = [a.format(file=path, dir=folder) for a in c.args]
    proc = subprocess.run(
        [sys.executable, "-m", "buvc", *args],
        capture_output=True,
        text=True,
        cwd=folder,
        timeout=120,
    )
    return proc, str(path)


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    root = tmp_path_factory.mktemp("cli")
    with ThreadPoolExecutor(max_workers=3) as pool:
        done = pool.map(lambda c: _run(root, c), CASES)
        return {c.id: r for c, r in zip(CASES, done, strict=True)}


@pytest.mark.parametrize("c", CASES, ids=lambda c: c.id)
def test_bad_input_gives_one_clean_line(c, results):
    proc, path = results[c.id]
    assert "Traceback" not in proc.stderr
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == ""
    lines = proc.stderr.splitlines()
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith("buvc: error: ")
    for w in c.words:
        assert w.format(file=path) in lines[0], lines[0]


def test_console_script_reports_errors_the_same_way(tmp_path):
    exe = shutil.which("buvc")
    if exe is None:
        pytest.skip("the buvc console script is not on PATH")
    proc = subprocess.run([exe, "cells", "papr-1"], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 2
    assert (
        proc.stderr == "buvc: error: papr-1: no such file or built-in scenario; did you "
        "mean 'paper-1'?\n"
    )


# --------------------------------------------------------------------------- in-process


def fake_partition(scenario, engine="grid", resolution=None, robots=None, labels=False):
    """A stand-in for compute_partition: cell i has area i + 1."""
    n = scenario.robots.n
    p = scenario.robots.positions
    return Partition(
        engine=engine,
        positions=p,
        areas=np.arange(1.0, n + 1),
        masses=np.arange(1.0, n + 1),
        centroids=p + 0.1,
        costs=np.full(n, 0.5),
        neighbors=tuple(tuple(j for j in range(n) if j != i) for i in range(n)),
    )


def test_plot_without_viz_is_a_clean_error(monkeypatch, capsys, tmp_path):
    monkeypatch.setitem(sys.modules, "buvc.viz", None)  # makes `import buvc.viz` fail
    monkeypatch.delattr(buvc, "viz", raising=False)
    monkeypatch.setattr("buvc.cli.cells.compute_partition", fake_partition)
    assert main(["cells", "paper-1", "--plot", str(tmp_path / "c.png")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("buvc: error: --plot is not available")


def test_plot_is_forwarded_to_viz(monkeypatch, capsys, tmp_path):
    calls = []

    class Viz:
        @staticmethod
        def plot_cells(partition, scenario, path):
            calls.append((partition.n, scenario.name, path))

    monkeypatch.setitem(sys.modules, "buvc.viz", Viz)
    monkeypatch.setattr(buvc, "viz", Viz, raising=False)
    monkeypatch.setattr("buvc.cli.cells.compute_partition", fake_partition)
    out = tmp_path / "c.png"
    assert main(["cells", "paper-2", "--json", "--plot", str(out)]) == 0
    # Drawn into a temporary file beside the target, then moved over it (atomic).
    ((n, name, path),) = calls
    assert (n, name) == (9, "paper-2") and path.parent == out.parent and path.suffix == ".png"
    assert out.exists() and not path.exists()
    json.loads(capsys.readouterr().out)


def test_file_not_found_inside_a_command_is_clean(monkeypatch, capsys):
    def missing(args):
        raise FileNotFoundError(2, "No such file or directory", "weights.npy")

    monkeypatch.setattr("buvc.cli.cells.load_scenario", missing)
    assert main(["cells", "paper-1"]) == 2
    assert capsys.readouterr().err == "buvc: error: weights.npy: no such file or directory\n"


def test_cells_json_is_exactly_one_object(monkeypatch, capsys):
    monkeypatch.setattr("buvc.cli.cells.compute_partition", fake_partition)
    assert main(["cells", "paper-3", "--json", "--set", "robots.positions[0]=[0.5, 0.5]"]) == 0
    out = capsys.readouterr().out
    data = json.loads(out)
    assert out.count("\n") == 1 and set(data) == {"engine", "cost", "robots"}
    assert data["engine"] == "grid" and data["cost"] == pytest.approx(4.5)
    assert [r["id"] for r in data["robots"]] == list(range(9))
    r0 = data["robots"][0]
    assert set(r0) == {"id", "position", "area", "mass", "centroid", "cost", "neighbors"}
    assert r0["position"] == [0.5, 0.5] and r0["neighbors"] == list(range(1, 9))


def test_cells_table(monkeypatch, capsys):
    monkeypatch.setattr("buvc.cli.cells.compute_partition", fake_partition)
    assert main(["cells", "turtlebot-buvc", "--engine", "exact"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0].startswith("turtlebot-buvc: 4 robots, exact engine, buvc cells")
    assert len(lines) == 2 + 4 and lines[2].split()[:3] == ["0", "0.3500", "4.6500"]


def test_cells_with_the_real_grid_engine(capsys):
    pytest.importorskip("buvc.engines.grid")
    assert main(["cells", "paper-2", "--json", "--resolution", "0.05"]) == 0
    data = json.loads(capsys.readouterr().out)
    areas = [r["area"] for r in data["robots"]]
    assert len(areas) == 9 and all(a > 0 for a in areas) and sum(areas) < 25.0


def test_scenarios_lists_builtins_with_descriptions(capsys):
    assert main(["scenarios"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [ln.split()[0] for ln in lines] == buvc.config.load.builtin_names()
    assert all(len(ln.split()) > 3 for ln in lines)
    assert main(["scenarios", "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    assert {d["name"] for d in listed} >= {"paper-1", "turtlebot-buvc-obstacle"}
    assert main(["scenarios", "--show", "paper-6"]) == 0
    assert "circle: {center: [2.5, 3.0], radius: 0.6}" in capsys.readouterr().out


def test_help_exits_zero(capsys):
    assert main(["--help"]) == 0
    assert "cells" in capsys.readouterr().out
