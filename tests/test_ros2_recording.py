"""``--record FILE.mcap``: read back with the ``mcap`` reader and mcap-ros2-support."""

from __future__ import annotations

import json
import subprocess
import sys
from collections import Counter

import numpy as np
import pytest

pytest.importorskip("mcap_ros2")
from mcap.reader import make_reader  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402

from buvc.cli import main  # noqa: E402

SMALL = """\
name: rec-small
domain: {rectangle: [0, 0, 2, 1]}
obstacles:
  - circle: {center: [1.0, 0.5], radius: 0.15}
density: {constant: 1.0}
robots:
  defaults: {radius: 0.05, uncertainty: 0.5}
  positions: [[0.2, 0.2], [0.2, 0.8], [0.4, 0.5]]
cells: {kind: buvc}
grid: {resolution: 0.02}
controller: {type: single_integrator, dt: 0.1, max_speed: 0.5}
stop: {tolerance: 0.01, max_iterations: 40}
"""


def read_mcap(path):
    """``(messages, attachments, header profile)``: messages as (topic, schema, encodings,
    decoded) tuples, decoded by mcap-ros2-support from the file's own ros2msg schemas."""
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        profile = reader.get_header().profile
        messages = [
            (ch.topic, schema.name, schema.encoding, ch.message_encoding, dec)
            for schema, ch, _, dec in reader.iter_decoded_messages()
        ]
        attachments = {a.name: a.data for a in reader.iter_attachments()}
    return messages, attachments, profile


def _check_recording(rec, summary):
    """The file of a run of SMALL: every topic, type and count, and the values against
    the run's own summary (decoded from the file's schemas, not buvc's)."""
    k = summary["iterations"] + 1
    messages, attachments, profile = read_mcap(rec)
    assert profile == "ros2"
    assert {(encoding, message_encoding) for _, _, encoding, message_encoding, _ in messages} == {
        ("ros2msg", "cdr")
    }
    types = {topic: schema for topic, schema, *_ in messages}
    assert types == {
        "/map": "nav_msgs/msg/OccupancyGrid",
        "/buvc/poses": "geometry_msgs/msg/PoseArray",
        "/buvc/cmd": "buvc_msgs/msg/Command",
        "/buvc/cells": "visualization_msgs/msg/MarkerArray",
        "/buvc/metrics": "buvc_msgs/msg/Metrics",
    }
    counts = Counter(topic for topic, *_ in messages)
    assert counts == {
        "/map": 1,
        "/buvc/poses": k,
        "/buvc/cmd": 3 * k,
        "/buvc/cells": k,
        "/buvc/metrics": k,
    }
    by_topic: dict[str, list] = {}
    for topic, _, _, _, msg in messages:
        by_topic.setdefault(topic, []).append(msg)
    grid = by_topic["/map"][0]
    assert grid.info.width * grid.info.height == len(grid.data)
    data = np.asarray(grid.data).reshape(grid.info.height, grid.info.width)
    # the obstacle's centre (1.0, 0.5) is occupied, a corner near (0.1, 0.1) free
    res, ox, oy = grid.info.resolution, grid.info.origin.position.x, grid.info.origin.position.y
    assert data[int((0.5 - oy) / res), int((1.0 - ox) / res)] == 100
    assert data[int((0.1 - oy) / res), int((0.1 - ox) / res)] == 0
    final = by_topic["/buvc/poses"][-1]
    got = [[p.position.x, p.position.y] for p in final.poses]
    assert np.allclose(got, summary["final_positions"])
    assert by_topic["/buvc/poses"][0].header.frame_id == "map"
    cells = by_topic["/buvc/cells"][0].markers
    assert cells[0].action == 3 and {m.ns for m in cells[1:]} == {"cells", "targets"}
    outline = [m for m in cells if m.ns == "cells" and m.id == 0 and m.action == 0][0]
    assert outline.type == 4 and (outline.points[0].x, outline.points[0].y) == (
        outline.points[-1].x,
        outline.points[-1].y,
    )
    last = by_topic["/buvc/metrics"][-1]
    assert last.iteration == k - 1 and np.isclose(last.cost, summary["cost"])
    assert np.isclose(
        min(m.min_pair_gap for m in by_topic["/buvc/metrics"]), summary["min_pair_gap"]
    )
    assert json.loads(attachments["metrics.json"])["summary"]["iterations"] == k - 1


def test_run_record_decodes_with_the_expected_topics_types_and_counts(tmp_path, capsys):
    scenario = tmp_path / "small.yaml"
    scenario.write_text(SMALL)
    rec = tmp_path / "run.mcap"
    assert main(["run", str(scenario), "--json", "--quiet", "--record", str(rec)]) == 0
    _check_recording(rec, json.loads(capsys.readouterr().out))


@pytest.mark.dds
def test_swarm_record_decodes_with_the_expected_topics_types_and_counts(tmp_path):
    """``buvc swarm --record``: the world process writes the same log from its record."""
    scenario = tmp_path / "small.yaml"
    scenario.write_text(SMALL)
    rec = tmp_path / "swarm.mcap"
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "buvc",
            "swarm",
            str(scenario),
            "--local",
            "--json",
            "--record",
            str(rec),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert summary["iterations"] == 40  # max_iterations: the whole run is in the file
    _check_recording(rec, summary)


def test_record_into_a_missing_folder_is_one_error_line(tmp_path, capsys):
    assert main(["run", "paper-1", "--record", str(tmp_path / "no" / "x.mcap")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("buvc: error: --record") and err.count("\n") == 1
