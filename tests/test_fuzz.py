"""The fuzzer of issue 14 as a test: mutated built-in scenario files through the CLI.

Hypothesis mutates a built-in's YAML (a value replaced by a hostile one, a
key removed, the text cut or a byte inserted) and runs ``buvc cells`` and a
two-iteration ``buvc run`` in-process on a coarse grid, under a memory budget
(``BUVC_MEMORY_LIMIT``). Every call must end with status 0 and strict JSON
(no NaN or infinity) or status 2 and one ``buvc: error:`` line; nothing else
(an uncaught exception fails the test). A few subprocess runs check the same
from outside, where a hang or a crash of the interpreter would show.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from buvc.cli import main
from buvc.config.builtins import builtin_names, builtin_path

NAMES = builtin_names()
HOSTILE = [
    0,
    -1,
    1,
    2.5,
    1e308,
    -1e308,
    1e-300,
    float("nan"),
    float("inf"),
    "",
    "x",
    None,
    True,
    [],
    {},
    [1e308, 1e308],
    [0, 0],
    [[0, 0], [1, 1]],
    10**40,
    -(10**40),
    [5e5, 4e6],
    {"constant": 1e-310},
    {"gaussian": {"center": [1e6, 1e6]}},
    "../../escape",
    [[1e9, 1e9]] * 3,
    [[[0]]] * 2,
]
FAST = ["--set", "stop.max_iterations=2"]


def _leaves(node, path=()):
    """Every key path of a nested YAML value (mappings and lists)."""
    yield path
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _leaves(v, (*path, k))
    elif isinstance(node, list):
        for i, v in enumerate(node[:4]):
            yield from _leaves(v, (*path, i))


def _get(raw, path):
    for step in path:
        raw = raw[step]
    return raw


def _set(raw, path, value, delete=False):
    node = raw
    for step in path[:-1]:
        node = node[step]
    if delete and isinstance(node, dict):
        del node[path[-1]]
    else:
        node[path[-1]] = value


@st.composite
def mutated(draw):
    """``(name, text)``: a built-in's file after one to three mutations."""
    name = draw(st.sampled_from(NAMES))
    path = builtin_path(name)
    raw = yaml.safe_load(path.read_text(encoding="utf-8"))
    raw.setdefault("grid", {})["resolution"] = 0.025 * _size(raw)
    for _ in range(draw(st.integers(1, 3))):
        paths = [p for p in _leaves(raw) if p]
        where = draw(st.sampled_from(paths))
        raw = copy.deepcopy(raw)
        old = _get(raw, where)
        if isinstance(old, int | float) and not isinstance(old, bool) and draw(st.booleans()):
            # A plausible change explores valid scenarios too (most hostile ones are refused).
            _set(raw, where, old * draw(st.sampled_from([0.5, 0.9, 1.1, 2.0, 10.0, -1.0])))
        else:
            _set(raw, where, draw(st.sampled_from(HOSTILE)), delete=draw(st.booleans()))
    text = yaml.safe_dump(raw, allow_unicode=True)
    cut = draw(st.sampled_from(["none", "truncate", "insert"]))
    if cut != "none":
        at = draw(st.integers(0, len(text)))
        char = draw(st.sampled_from(["\x00", "\t", ":", "[", "&a", "*a", "\ufeff", "- "]))
        text = text[:at] if cut == "truncate" else text[:at] + char + text[at:]
    return name, text, path.parent


def _size(raw) -> float:
    rect = raw.get("domain", {}).get("rectangle")
    return float(max(rect[2] - rect[0], rect[3] - rect[1])) if rect else 5.0


def _strict(text: str):
    def bad(token):
        raise AssertionError(f"non-finite number {token} in the JSON")

    return json.loads(text, parse_constant=bad)


def _call(argv) -> tuple[int, str, str]:
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def _check(code: int, out: str, err: str, folder: Path | None = None) -> None:
    assert "Traceback" not in err, err
    if code == 2:
        lines = err.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("buvc: error: "), err
        return
    assert code == 0, (code, err)
    _strict(out)
    for f in folder.glob("*.json") if folder else ():
        _strict(f.read_text())


@settings(
    max_examples=30,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
@given(mutated())
def test_mutated_builtins_give_json_or_one_error_line(case):
    name, text, folder = case
    os.environ["BUVC_MEMORY_LIMIT"] = "512M"
    try:
        with tempfile.TemporaryDirectory() as tmp:
            # Beside the built-ins' own folder layout: maps are found relative to it.
            scenario = Path(tmp) / f"{name}.yaml"
            scenario.write_text(text, encoding="utf-8")
            for sub in ("maps",):
                if (folder / sub).is_dir():
                    (Path(tmp) / sub).symlink_to(folder / sub)
            _check(*_call(["cells", str(scenario), "--json", *FAST]))
            out = Path(tmp) / "out"
            _check(
                *_call(["run", str(scenario), "--json", "--quiet", "--out", str(out), *FAST]),
                out if out.is_dir() else None,
            )
    finally:
        del os.environ["BUVC_MEMORY_LIMIT"]


def test_mutated_builtins_in_subprocesses(tmp_path):
    """A few mutated files through the real interpreter: no crash, no hang."""
    texts = {
        "paper-5": lambda t: t.replace("radius: 0.2", "radius: 1e308"),
        "u-turn": lambda t: t[: len(t) // 2],
        "paper-2": lambda t: t.replace("max_iterations", "max_iterations: 2\n  x_max_iter"),
    }
    env = {
        **os.environ,
        "PYTHONPATH": str(Path(__file__).parents[1] / "src"),
        "BUVC_MEMORY_LIMIT": "512M",
    }
    procs = []
    for name, mutate in texts.items():
        path = tmp_path / f"{name}.yaml"
        path.write_text(mutate(builtin_path(name).read_text(encoding="utf-8")))
        procs.append(
            subprocess.Popen(
                [
                    sys.executable,
                    "-m",
                    "buvc",
                    "run",
                    str(path),
                    "--json",
                    "--quiet",
                    "--max-iterations",
                    "2",
                    "--set",
                    "grid.resolution=0.1",
                ],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
                text=True,
                env=env,
            )
        )
    for p in procs:
        out, err = p.communicate(timeout=120)
        _check(p.returncode, out, err)
