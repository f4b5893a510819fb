"""Scenario loading: built-ins, dicts, overrides, defaults and every validation error."""

from __future__ import annotations

import copy

import numpy as np
import pytest

import buvc
from buvc.config import load as config
from buvc.config.scenario import CellSettings, ControllerSettings, StopSettings
from buvc.errors import BuvcError, ScenarioError
from buvc.world.density import (
    ArrayDensity,
    ConstantDensity,
    GaussianDensity,
    LinearDensity,
    MixtureDensity,
)
from buvc.world.environment import Circle, Polygon

TABLE_1 = [(0.4, 1), (1, 0.5), (2, 1), (2.5, 2), (3, 0.5), (1, 4), (1, 3), (3.7, 3), (3, 4)]
PAPER = [f"paper-{i}" for i in range(1, 7)]
TURTLEBOT = ["turtlebot-cvt", "turtlebot-buvc", "turtlebot-buvc-obstacle"]

BASE = {
    "domain": {"rectangle": [0, 0, 5, 5]},
    "robots": {
        "defaults": {"radius": 0.2, "uncertainty": 0.5},
        "positions": [[1, 1], [2, 2], [3, 3], [4, 1]],
    },
}


def bad(overrides: dict, key: str | None, *words: str) -> None:
    """Loading BASE with ``overrides`` fails at ``key`` with all ``words`` in the message."""
    raw = config.apply_overrides(BASE, overrides)
    with pytest.raises(ScenarioError) as info:
        config.load(raw)
    err = info.value
    assert err.key == key, str(err)
    assert err.source is None
    for w in words:
        assert w in err.message, str(err)
    assert "\n" not in str(err)


# --------------------------------------------------------------------------- built-ins


def test_builtin_names_are_the_paper_and_turtlebot_scenarios():
    assert config.builtin_names() == sorted(
        PAPER + TURTLEBOT + ["hole-detour", "u-turn", "paper-wall", "turtlebot-room"]
    )


@pytest.mark.parametrize("name", PAPER)
def test_paper_scenarios_use_table_1(name):
    sc = config.load(name)
    assert sc.name == name
    assert sc.source is not None and sc.source.endswith(f"{name}.yaml")
    np.testing.assert_allclose(sc.robots.positions, TABLE_1)
    np.testing.assert_allclose(sc.robots.radii, 0.2)
    np.testing.assert_allclose(sc.robots.uncertainties, 0.5)
    assert sc.environment.bounds == (0, 0, 5, 5)
    assert sc.resolution == 0.005
    assert sc.controller == ControllerSettings(
        "double_integrator", kp=1, kd=0.95, dt=0.25, max_speed=1.0
    )
    assert sc.stop == StopSettings(tolerance=5e-3, max_iterations=1000)


def test_paper_scenarios_differ_as_the_paper_says():
    s = {n: config.load(n) for n in PAPER}
    assert s["paper-1"].cells == CellSettings(kind="voronoi")
    assert s["paper-2"].cells == CellSettings(kind="buvc")
    # Limited range, cells capped at the safe default r_c/2 - r_i = 0.8.
    ranged = CellSettings(kind="buvc", communication_range=2.0)
    for n in PAPER[2:4]:
        assert s[n].cells == ranged
        np.testing.assert_allclose(s[n].cells.ranges(s[n].robots), 0.8)
    for n in PAPER[4:]:  # with obstacles, the invisible set is removed (paper Sec. 4.2)
        assert s[n].cells == CellSettings(kind="buvc", communication_range=2.0, visibility=True)
        assert s[n].obstacle_strategy == "paper"  # Algorithm 1
    for n in PAPER[:3]:
        assert isinstance(s[n].density, ConstantDensity)
    for n in PAPER[3:]:
        assert s[n].density == GaussianDensity((3.5, 3.5), 1.0, 1.0, 1.0)
    assert [len(s[n].environment.obstacles) for n in PAPER] == [0, 0, 0, 0, 1, 1]
    rect = s["paper-5"].environment.obstacles[0]
    assert isinstance(rect, Polygon)
    np.testing.assert_allclose(rect.exterior, Polygon.rectangle(3.8, 3.8, 5, 5).exterior)
    assert s["paper-6"].environment.obstacles[0] == Circle((2.5, 3.0), 0.6)


