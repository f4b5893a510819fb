"""nav2 maps: map_saver's format written and read back, map_server's value rules
checked pixel by pixel against an independent float32 computation, the free
space exact to the cell, and bad map files as one error line from the CLI."""

from __future__ import annotations

import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import shapely
from PIL import Image

from buvc.cli import main
from buvc.config import load as config
from buvc.config.builtins import builtin_path
from buvc.config.maps import OccupancyMap, map_environment, paper_room, read_map, write_map
from buvc.errors import MapError
from buvc.sim import run

SHIPPED = Path(builtin_path("turtlebot-room")).parent / "maps" / "paper-room.yaml"


def f32(v: float) -> float:
    """Round a double to the nearest float32, as C++ ``float`` arithmetic does."""
    return struct.unpack("f", struct.pack("f", v))[0]


def expected_value(
    g: int, mode: str, negate: bool, occ: float, free: float, alpha: int = 255
) -> int:
    """nav2 Jazzy's per-pixel rule, written out one pixel at a time in float32."""
    if mode == "raw":
        return g if g <= 100 else -1
    p = f32(g / 255.0)
    if not negate:
        p = f32(1.0 - p)
    o, f = f32(occ), f32(free)
    value = -1
    if p >= o:
        value = 100
    if p <= f:
        value = 0
    if mode == "scale" and f < p < o:
        s = f32(f32(f32(p - f) / f32(o - f)) * 100.0)
        value = int(np.floor(s + 0.5))
    if alpha < 255:
        value = -1
    return value


def write_yaml(
    path: Path,
    image: str,
    mode="trinary",
    negate=0,
    occ=0.65,
    free=0.196,
    origin="[0.0, 0.0, 0.0]",
    resolution=0.05,
    extra="",
) -> Path:
    path.write_text(
        f"image: {image}\nmode: {mode}\nresolution: {resolution}\n"
        f"origin: {origin}\nnegate: {negate}\noccupied_thresh: {occ}\n"
        f"free_thresh: {free}\n{extra}"
    )
    return path


ALL_GREYS = np.arange(256, dtype=np.uint8).reshape(16, 16)


# --------------------------------------------------------------------------- format


def test_written_map_is_map_savers_format_and_reads_back(tmp_path):
    room = paper_room()
    image = write_map(room, tmp_path / "room.yaml")
    meta = (tmp_path / "room.yaml").read_text().splitlines()
    assert meta == [
        "image: room.pgm",
        "mode: trinary",
        "resolution: 0.050",
        "origin: [-0.250, -0.250, 0]",
        "negate: 0",
        "occupied_thresh: 0.65",
        "free_thresh: 0.196",
    ]
    raw = image.read_bytes()
    assert raw.startswith(b"P5\n")
    with Image.open(image) as img:  # an independent PGM decoder
        pixels = np.asarray(img)
    assert set(np.unique(pixels)) == {0, 205, 254}
    # the image's top row is the map's last row; map_saver's greys: 254 free, 0 wall, 205 unknown
    grey_of = {0: 254, 100: 0, -1: 205}
    assert np.array_equal(pixels[::-1], np.vectorize(grey_of.get)(room.data))
    back = read_map(tmp_path / "room.yaml")
    assert np.array_equal(back.data, room.data)
    assert back.resolution == 0.05 and back.origin == (-0.25, -0.25, 0.0)


def test_shipped_map_is_the_projects_paper_room(tmp_path):
    write_map(paper_room(), tmp_path / "paper-room.yaml")
    assert (tmp_path / "paper-room.yaml").read_bytes() == SHIPPED.read_bytes()
    assert (tmp_path / "paper-room.pgm").read_bytes() == SHIPPED.with_suffix(".pgm").read_bytes()
    env = map_environment(read_map(SHIPPED), [[0.35, 4.65]])
    assert env.bounds == (0.0, 0.0, 5.0, 5.0)
    assert env.free_area == pytest.approx(24.0, abs=1e-9)
    [box] = env.obstacles
    assert shapely.equals(box.to_shapely(), shapely.box(2, 2, 3, 3))


