"""Issue 14: every bad input, path or resource is one line before any work.

Each case calls the real command line (``buvc.cli.main``) in-process and
checks: exit status 2, exactly one line ``buvc: error: ...`` on stderr, no
traceback, and that nothing was written. Interruption and broken pipes run
the CLI in real subprocesses.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from buvc.cli import main
from buvc.config import load as config
from buvc.errors import ScenarioError
from buvc.outputs import atomic_path, safe_name, write_text

FAST = ["--set", "grid.resolution=0.05", "--max-iterations", "2", "--quiet"]


def fails(capsys, *argv, words=()):
    """Run the CLI; assert one error line (exit 2) containing ``words``; return it."""
    code = main(list(argv))
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert code == 2, (code, err)
    assert len(lines) == 1 and lines[0].startswith("buvc: error: "), err
    assert "Traceback" not in err
    for w in words:
        assert w in lines[0], (w, lines[0])
    return lines[0]


def yaml_file(tmp_path, text, name="s.yaml"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return str(path)


BODY = (
    "domain: {rectangle: [0, 0, 5, 5]}\nrobots: {defaults: {radius: 0.1}, positions: "
    "[[1, 1], [3, 3]]}\n"
)


# --------------------------------------------------------------------------- output paths


def test_out_is_a_file_refused_before_the_run(tmp_path, capsys):
    afile = tmp_path / "afile"
    afile.write_text("mine")
    t0 = time.perf_counter()
    # paper-3 runs 2000 iterations on a 1000 x 1000 grid: refused long before.
    fails(capsys, "run", "paper-3", "--out", str(afile), "--quiet", words=["is a file"])
    assert time.perf_counter() - t0 < 10
    fails(
        capsys,
        "run",
        "paper-3",
        "--out",
        str(afile / "sub"),
        "--quiet",
        words=["cannot be created", "is a file"],
    )
    fails(capsys, "paper", "--out", str(afile), "--only", "paper-1", words=["is a file"])
    assert afile.read_text() == "mine"


@pytest.mark.skipif(os.geteuid() != 0 or not os.path.isdir("/sys"), reason="needs /sys as root")
def test_unwritable_out_refused_before_the_run(capsys):
    fails(
        capsys,
        "run",
        "paper-3",
        "--out",
        "/sys/buvc-x",
        "--plot",
        "--quiet",
        words=["cannot write there"],
    )


def test_existing_output_refused_unless_force_and_stale_files_removed(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["run", "paper-1", "--out", str(out), "--plot", *FAST]) == 0
    capsys.readouterr()
    before = (out / "metrics.json").read_bytes()
    fails(capsys, "run", "paper-1", "--out", str(out), *FAST, words=["--force", "metrics.json"])
    assert (out / "metrics.json").read_bytes() == before
    assert main(["run", "paper-2", "--out", str(out), "--force", *FAST]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "summary.md"]
    assert json.loads((out / "metrics.json").read_text())["summary"]["scenario"] == "paper-2"


def test_scenario_names_become_safe_file_names(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path / "..")
    work = tmp_path / "w"
    work.mkdir()
    monkeypatch.chdir(work)
    assert main(["run", "paper-1", "--set", "name=../../x", "--plot", *FAST]) == 0
    written = sorted(str(p.relative_to(work)) for p in work.rglob("*") if p.is_file())
    assert written == ["buvc-out/x/figure.png", "buvc-out/x/metrics.json", "buvc-out/x/summary.md"]
    assert safe_name("/abs/y") == "abs_y" and safe_name("..") == "scenario"
    assert safe_name("a b/c") == "a_b_c"


def test_atomic_write_keeps_the_old_file_on_failure(tmp_path):
    target = tmp_path / "metrics.json"
    write_text(target, "old")
    with pytest.raises(KeyboardInterrupt), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise KeyboardInterrupt
    assert target.read_text() == "old"
    assert [p.name for p in tmp_path.iterdir()] == ["metrics.json"]


# --------------------------------------------------------------------------- missing extras


def test_plot_without_matplotlib_refused_before_the_run(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    fails(
        capsys,
        "run",
        "paper-3",
        "--out",
        str(tmp_path / "o"),
        "--plot",
        "--quiet",
        words=["pip install 'buvc[plot]'"],
    )
    assert not (tmp_path / "o").exists()


def test_dds_hint_is_quoted_for_every_shell(capsys, monkeypatch):
    # As if Cyclone DDS were not installed (also when another test imported it).
    for mod in ["cyclonedds", *(m for m in sys.modules if m.startswith("cyclonedds."))]:
        monkeypatch.setitem(sys.modules, mod, None)
    for mod in [m for m in sys.modules if m.startswith("buvc.comms.dds")]:
        monkeypatch.delitem(sys.modules, mod)
    fails(capsys, "swarm", "paper-1", "--local", words=["pip install 'buvc[dds]'"])


# --------------------------------------------------------------------------- memory


def test_grid_too_large_for_memory_names_a_resolution_that_fits(capsys, monkeypatch):
    monkeypatch.setenv("BUVC_MEMORY_LIMIT", "1G")
    line = fails(
        capsys,
        "cells",
        "paper-1",
        "--resolution",
        "5e-4",
        words=["needs about 4.", "GB", "use 0.0012 or coarser"],
    )
    assert "1 GB available" in line
    fails(
        capsys,
        "run",
        "paper-1",
        "--set",
        "grid.resolution=5e-4",
        "--quiet",
        words=["grid.resolution 0.0005", "coarser"],
    )


def test_narrow_density_refused_for_the_exact_engine(capsys, monkeypatch, tmp_path):
    monkeypatch.setenv("BUVC_MEMORY_LIMIT", "2G")
    fails(
        capsys,
        "cells",
        "paper-4",
        "--engine",
        "exact",
        "--set",
        "density.gaussian.delta=1e8",
        words=["exact engine", "triangles", "--engine grid"],
    )
    # The engine itself refuses, before any quadrature, wherever it is built.
    import buvc
    from buvc.errors import ResourceError

    narrow = buvc.load("paper-4", ["density.gaussian.delta=1e8"])
    with pytest.raises(ResourceError, match="exact engine"):
        buvc.make_engine(narrow, "exact")
    fails(
        capsys,
        "montecarlo",
        "paper-1",
        "--trials",
        "2",
        "--set",
        "grid.resolution=5e-4",
        "--out",
        str(tmp_path / "mc"),
        words=["grid.resolution 0.0005", "coarser"],
    )
    assert not (tmp_path / "mc").exists()


def test_robots_piled_at_one_point_refused_without_pair_enumeration():
    import tracemalloc

    raw = {
        "domain": {"rectangle": [0, 0, 100, 100]},
        "robots": {"defaults": {"radius": 0.01}, "positions": np.full((20_000, 2), 50.0)},
    }
    tracemalloc.start()
    with pytest.raises(ScenarioError, match="robots 0 and 1 are both at"):
        config.load(raw)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 400e6  # its n^2 / 2 = 2e8 pairs would need 3 GB


# --------------------------------------------------------------------------- YAML and numbers


def _bomb() -> str:
    lines = ["a0: &a0 [1, 1, 1, 1, 1, 1, 1, 1, 1]"]
    lines += [f"a{i}: &a{i} [{', '.join([f'*a{i - 1}'] * 9)}]" for i in range(1, 9)]
    return "\n".join(lines) + "\n" + BODY


@pytest.mark.parametrize(
    "text, words",
    [
        (_bomb(), ["aliases expand", "4.9e+08"]),
        ("a: &x [*x]\n" + BODY, ["*x", "contains itself"]),
        ("domain: " + "[" * 5000 + "]" * 5000 + "\n", ["nested more than 64"]),
        ("domain: {rectangle: [0, 0, 5, 5]}\x00\n", ["#x0000", "line 1"]),
        ("seed: " + "9" * 5000 + "\n" + BODY, ["5000 digits"]),
        (BODY + "seed: 1e30\n", ["seed", "<= 9223372036854775807"]),
    ],
    ids=[
        "alias-bomb",
        "recursive-alias",
        "deep-nesting",
        "nul-byte",
        "5000-digit-seed",
        "huge-seed",
    ],
)
def test_hostile_yaml_is_one_line(tmp_path, capsys, text, words):
    t0 = time.perf_counter()
    fails(capsys, "cells", yaml_file(tmp_path, text), words=words)
    assert time.perf_counter() - t0 < 5


def test_undecodable_file_is_one_line(tmp_path, capsys):
    path = tmp_path / "latin1.yaml"
    path.write_bytes(BODY.encode() + b"name: caf\xe9\n")
    fails(capsys, "cells", str(path), words=["cannot read the file", "utf-8"])


@pytest.mark.parametrize(
    "override, words",
    [
        ("domain.rectangle=[-1e308, -1e308, 1e308, 1e308]", ["domain.rectangle[0]", "too large"]),
        ("cells.cell_range=1e308", ["cells.cell_range", "too large"]),
        ("density={constant: 1e308}", ["density.constant", "too large"]),
        ("density={gaussian: {center: [1000, 1000]}}", ["density", "underflows"]),
        ("density={mixture: [{center: [500, 500], sigma: 1, weight: 1e99}]}", ["underflows"]),
        ("grid.resolution=1e-300", ["grid.resolution", "grid points"]),
        ("domain.rectangle=[1e8, 1e8, 100000000.5, 100000000.5]", ["too small for coordinates"]),
        ("robots.positions[0]=[1e300, 1]", ["robots.positions[0][0]", "too large"]),
    ],
    ids=[
        "rectangle-1e308",
        "cell-range-1e308",
        "density-1e308",
        "gaussian-underflow",
        "mixture-underflow",
        "resolution-1e-300",
        "tiny-region-far-away",
        "position-1e300",
    ],
)
def test_overflowing_numbers_are_one_line(capsys, override, words):
    fails(capsys, "cells", "paper-1", "--set", override, words=words)


def test_settings_that_break_the_safety_argument_are_refused(capsys):
    # The paper's cell range r_c / 2 = 1 (radius 0.2, dt 0.1) with long steps.
    paper = [
        "cells",
        "paper-3",
        "--set",
        "cells.cell_range=1.0",
        "--set",
        "controller.dt=0.1",
        "--set",
        "controller.type=lloyd",
    ]
    line = fails(
        capsys,
        *paper,
        "--set",
        "controller.max_speed=10",
        words=["unsafe", "cells.cell_range <= 0.8", "controller.max_speed <= 8"],
    )
    assert line.startswith("buvc: error: --set: ")
    assert main([*paper, "--set", "controller.max_speed=8", "--resolution", "0.1", "--json"]) == 0


# --------------------------------------------------------------------------- processes


def _cli(*argv, **kw):
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parents[1] / "src")}
    return subprocess.Popen(
        [sys.executable, "-m", "buvc", *argv],
        env=env,
        text=True,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        **kw,
    )


def test_broken_pipe_is_quiet():
    read, write = os.pipe()
    os.close(read)
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parents[1] / "src")}
    proc = subprocess.run(
        [sys.executable, "-m", "buvc", "scenarios"],
        stdout=write,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        timeout=60,
    )
    os.close(write)
    assert proc.returncode == 141 and proc.stderr == ""


def _wait_cpu(proc, seconds: float) -> None:
    """Wait until a process has used ``seconds`` of CPU (a fair clock on a loaded machine)."""
    tick = os.sysconf("SC_CLK_TCK")
    while proc.poll() is None:
        fields = Path(f"/proc/{proc.pid}/stat").read_text().split(")")[-1].split()
        if (int(fields[11]) + int(fields[12])) / tick >= seconds:
            return
        time.sleep(0.05)
    raise AssertionError(f"the command ended before it was interrupted: {proc.communicate()}")


def _children(pid: int) -> list[int]:
    path = Path(f"/proc/{pid}/task/{pid}/children")
    return [int(c) for c in path.read_text().split()] if path.exists() else []


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_interrupted_run_exits_fast_and_keeps_earlier_outputs(tmp_path, sig):
    out = tmp_path / "o"
    assert main(["run", "paper-1", "--out", str(out), *FAST]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    # A long run: a 1250 x 1250 grid and a tolerance no run reaches.
    proc = _cli(
        "run",
        "paper-4",
        "--out",
        str(out),
        "--force",
        "--quiet",
        "--set",
        "grid.resolution=0.004",
        "--set",
        "stop.tolerance=1e-15",
        "--max-iterations",
        "100000",
    )
    _wait_cpu(proc, 1.2)  # inside main (its handlers installed), loading or running
    t0 = time.perf_counter()
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=30)
    assert time.perf_counter() - t0 < 2.0
    assert proc.returncode == 128 + sig and err.strip() == "buvc: interrupted", (
        proc.returncode,
        err,
    )
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def _paper_one_of_two(out):
    """``buvc paper`` of paper-1 and paper-2 on one worker, after its first run finished:
    the process, that run's line and the worker processes (the other run is going)."""
    proc = _cli(
        "paper",
        "--out",
        str(out),
        "--only",
        "paper-1",
        "--only",
        "paper-2",
        "--jobs",
        "1",
        "--no-figures",
    )
    first = proc.stdout.readline()
    assert first.startswith("[1/2]"), (first, proc.stderr.read() if not first else "")
    workers = _children(proc.pid)
    assert workers
    return proc, first, workers