@pytest.mark.parametrize("name", TURTLEBOT)
def test_turtlebot_scenarios(name):
    sc = config.load(name)
    np.testing.assert_allclose(sc.robots.radii, 0.15)
    np.testing.assert_allclose(sc.robots.uncertainties, [0.8, 0.7, 0.6, 0.3])
    p = sc.robots.positions
    assert np.all(p[:, 0] < 1.25) and np.all(p[:, 1] > 3.75)  # the top-left corner
    assert sc.controller.type == "unicycle"
    assert sc.controller.max_speed == 0.22 and sc.controller.max_turn_rate == 2.84
    assert sc.controller.dt == 0.1
    assert sc.stop.max_iterations == 1500
    assert sc.cells.kind == ("voronoi" if name == "turtlebot-cvt" else "buvc")
    obstacles = sc.environment.obstacles
    assert len(obstacles) == (1 if name.endswith("obstacle") else 0)
    if obstacles:
        np.testing.assert_allclose(obstacles[0].exterior, Polygon.rectangle(2, 2, 3, 3).exterior)


@pytest.mark.parametrize("name", PAPER + TURTLEBOT)
def test_builtin_files_document_themselves(name):
    text = config.builtin_path(name).read_text()
    assert text.startswith("# ") and "leaves open" in text
    assert len(config.builtin_description(name)) > 20


def test_unknown_builtin_suggests():
    with pytest.raises(ScenarioError, match="did you mean 'paper-1'"):
        config.builtin_path("paper1")
    with pytest.raises(ScenarioError, match="did you mean 'paper-3'"):
        config.load("papr-3")


# --------------------------------------------------------------------------- dicts, defaults


def test_defaults_come_from_the_dataclasses():
    sc = config.load({"domain": {"rectangle": [0, 0, 2, 1]}, "robots": {"positions": [[1, 0.5]]}})
    assert sc.name == "scenario" and sc.source is None and sc.seed == 0
    assert sc.density == ConstantDensity(1.0)
    assert sc.cells == CellSettings()
    assert sc.controller == ControllerSettings()
    # lengths scale with the region (its larger side 2): 1/1000 and 2e-4 of it
    assert sc.stop == StopSettings(tolerance=4e-4)
    assert sc.resolution == 0.002 and sc.obstacle_strategy == "project"
    assert sc.robots.radii[0] == 0 and sc.robots.uncertainties[0] == 0
    # cell_range None keeps the safe default r_c / 2 - r_i
    sc = config.load(BASE, ["cells.communication_range=2"])
    np.testing.assert_allclose(sc.cells.ranges(sc.robots), 0.8)


def test_dict_with_numpy_values_and_robot_list():
    raw = {
        "name": "np",
        "seed": 7,
        "domain": {
            "polygon": np.array([[0, 0], [4, 0], [4, 4], [0, 4], [0, 0]]),
            "holes": [[[1.5, 1.5], [2.5, 1.5], [2.5, 2.5], [1.5, 2.5]]],
        },
        "density": {"array": {"values": np.arange(12.0).reshape(3, 4) + 1}},
        "robots": {
            "defaults": {"radius": 0.1},
            "list": [
                {"position": np.array([0.5, 0.5]), "uncertainty": 0.9},
                {"position": [3.5, 3.5], "radius": 0.3},
            ],
        },
    }
    before = copy.deepcopy(raw["robots"]["defaults"])
    sc = config.load(raw)
    assert raw["robots"]["defaults"] == before
    assert sc.name == "np" and sc.seed == 7
    assert len(sc.environment.region.holes) == 1
    np.testing.assert_allclose(sc.robots.radii, [0.1, 0.3])
    np.testing.assert_allclose(sc.robots.uncertainties, [0.9, 0.0])
    assert isinstance(sc.density, ArrayDensity) and sc.density.bounds == (0, 0, 4, 4)
    assert sc.density.values.shape == (3, 4)
    assert not bool(sc.environment.contains(2.0, 2.0))  # in the hole


def test_other_densities():
    sc = config.load(
        BASE,
        {
            "density": {
                "mixture": [
                    {"center": [1, 1], "sigma": 0.5},
                    {"center": [4, 4], "sigma": 1, "weight": 2},
                ]
            }
        },
    )
    assert isinstance(sc.density, MixtureDensity) and sc.density.components[1].weight == 2
    sc = config.load(BASE, ["density={linear: {gradient: [0.2, 0], offset: 1}}"])
    assert sc.density == LinearDensity((0.2, 0.0), 1.0)
    assert config.load(BASE, ["density=2.5"]).density == ConstantDensity(2.5)