def test_yaw_is_kept_but_does_not_move_cells(tmp_path):
    m = OccupancyMap(np.zeros((4, 6), np.int8), 0.5, (1.0, -2.0, 0.7))
    write_map(m, tmp_path / "m.yaml")
    back = read_map(tmp_path / "m.yaml")
    assert back.origin == pytest.approx((1.0, -2.0, 0.7))
    env = map_environment(back, [[2.0, -1.0]])
    assert env.bounds == (1.0, -2.0, 4.0, 0.0)  # axis-aligned, as nav2's costmap and AMCL


# --------------------------------------------------------------------------- value rules


@pytest.mark.parametrize(
    "mode,negate,occ,free",
    [
        ("trinary", 0, 0.65, 0.196),
        ("trinary", 1, 0.65, 0.196),
        ("trinary", 0, 0.9, 0.1),
        ("trinary", 0, 100 / 255, 20 / 255),  # thresholds exactly on grey levels: ties
        ("scale", 0, 0.65, 0.25),
        ("scale", 1, 0.8, 0.3),
        ("raw", 0, 0.65, 0.25),
        ("raw", 1, 0.65, 0.25),
    ],
)
def test_every_grey_level_against_independent_rule(tmp_path, mode, negate, occ, free):
    Image.fromarray(ALL_GREYS, "L").save(tmp_path / "g.pgm")
    m = read_map(write_yaml(tmp_path / "g.yaml", "g.pgm", mode, negate, occ, free))
    want = np.array(
        [[expected_value(int(g), mode, bool(negate), occ, free) for g in row] for row in ALL_GREYS]
    )
    assert np.array_equal(m.data, want[::-1])


def test_map_saver_greys_and_known_values(tmp_path):
    grey = np.array([[0, 205, 254, 255]], np.uint8)
    Image.fromarray(grey, "L").save(tmp_path / "g.pgm")
    assert read_map(write_yaml(tmp_path / "a.yaml", "g.pgm")).data.tolist() == [[100, -1, 0, 0]]
    negated = read_map(write_yaml(tmp_path / "b.yaml", "g.pgm", negate=1))
    assert negated.data.tolist() == [[0, 100, 100, 100]]  # p = g / 255: 205 -> 0.80
    # scale: 1 - 128/255 = 0.498 lies between 0.25 and 0.65 -> round(62.0) = 62
    Image.fromarray(np.array([[128]], np.uint8), "L").save(tmp_path / "h.pgm")
    scaled = read_map(write_yaml(tmp_path / "c.yaml", "h.pgm", "scale", occ=0.65, free=0.25))
    assert scaled.data.tolist() == [[62]]


def test_png_alpha_and_colour(tmp_path):
    grey = np.array([[0, 128, 254], [254, 0, 128]], np.uint8)
    alpha = np.array([[255, 255, 255], [254, 0, 255]], np.uint8)
    Image.fromarray(np.dstack([grey, alpha]), "LA").save(tmp_path / "a.png")
    for mode in ("trinary", "scale", "raw"):
        m = read_map(write_yaml(tmp_path / f"{mode}.yaml", "a.png", mode, free=0.25))
        a = 255 if mode == "raw" else None
        want = [
            [
                expected_value(int(g), mode, False, 0.65, 0.25, a or int(al))
                for g, al in zip(gr, ar, strict=True)
            ]
            for gr, ar in zip(grey, alpha, strict=True)
        ]
        assert m.data.tolist() == want[::-1]
    rgb = np.array([[[255, 255, 255], [255, 0, 0], [0, 0, 0]]], np.uint8)
    Image.fromarray(rgb, "RGB").save(tmp_path / "c.png")
    m = read_map(write_yaml(tmp_path / "c.yaml", "c.png", free=0.25))
    luma = round(0.299 * 255)  # red's grey level: 76 -> p = 0.70 -> occupied
    assert m.data.tolist() == [[0, expected_value(luma, "trinary", False, 0.65, 0.25), 100]]