def test_paper_worker_killed_from_outside_is_one_error_line(tmp_path):
    """A worker that dies (SIGKILL) ends ``buvc paper`` with one line, not a hang; the
    finished run is kept and reported."""
    out = tmp_path / "rep"
    proc, first, workers = _paper_one_of_two(out)
    t0 = time.perf_counter()
    for w in workers:
        os.kill(w, signal.SIGKILL)
    _, err = proc.communicate(timeout=60)
    assert time.perf_counter() - t0 < 10.0
    assert proc.returncode == 2 and err.count("\n") == 1, (proc.returncode, err)
    assert err.startswith("buvc: error: paper: a worker process ended abruptly"), err
    assert "1 of 2 runs finished" in err
    done = first.split()[1]
    assert sorted(p.name for p in out.iterdir()) == sorted([done, "report.md", "summary.json"])


def test_interrupted_paper_stops_workers_and_keeps_finished_runs(tmp_path):
    out = tmp_path / "rep"
    proc, first, workers = _paper_one_of_two(out)  # the other run is going
    t0 = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    assert time.perf_counter() - t0 < 2.0
    assert proc.returncode == 130 and "interrupted: 1 of 2 runs finished" in err, err
    assert not any(_alive(w) for w in workers)
    done = first.split()[1]
    assert sorted(p.name for p in out.iterdir()) == sorted([done, "report.md", "summary.json"])
    report = (out / "report.md").read_text()
    assert "Interrupted" in report and done in report
    # The earlier report is refused without --force, and --force keeps the runs not redone.
    again = _cli("paper", "--out", str(out), "--only", done)
    _, err = again.communicate(timeout=60)
    assert again.returncode == 2 and err.count("\n") == 1 and "--force" in err
    other = "paper-2" if done == "paper-1" else "paper-1"
    assert (
        main(["paper", "--out", str(out), "--only", other, "--force", "--no-figures", "--quiet"])
        == 0
    )
    entries = json.loads((out / "summary.json").read_text())
    assert sorted(e["scenario"] for e in entries) == sorted([done, other])
    assert "Interrupted" not in (out / "report.md").read_text()