def test_array_density_file_is_relative_to_the_yaml_folder(tmp_path, monkeypatch):
    (tmp_path / "sub").mkdir()
    np.save(tmp_path / "sub" / "rho.npy", np.ones((4, 5)))
    (tmp_path / "sub" / "s.yaml").write_text(
        "domain: {rectangle: [0, 0, 5, 5]}\nrobots: {positions: [[1, 1]]}\n"
        "density: {array: {file: rho.npy}}\n"
    )
    monkeypatch.chdir(tmp_path)
    sc = config.load("sub/s.yaml")
    assert sc.name == "s" and sc.density.values.shape == (4, 5)
    np.savetxt(tmp_path / "rho.csv", np.full((2, 3), 0.5), delimiter=",")
    sc = config.load(BASE, {"density.array.file": "rho.csv"}, base_dir=tmp_path)
    assert sc.density.values.shape == (2, 3)


def test_yaml_reads_exponents_without_a_dot_as_floats(tmp_path):
    f = tmp_path / "s.yaml"
    f.write_text(
        "domain: {rectangle: [0, 0, 5, 5]}\nrobots: {positions: [[1, 1]]}\n"
        "stop: {tolerance: 1e-4, max_iterations: 1e3}\n"
    )
    sc = config.load(f)
    assert sc.stop.tolerance == 1e-4 and sc.stop.max_iterations == 1000


# --------------------------------------------------------------------------- overrides


def test_overrides_parse_values_as_yaml():
    sc = config.load(
        "paper-2",
        [
            "cells.kind=voronoi",
            "robots.defaults.radius=0.1",
            "controller.kp=2",
            "robots.positions[0]=[0.5, 0.5]",
            "cells.communication_range=null",  # an empty value is refused (test_newcomer)
            "name=my run",
        ],
    )
    assert sc.cells.kind == "voronoi" and sc.cells.communication_range is None
    assert sc.controller.kp == 2.0 and sc.name == "my run"
    np.testing.assert_allclose(sc.robots.radii, 0.1)
    np.testing.assert_allclose(sc.robots.positions[0], [0.5, 0.5])


def test_apply_overrides_copies_and_creates_mappings():
    raw = {"cells": {"kind": "buvc"}}
    out = config.apply_overrides(raw, ["stop.tolerance=1e-2", "cells.visibility=true"])
    assert raw == {"cells": {"kind": "buvc"}}
    assert out == {"cells": {"kind": "buvc", "visibility": True}, "stop": {"tolerance": 0.01}}
    assert config.apply_overrides(raw, {"cells.kind": "voronoi"})["cells"]["kind"] == "voronoi"


@pytest.mark.parametrize(
    "override, key, word",
    [
        ("cells.knd=voronoi", "cells.knd", "did you mean 'kind'?"),
        ("cells.kind=vornoi", "cells.kind", "did you mean 'voronoi'?"),
        ("robots.defaults.radius=-1", "robots.defaults.radius", ">= 0"),
        ("cells.kind=[1", "cells.kind", "line 1"),
        ("robots.positions[9]=[1, 1]", "robots.positions[9]", "has 4 items"),
        ("robots.positions.x=1", "robots.positions.x", "not a mapping"),
        ("kind", None, "KEY=VALUE"),
        ("cells..kind=1", None, "dotted key"),
    ],
)
def test_override_errors_name_the_override(override, key, word):
    with pytest.raises(ScenarioError) as info:
        config.load(BASE, [override])
    assert info.value.source == config.OVERRIDE and info.value.key == key
    assert word in info.value.message