def test_plain_and_16_bit_pgm(tmp_path):
    (tmp_path / "p2.pgm").write_text("P2\n# a comment\n3 1\n15\n0 15 8\n")
    m = read_map(write_yaml(tmp_path / "p2.yaml", "p2.pgm", free=0.25))
    assert m.data.tolist() == [[100, 0, -1]]  # 8/15 -> grey 136 -> p = 0.47
    body = np.array([[0, 65535, 20000]], ">u2").tobytes()
    (tmp_path / "w.pgm").write_bytes(b"P5 3 1 65535\n" + body)
    m = read_map(write_yaml(tmp_path / "w.yaml", "w.pgm"))
    assert m.data.tolist() == [[100, 0, 100]]  # 20000 -> grey 78 -> p = 0.69


# --------------------------------------------------------------------------- free space


def random_map(seed: int, shape=(18, 22)) -> np.ndarray:
    rng = np.random.default_rng(seed)
    data = rng.choice(np.array([0, 0, 0, 0, 0, 100, -1], np.int8), size=shape)
    data[:, 0] = data[:, -1] = data[0] = data[-1] = 100
    data[5:8, 5:8] = 0  # the robots' start area
    return data


@pytest.mark.parametrize("seed", range(6))
def test_free_space_is_exactly_the_robots_free_cells(seed):
    from scipy import ndimage

    data = random_map(seed)
    m = OccupancyMap(data, 0.1, (-1.0, 2.0, 0.0))
    start = [[-1.0 + 0.65, 2.0 + 0.65]]
    env = map_environment(m, start)
    labels, _ = ndimage.label(data == 0)
    mine = labels == labels[6, 6]
    rows, cols = np.mgrid[0 : data.shape[0], 0 : data.shape[1]]
    # points all over each cell (centre and near its corners): free iff the cell is
    for dx, dy in [(0.5, 0.5), (0.02, 0.02), (0.98, 0.02), (0.02, 0.98), (0.98, 0.98)]:
        x = -1.0 + (cols + dx) * 0.1
        y = 2.0 + (rows + dy) * 0.1
        assert np.array_equal(env.contains(x.ravel(), y.ravel()).reshape(data.shape), mine)
    assert env.free_area == pytest.approx(mine.sum() * 0.01, rel=1e-9)
    assert not np.any(env.contains(x[data == -1], y[data == -1]))  # unknown never free


def test_robot_on_a_map_never_enters_an_occupied_cell(tmp_path):
    # an L-shaped room with a pillar, an unknown patch and furniture with a free pocket
    data = np.full((40, 50), 100, np.int8)
    data[1:39, 1:20] = 0
    data[1:15, 20:49] = 0
    data[20:24, 8:12] = 100  # pillar
    data[28:34, 4:9] = -1  # unknown patch
    data[4:11, 30:38] = 100
    data[6:9, 32:35] = 0  # a free pocket inside furniture: not reachable, not free
    m = OccupancyMap(data, 0.1, (0.0, 0.0, 0.0))
    write_map(m, tmp_path / "l.yaml")
    (tmp_path / "s.yaml").write_text(
        "domain: {map: l.yaml}\n"
        "density: {gaussian: {center: [4.5, 0.7], a: 1.0, b: 1.0, delta: 1.0}}\n"
        "robots:\n  defaults: {radius: 0.15, uncertainty: 0.3}\n"
        "  positions: [[0.4, 3.7], [1.0, 3.7], [1.6, 3.7], [1.5, 3.0]]\n"
        "grid: {resolution: 0.025}\n"
        "controller: {type: single_integrator, max_speed: 0.5, dt: 0.1}\n"
        "stop: {tolerance: 5.0e-3, max_iterations: 150}\n"
    )
    sc = config.load(tmp_path / "s.yaml")
    env = sc.environment
    assert len(env.obstacles) == 3  # the pillar, the unknown patch, the furniture
    assert not env.contains([3.35], [0.75])[0]  # the free pocket in the furniture
    result = run(sc)
    blocked = shapely.union_all(
        [
            shapely.box(c * 0.1, r * 0.1, (c + 1) * 0.1, (r + 1) * 0.1)
            for r, c in np.argwhere(data != 0)
        ]
    )
    pts = result.positions.reshape(-1, 2)
    gaps = shapely.distance(blocked, shapely.points(pts))
    assert not np.any(shapely.contains_xy(blocked, pts[:, 0], pts[:, 1]))
    assert gaps.min() >= 0.15 - 1e-9  # every body stays out of every non-free cell
    assert result.positions[-1, :, 0].max() > 2.5  # the team went round the corner


