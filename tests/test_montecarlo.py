"""`buvc montecarlo`: seeded trials, Parquet rows, resume, the local pool and Dask."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time

import numpy as np
import pyarrow.parquet as pq
import pytest

import buvc
from buvc.cli import main
from buvc.engines.protocol import make_engine
from buvc.errors import MonteCarloError
from buvc.experiments import montecarlo as mc
from buvc.experiments.trial_store import COLUMNS, TrialStore, campaign_config

# A CI-sized world: 4 robots in a 2 x 2 room, 10 x 10 grid, one Lloyd jump of up
# to 0.3 (about a whole cell) from a random start, uniform localisation error up to 0.15.
TINY = {
    "name": "tiny",
    "domain": {"rectangle": [0, 0, 2, 2]},
    "robots": {
        "defaults": {"radius": 0.15, "uncertainty": 1.0},
        "positions": [[0.5, 0.5], [1.0, 0.5], [0.5, 1.0], [1.0, 1.0]],
    },
    "cells": {"kind": "robust"},
    "grid": {"resolution": 0.2},
    "controller": {"type": "lloyd", "max_speed": 3.0},
    "stop": {"max_iterations": 1},
    "localization": {"model": "uniform", "bound": 0.15},
}
ROW_KEYS = [c for c in COLUMNS if c != "seconds"]


def tiny(kind="robust", **over):
    raw = json.loads(json.dumps(TINY))
    raw["cells"]["kind"] = kind
    for k, v in over.items():
        raw[k] = v
    return buvc.load(raw)


def same_rows(a, b):
    assert [r["seed"] for r in a] == [r["seed"] for r in b]
    for x, y in zip(a, b, strict=True):
        assert {k: x[k] for k in ROW_KEYS} == {k: y[k] for k in ROW_KEYS}


@pytest.mark.parametrize("half", [0, 1])
def test_robust_cells_1000_trials_no_true_contact_buvc_touches(half):
    """The goal in CI size: 1,000 seeded trials (two halves, one per xdist worker) of
    bounded error with robust cells and no true contact; the same starts and draws
    with plain BUVC cells do touch."""
    sc = tiny()
    eng = make_engine(sc)
    seeds = range(500 * half, 500 * half + 500)
    rows = [mc.trial(sc, s, eng) for s in seeds]
    assert sum(r["contact"] for r in rows) == 0
    assert min(r["min_pair_gap"] for r in rows) >= -mc.CONTACT_TOL
    assert min(r["min_clearance"] for r in rows) >= -mc.CONTACT_TOL
    plain = tiny("buvc")
    touched = sum(mc.trial(plain, s, eng)["contact"] for s in seeds[:25])
    assert touched > 0


def test_starts_are_free_apart_and_seeded():
    sc = tiny()
    a = mc.random_starts(sc, np.random.default_rng(1))
    b = mc.random_starts(sc, np.random.default_rng(1))
    assert np.array_equal(a, b)
    assert buvc.core.metrics.min_pair_gap(a, sc.robots.radii) > 0
    assert (sc.environment.clearance(a) > sc.robots.radii).all()


def test_no_room_is_a_clear_error():
    corners = [[0.25, 0.25], [0.75, 0.25], [0.25, 0.75], [0.75, 0.75]]
    sc = buvc.load(
        {
            "domain": {"rectangle": [0, 0, 1, 1]},
            "robots": {"defaults": {"radius": 0.24}, "positions": corners},
        }
    )
    with pytest.raises(MonteCarloError, match="no room"):
        mc.random_starts(sc, np.random.default_rng(0))


def test_pool_equals_serial_and_parquet_holds_every_row(tmp_path):
    sc = tiny()
    serial = mc.run_trials(sc, range(12), workers=1)
    store = TrialStore(tmp_path / "c", campaign_config(sc), resume=False)
    pooled = mc.run_trials(sc, range(12), workers=2, store=store)
    rows = store.close()
    same_rows(serial.rows, pooled.rows)
    same_rows(serial.rows, rows)
    table = pq.read_table(tmp_path / "c" / "trials.parquet")
    assert table.num_rows == 12 and table.column_names == list(COLUMNS)
    assert not (tmp_path / "c" / "trials.parts").exists()


def test_cli_json_resume_and_errors(tmp_path, capsys):
    path = tmp_path / "tiny.yaml"
    path.write_text(json.dumps(TINY))
    out = tmp_path / "run"
    args = [
        "montecarlo",
        str(path),
        "--trials",
        "6",
        "--out",
        str(out),
        "--json",
        "--quiet",
        "--workers",
        "1",
    ]
    assert main(args) == 0
    first = json.loads(capsys.readouterr().out)
    assert first["trials"] == 6 and first["contacts"] == 0
    assert first["contact_rate_95"][0] == 0.0 and 0.3 < first["contact_rate_95"][1] < 0.5
    assert first["contact_rate_95_method"] == "clopper-pearson"
    assert set(first["iterations"]) >= {"min", "median", "max"}
    # Existing results are never overwritten silently ...
    assert main(args) == 2
    assert "--resume" in capsys.readouterr().err
    # ... --resume runs only the missing seeds ...
    assert main([*args[:3], "9", *args[4:], "--resume"]) == 0
    more = json.loads(capsys.readouterr().out)
    assert more["trials"] == 9 and more["ran"] == 3
    assert pq.read_table(out / "trials.parquet").column("seed").to_pylist() == list(range(9))
    # ... and refuses a different campaign.
    assert main([*args, "--resume", "--set", "localization.bound=0.1"]) == 2
    assert "cannot resume" in capsys.readouterr().err
    assert main(["montecarlo", str(path), "--trials", "0"]) == 2
    assert (
        main(
            [
                "montecarlo",
                str(path),
                "--trials",
                "2",
                "--scheduler",
                "nonsense://x",
                "--out",
                str(tmp_path / "x"),
                "--quiet",
            ]
        )
        == 2
    )
    assert "Dask scheduler" in capsys.readouterr().err


def test_interrupted_campaign_keeps_finished_trials(tmp_path):
    sc = tiny()
    store = TrialStore(tmp_path, campaign_config(sc))
    seen = []

    def stop_after_five(row):
        seen.append(row)
        if len(seen) == 5:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        mc.run_trials(sc, range(20), workers=1, store=store, on_row=stop_after_five)
    store.flush()
    again = TrialStore(tmp_path, campaign_config(sc), resume=True)
    assert again.seeds == {r["seed"] for r in seen}
    done = mc.run_trials(sc, range(20), workers=1, store=again)
    assert done.ran == 15 and len(again.close()) == 20


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture
def dask_cluster(tmp_path):
    """A Dask scheduler and two workers, each its own process, on loopback."""
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
    dask = [sys.executable, "-m", "distributed.cli.dask_scheduler"]
    procs = [
        subprocess.Popen(
            [*dask, "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
            env=env,
            cwd=tmp_path,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
    ]
    worker = [
        sys.executable,
        "-m",
        "distributed.cli.dask_worker",
        address,
        "--nthreads",
        "1",
        "--no-dashboard",
        "--local-directory",
        str(tmp_path),
    ]
    procs += [
        subprocess.Popen(
            worker, env=env, cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
        )
        for _ in range(2)
    ]
    try:
        from distributed import Client

        deadline = time.monotonic() + 60
        while True:
            try:
                with Client(address, timeout="2s") as c:
                    if len(c.scheduler_info()["workers"]) == 2:
                        break
            except OSError:
                pass
            if time.monotonic() > deadline:
                pytest.fail("the Dask cluster did not come up in 60 s")
            time.sleep(0.3)
        yield address
    finally:
        for p in procs[::-1]:  # workers first; nothing in them needs a clean exit
            p.kill()
            p.wait(10)


def test_dask_cluster_equals_local_run(dask_cluster, tmp_path):
    sc = tiny("buvc")
    local = mc.run_trials(sc, range(30), workers=1)
    store = TrialStore(tmp_path / "d", campaign_config(sc))
    remote = mc.run_trials(sc, range(30), scheduler=dask_cluster, store=store)
    same_rows(local.rows, remote.rows)
    same_rows(local.rows, store.close())
    assert remote.workers == 2
    assert sum(r["contact"] for r in remote.rows) > 0  # the rows are not all alike