# --------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    "overrides, key, words",
    [
        ({"densty": 1}, "densty", ["unknown key", "did you mean 'density'?"]),
        ({"robots.defaults.radios": 1}, "robots.defaults.radios", ["did you mean 'radius'?"]),
        ({"zzz": 1}, "zzz", ["valid keys here"]),
        ({"cells.communication_range": "far"}, "cells.communication_range", ["must be a number"]),
        ({"cells.visibility": "yes please"}, "cells.visibility", ["true or false"]),
        ({"robots.positions[1]": [1, "x"]}, "robots.positions[1][1]", ["must be a number"]),
        ({"robots.positions[1]": [1, 2, 3]}, "robots.positions[1]", ["point [x, y]"]),
        ({"name": 3}, "name", ["string"]),
        ({"seed": True}, "seed", ["integer"]),
        ({"robots.defaults.uncertainty": 1.5}, "robots.defaults.uncertainty", ["[0, 1]"]),
        ({"robots.defaults.uncertainty": -0.1}, "robots.defaults.uncertainty", [">= 0"]),
        ({"robots.defaults.radius": -0.2}, "robots.defaults.radius", [">= 0"]),
        ({"grid.resolution": 0}, "grid.resolution", ["> 0"]),
        ({"grid.resolution": -0.1}, "grid.resolution", ["> 0"]),
        ({"grid.resolution": 1e-6}, "grid.resolution", ["grid points"]),
        ({"grid.resolution": 6.0}, "grid.resolution", ["not smaller than the region"]),
        ({"controller.kp": float("nan")}, "controller.kp", ["finite"]),
        ({"robots.positions[2]": [float("inf"), 1]}, "robots.positions[2][0]", ["finite"]),
        (
            {"density.gaussian": {"center": [1, 1], "delta": float("-inf")}},
            "density.gaussian.delta",
            ["finite"],
        ),
        ({"robots.positions": []}, "robots.positions", ["empty"]),
        ({"robots": {"defaults": {"radius": 0.1}}}, "robots", ["exactly one of 'positions'"]),
        ({"robots.list": [{"position": [1, 1]}]}, "robots", ["got 'positions' and 'list'"]),
        (
            {"robots.positions[3]": [5.5, 1]},
            "robots.positions[3]",
            ["robot 3", "outside the region"],
        ),
        ({"robots.positions[3]": [4.9, 1]}, "robots.positions[3]", ["region's boundary"]),
        (
            {"obstacles": [{"circle": {"center": [3, 3], "radius": 0.5}}]},
            "robots.positions[2]",
            ["robot 2", "inside obstacles[0]"],
        ),
        (
            {
                "obstacles": [
                    {"rectangle": [0, 0, 0.5, 5]},
                    {"polygon": [[2.1, 2], [2.5, 1.5], [2.6, 2.5]]},
                ]
            },
            "robots.positions[1]",
            ["overlaps obstacles[1]"],
        ),
        (
            {"robots.positions[1]": [1.3, 1.1]},
            "robots.positions[0]",
            ["robots 0 and 1 overlap", "robots.positions[1]"],
        ),
        (
            {"robots.positions[3]": [2, 2], "robots.defaults.radius": 0},
            "robots.positions[1]",
            ["robots 1 and 3 are both at (2, 2)"],
        ),
        (
            {"domain": {"polygon": [[0, 0], [5, 5], [5, 0], [0, 5]]}},
            "domain.polygon",
            ["not a simple polygon", "Self-intersection"],
        ),
        ({"domain": {"polygon": [[0, 0], [5, 0]]}}, "domain.polygon", ["at least 3 vertices"]),
        (
            {"domain": {"rectangle": [0, 0, 5, 5], "polygon": [[0, 0], [1, 0], [1, 1]]}},
            "domain",
            ["exactly one"],
        ),
        ({"domain.rectangle": [5, 0, 0, 5]}, "domain.rectangle", ["xmin < xmax"]),
        (
            {"domain.holes": [[[6, 6], [7, 6], [7, 7]]]},
            "domain.holes[0]",
            ["not inside the region"],
        ),
        (
            {"domain.holes": [[[0.1, 2], [0.9, 2], [0.9, 3]], [[0.2, 2.1], [0.8, 2.1], [0.8, 3]]]},
            "domain.holes",
            ["valid polygon"],
        ),
        (
            {"obstacles": [{"polygon": [[1, 3], [2, 4], [2, 3], [1, 4]]}]},
            "obstacles[0].polygon",
            ["not a simple polygon"],
        ),
        (
            {"obstacles": [{"circle": {"center": [9, 9], "radius": 1}}]},
            "obstacles[0].circle",
            ["entirely outside"],
        ),
        (
            {"obstacles": [{"circle": {"center": [3, 4], "radius": 0}}]},
            "obstacles[0].circle.radius",
            ["> 0"],
        ),
        ({"obstacles": [{"square": [1, 1]}]}, "obstacles[0].square", ["unknown key"]),
        ({"cells.kind": "vornoi"}, "cells.kind", ["unknown cell kind", "did you mean 'voronoi'?"]),
        ({"controller.type": "unicycel"}, "controller.type", ["did you mean 'unicycle'?"]),
        ({"obstacle_strategy": "papr"}, "obstacle_strategy", ["did you mean 'paper'?"]),
        ({"stop.tolerance": 0}, "stop.tolerance", ["> 0"]),
        ({"stop.max_iterations": 0}, "stop.max_iterations", [">= 1"]),
        ({"stop.max_iterations": 2.5}, "stop.max_iterations", ["integer"]),
        ({"cells.communication_range": 0}, "cells.communication_range", ["> 0"]),
        ({"cells.cell_range": -1.0}, "cells.cell_range", ["> 0"]),
        ({"controller.dt": 0}, "controller.dt", ["> 0"]),
        ({"density": {"constant": 0}}, "density.constant", ["> 0"]),
        (
            {"density": {"gaussian": {"a": 1}}},
            "density.gaussian",
            ["missing required key 'center'"],
        ),
        ({"density": {"mixture": []}}, "density.mixture", ["must not be empty"]),
        ({"density": {"linear": {"gradient": [-1, 0], "offset": -1}}}, "density.linear", ["zero"]),
        ({"density": {"array": {"values": [[1, -1]]}}}, "density.array.values", [">= 0"]),
        ({"density": {"array": {"values": [1, 2]}}}, "density.array.values", ["2-D"]),
        ({"density": {"array": {"file": "nope.npy"}}}, "density.array.file", ["no such file"]),
        ({"density": {"constant": 1, "gaussian": {"center": [1, 1]}}}, "density", ["exactly one"]),
    ],
)
def test_validation_errors(overrides, key, words):
    bad(overrides, key, *words)