# --------------------------------------------------------------------------- bad files


def test_map_errors_name_the_problem(tmp_path):
    Image.fromarray(np.full((10, 10), 254, np.uint8), "L").save(tmp_path / "ok.pgm")
    cases = {
        "missing": (
            "image: ok.pgm\nresolution: 0.1\norigin: [0, 0, 0]\nnegate: 0\noccupied_thresh: 0.65\n",
            "missing key 'free_thresh'",
        ),
        "mode": (write_yaml(tmp_path / "x", "ok.pgm", mode="binary").read_text(), "'mode'"),
        "origin": (
            write_yaml(tmp_path / "x", "ok.pgm", origin="[0, 0]").read_text(),
            "[x, y, yaw]",
        ),
        "noimage": (write_yaml(tmp_path / "x", "nope.pgm").read_text(), "no such image"),
        "yaml": ("image: [\n", "not valid YAML"),
    }
    for name, (text, words) in cases.items():
        (tmp_path / f"{name}.yaml").write_text(text)
        with pytest.raises(MapError, match=None) as err:
            read_map(tmp_path / f"{name}.yaml")
        assert words in str(err.value), (name, str(err.value))
    (tmp_path / "bad.pgm").write_bytes(b"P5 10 10 255\n\x00\x00")
    write_yaml(tmp_path / "short.yaml", "bad.pgm")
    with pytest.raises(MapError, match="fewer pixels"):
        read_map(tmp_path / "short.yaml")


@pytest.mark.parametrize(
    "body,words",
    [
        ("domain: {map: nowhere.yaml}", "no such map file"),
        ("domain: {map: room.yaml, rectangle: [0, 0, 1, 1]}", "rectangle"),
        ("domain: {map: room.yaml}\nrobots: {positions: [[-3, 0]]}", "outside the map"),
        ("domain: {map: room.yaml}\nrobots: {positions: [[2.5, 2.5]]}", "unknown cell"),
        ("domain: {map: room.yaml}\nrobots: {positions: [[2.03, 2.03]]}", "occupied (100) cell"),
    ],
)
def test_bad_map_scenarios_exit_2_with_one_line(tmp_path, body, words, capsys):
    write_map(paper_room(), tmp_path / "room.yaml")
    if "robots" not in body:
        body += "\nrobots: {positions: [[1, 1]]}"
    (tmp_path / "s.yaml").write_text(body + "\n")
    assert main(["run", str(tmp_path / "s.yaml"), "--quiet"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("buvc: error: "), lines
    assert words in lines[0] and "domain" in lines[0]


def test_bad_map_through_the_real_cli(tmp_path):
    (tmp_path / "room.yaml").write_text("image: room.pgm\n")
    (tmp_path / "s.yaml").write_text("domain: {map: room.yaml}\nrobots: {positions: [[1, 1]]}\n")
    proc = subprocess.run(
        [sys.executable, "-m", "buvc", "run", str(tmp_path / "s.yaml"), "--quiet"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines() == [
        f"buvc: error: {tmp_path / 's.yaml'}: domain.map: map room.yaml: missing "
        "key 'resolution' (nav2 map_server requires it) (line 1)"
    ]


def test_robots_in_unconnected_rooms():
    data = np.zeros((5, 9), np.int8)
    data[:, 4] = 100
    with pytest.raises(MapError, match="robots 0 and 1 are in free areas"):
        map_environment(OccupancyMap(data, 1.0), [[1.5, 1.5], [7.5, 1.5]])


def test_turtlebot_room_is_the_obstacle_experiment_on_a_map():
    room, shapes = config.load("turtlebot-room"), config.load("turtlebot-buvc-obstacle")
    assert room.environment.free_area == pytest.approx(shapes.environment.free_area, abs=1e-9)
    assert shapely.equals(room.environment.free_geometry, shapes.environment.free_geometry)
    assert np.array_equal(room.robots.positions, shapes.robots.positions)