def test_missing_sections_and_bad_types():
    with pytest.raises(ScenarioError, match="missing required key 'domain'"):
        config.load({"robots": BASE["robots"]})
    with pytest.raises(ScenarioError, match="mapping") as info:
        config.load({**BASE, "cells": ["buvc"]})
    assert info.value.key == "cells"
    with pytest.raises(ScenarioError):
        config.load(42)
    assert issubclass(ScenarioError, BuvcError)


def test_robots_may_touch_but_not_overlap():
    sc = config.load(BASE, {"robots.positions": [[1, 1], [1.4, 1]]})  # r_i + r_j = 0.4 exactly
    assert sc.robots.n == 2


# --------------------------------------------------------------------------- files


def write(tmp_path, text, name="s.yaml"):
    f = tmp_path / name
    f.write_text(text)
    return f


def test_file_errors_name_the_file_key_and_line(tmp_path):
    f = write(
        tmp_path,
        "domain:\n  rectangle: [0, 0, 5, 5]\nrobots:\n  positions:\n"
        "    - [1, 1]\n    - [7, 1]\ncells: {kind: buvc, range: 2}\n",
    )
    with pytest.raises(ScenarioError) as info:
        config.load(f)
    e = info.value
    assert (e.source, e.key) == (str(f), "robots.positions[1]")
    assert "(line 6)" in e.message and "outside the region" in e.message
    with pytest.raises(ScenarioError) as info:
        config.load(f, ["robots.positions[1]=[2, 2]"])
    assert info.value.key == "cells.range" and "(line 7)" in info.value.message


@pytest.mark.parametrize(
    "text, words",
    [
        ("domain:\n  rectangle: [0, 0, 5, 5\nrobots: {}\n", ["invalid YAML", "line 3"]),
        ("a: 1\n\tb: 2\n", ["invalid YAML", "line 2"]),
        ("domain: {rectangle: [0, 0, 5, 5]}\ndomain: 1\n", ["duplicate key 'domain'", "line 2"]),
        ("", ["empty"]),
        ("- 1\n- 2\n", ["mapping", "list"]),
    ],
)
def test_unreadable_files(tmp_path, text, words):
    f = write(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        config.load(f)
    assert info.value.source == str(f) and info.value.key is None
    assert "\n" not in str(info.value)
    for w in words:
        assert w in info.value.message


def test_missing_file_and_directory(tmp_path):
    with pytest.raises(ScenarioError, match="no such file") as info:
        config.load(tmp_path / "nope.yaml")
    assert info.value.source == str(tmp_path / "nope.yaml")
    with pytest.raises(ScenarioError, match="directory"):
        config.load(tmp_path)


def test_start_headings_from_defaults_and_list_entries():
    sc = config.load(BASE, ["robots.defaults.heading=0.5"])
    assert sc.robots.headings.tolist() == [0.5] * 4
    assert config.load(BASE).robots.headings is None
    assert config.load(BASE).robots.start_headings().tolist() == [0.0] * 4
    listed = {
        "domain": BASE["domain"],
        "robots": {"list": [{"position": [1, 1], "heading": -1.5}, {"position": [3, 3]}]},
    }
    team = config.load(listed).robots
    assert team.headings.tolist() == [-1.5, 0.0] and team.subset([1]).headings.tolist() == [0.0]
    with pytest.raises(ScenarioError, match=r"robots.list\[1\].heading"):
        config.load(listed, ["robots.list[1].heading=7"])
    # a unicycle run starts turned: the first recorded headings are the scenario's
    run = buvc.run(
        config.load(
            listed, ["controller.type=unicycle", "stop.max_iterations=1", "grid.resolution=0.1"]
        )
    )
    assert run.headings[0].tolist() == [-1.5, 0.0]
