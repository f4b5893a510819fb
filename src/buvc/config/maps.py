"""Occupancy-grid maps in the nav2 map_server format, and the free space they describe.

A map is a YAML file (``image``, ``resolution``, ``origin: [x, y, yaw]``,
``negate``, ``occupied_thresh``, ``free_thresh``, optional ``mode``) next to a
PGM or PNG image, as written by nav2's ``map_saver`` and read by its
``map_server``. :func:`read_map` follows the loader of nav2 Jazzy (and later):

* the image is turned grey (colour images by Rec. 601 luma) and each 8-bit grey
  level ``g`` becomes ``p = 1 - g / 255`` (``p = g / 255`` with ``negate``), in
  single precision as nav2 computes it;
* ``trinary``: ``p >= occupied_thresh`` is occupied (100), ``p <= free_thresh``
  is free (0; free wins if both hold), anything else unknown (-1);
* ``scale``: as trinary, but ``free_thresh < p < occupied_thresh`` becomes
  ``round(100 (p - free_thresh) / (occupied_thresh - free_thresh))``;
* in both, a pixel that is not fully opaque (alpha < 255) is unknown;
* ``raw``: the grey level itself when it is at most 100, else unknown;
  ``negate``, the thresholds and alpha are not used;
* the image's top row is the map's last row: ``data[0]`` is the row at the
  origin, as in ``nav_msgs/OccupancyGrid``.

The yaw of ``origin`` is kept (and written back), but, as in nav2, it does not
move the cells: nav2's costmap and AMCL place cell ``(row, col)`` at
``(x + col * resolution, y + row * resolution)`` whatever the yaw, and so does
:func:`map_environment`, so coordinates agree with AMCL's ``map`` frame.

:func:`map_environment` turns the map into an :class:`~buvc.world.environment.Environment`:
only cells of value 0 are free, the free cells 4-connected to the robots form
F exactly (cell-edge polygons, no smoothing), its outline is the region and
everything it encloses that is not free (pillars, furniture, unreachable free
pockets) is an obstacle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import shapely
import yaml
from numpy.typing import ArrayLike
from scipy import ndimage

from buvc.errors import MapError
from buvc.world.environment import Environment, Polygon

if TYPE_CHECKING:
    from shapely.geometry.base import BaseGeometry

FREE, OCCUPIED, UNKNOWN = 0, 100, -1
MODES = ("trinary", "scale", "raw")

# map_saver's trinary output: grey levels and the thresholds it writes (nav2 Jazzy).
_SAVE_FREE, _SAVE_OCCUPIED, _SAVE_UNKNOWN = 254, 0, 205
_SAVE_THRESH = (0.25, 0.65)  # values <= 25 are written free, >= 65 occupied
_YAML_THRESH = (0.196, 0.65)
_DIGITS = 10  # polygon coordinates are rounded to 0.1 nm to drop float noise


@dataclass(frozen=True, eq=False)
class OccupancyMap:
    """An occupancy grid laid out as ``nav_msgs/OccupancyGrid``.

    Attributes
    ----------
    data
        ``(H, W)`` int8: 0 free, 100 occupied, -1 unknown (``scale`` maps may hold
        1..99). Row 0 is the row at the origin (the image's bottom row).
    resolution
        Cell side in metres.
    origin
        ``(x, y, yaw)`` of the corner of cell ``(0, 0)`` in the map frame.

    Examples
    --------
    >>> m = OccupancyMap(np.array([[0, 100], [-1, 0]], np.int8), 0.5, (1.0, 2.0, 0.0))
    >>> m.width, m.height, m.bounds
    (2, 2, (1.0, 2.0, 2.0, 3.0))
    """

    data: np.ndarray
    resolution: float
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        data = np.array(self.data, dtype=np.int8)
        if data.ndim != 2 or data.size == 0:
            raise MapError(f"a map is a non-empty 2-D grid, got shape {data.shape}")
        if not (math.isfinite(self.resolution) and self.resolution > 0):
            raise MapError(f"resolution must be a positive number, got {self.resolution!r}")
        data.setflags(write=False)
        object.__setattr__(self, "data", data)
        object.__setattr__(self, "resolution", float(self.resolution))
        object.__setattr__(self, "origin", tuple(float(v) for v in self.origin))

    @property
    def height(self) -> int:
        return int(self.data.shape[0])

    @property
    def width(self) -> int:
        return int(self.data.shape[1])

    @property
    def bounds(self) -> tuple[float, float, float, float]:
        """``(xmin, ymin, xmax, ymax)`` of the grid in the map frame (yaw ignored)."""
        x, y, _ = self.origin
        return (x, y, x + self.width * self.resolution, y + self.height * self.resolution)

    def cell_of(self, points: ArrayLike) -> np.ndarray:
        """``(n, 2)`` ``(row, col)`` of the cells holding ``points`` (may be off the grid)."""
        pts = np.asarray(points, float).reshape(-1, 2)
        x, y, _ = self.origin
        col = np.floor((pts[:, 0] - x) / self.resolution)
        row = np.floor((pts[:, 1] - y) / self.resolution)
        return np.column_stack([row, col]).astype(int)


# --------------------------------------------------------------------------- reading


def read_map(yaml_path: str | Path) -> OccupancyMap:
    """Read a nav2 map (YAML and its PGM or PNG image).

    Raises
    ------
    MapError
        With a one-line reason for a missing file, a missing or bad key, or an
        unreadable image.
    """
    path = Path(yaml_path)
    meta = _read_yaml(path)
    image = Path(meta["image"])
    if not image.is_absolute():
        image = path.parent / image
    grey, alpha = _read_image(image)
    return OccupancyMap(
        occupancy(
            grey, alpha, meta["mode"], meta["negate"], meta["occupied_thresh"], meta["free_thresh"]
        )[::-1],
        meta["resolution"],
        tuple(meta["origin"]),
    )


def occupancy(
    grey: np.ndarray,
    alpha: np.ndarray | None,
    mode: str,
    negate: bool,
    occupied_thresh: float,
    free_thresh: float,
) -> np.ndarray:
    """Cell values of an image, top row first, by nav2's rules (see the module doc).

    Examples
    --------
    >>> occupancy(np.array([[0, 205, 254]], np.uint8), None, "trinary", False, 0.65, 0.196)
    array([[100,  -1,   0]], dtype=int8)
    """
    g = np.asarray(grey, np.uint8)
    if mode == "raw":
        return np.where(g <= OCCUPIED, g, UNKNOWN).astype(np.int8)
    f32 = np.float32
    p = g.astype(f32) / f32(255)
    if not negate:
        p = f32(1) - p
    occ_t, free_t = f32(occupied_thresh), f32(free_thresh)
    out = np.full(g.shape, UNKNOWN, np.int8)
    out[p >= occ_t] = OCCUPIED
    out[p <= free_t] = FREE
    if mode == "scale":
        between = (p > free_t) & (p < occ_t)
        scaled = (p - free_t) / (occ_t - free_t) * f32(100)
        # C's round(): halves away from zero (numpy's rounds them to even)
        out[between] = (np.floor(scaled[between] + f32(0.5))).astype(np.int8)
    if alpha is not None:
        out[np.asarray(alpha) < 255] = UNKNOWN
    return out


def _read_yaml(path: Path) -> dict:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise MapError("no such map file", path) from None
    except (OSError, UnicodeDecodeError) as e:
        raise MapError(f"cannot read the map file: {e}", path) from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        raise MapError(f"not valid YAML{where}", path) from None
    if not isinstance(doc, dict):
        raise MapError("a map file is a YAML mapping (image, resolution, origin, ...)", path)
    for key in ("image", "resolution", "origin", "negate", "occupied_thresh", "free_thresh"):
        if key not in doc:
            raise MapError(f"missing key {key!r} (nav2 map_server requires it)", path)
    if not isinstance(doc["image"], str) or not doc["image"]:
        raise MapError("'image' must be the image file name", path)
    out: dict = {"image": doc["image"]}
    out["resolution"] = _number(doc["resolution"], "resolution", path)
    if not out["resolution"] > 0:
        raise MapError(f"'resolution' must be > 0, got {doc['resolution']!r}", path)
    origin = doc["origin"]
    if not isinstance(origin, list) or len(origin) != 3:
        raise MapError(f"'origin' must be [x, y, yaw], got {origin!r}", path)
    out["origin"] = [_number(v, "origin", path) for v in origin]
    for key in ("occupied_thresh", "free_thresh"):
        out[key] = _number(doc[key], key, path)
        if not 0 <= out[key] <= 1:
            raise MapError(f"{key!r} must be in [0, 1], got {doc[key]!r}", path)
    if not out["free_thresh"] < out["occupied_thresh"]:
        # Otherwise a grey level would be both free and occupied (map_server's
        # trinary rule tests occupied first, so the map would read as walls).
        raise MapError(
            f"'free_thresh' ({doc['free_thresh']!r}) must be below 'occupied_thresh' "
            f"({doc['occupied_thresh']!r}); swapped?",
            path,
        )
    negate = doc["negate"]
    if isinstance(negate, bool) or (isinstance(negate, int) and negate in (0, 1)):
        out["negate"] = bool(negate)
    else:
        raise MapError(f"'negate' must be 0 or 1, got {negate!r}", path)
    mode = doc.get("mode", "trinary")
    if not isinstance(mode, str) or mode.lower() not in MODES:
        raise MapError(f"'mode' must be one of {', '.join(MODES)}, got {mode!r}", path)
    out["mode"] = mode.lower()
    return out


def _number(value: object, key: str, path: Path) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise MapError(f"{key!r} must be a finite number, got {value!r}", path)
    return float(value)


def _read_image(path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    """8-bit grey levels (top row first) and the alpha channel if the image has one."""
    try:
        raw = path.read_bytes()
    except FileNotFoundError:
        raise MapError("no such image file (the map's 'image')", path) from None
    except OSError as e:
        raise MapError(f"cannot read the image: {e}", path) from None
    if raw[:2] in (b"P2", b"P5"):
        return _read_pgm(raw, path), None
    return _read_with_pillow(raw, path)


def _read_pgm(raw: bytes, path: Path) -> np.ndarray:
    """A binary (P5) or plain (P2) PGM, 8 or 16 bits, scaled to 8 bits as ImageMagick does."""
    fields: list[bytes] = []
    pos = 2
    while len(fields) < 3:
        while pos < len(raw) and raw[pos : pos + 1].isspace():
            pos += 1
        if raw[pos : pos + 1] == b"#":
            end = raw.find(b"\n", pos)
            pos = len(raw) if end < 0 else end + 1
            continue
        start = pos
        while pos < len(raw) and not raw[pos : pos + 1].isspace() and raw[pos : pos + 1] != b"#":
            pos += 1
        if start == pos:
            raise MapError("truncated PGM header", path)
        fields.append(raw[start:pos])
    try:
        width, height, maxval = (int(f) for f in fields)
    except ValueError:
        raise MapError("bad PGM header (width, height, maxval must be integers)", path) from None
    if width <= 0 or height <= 0 or not 0 < maxval < 65536:
        raise MapError(f"bad PGM header: {width} x {height}, maxval {maxval}", path)
    n = width * height
    if raw[:2] == b"P5":
        dtype = np.dtype(">u2") if maxval > 255 else np.dtype(np.uint8)
        body = raw[pos + 1 : pos + 1 + n * dtype.itemsize]
        if len(body) < n * dtype.itemsize:
            raise MapError(f"the PGM has fewer pixels than its {width} x {height} header", path)
        values = np.frombuffer(body, dtype).astype(np.int64)
    else:
        try:
            values = np.array([int(t) for t in raw[pos:].split()[:n]], np.int64)
        except ValueError:
            raise MapError("a plain PGM holds integers only", path) from None
        if len(values) < n:
            raise MapError(f"the PGM has fewer pixels than its {width} x {height} header", path)
    if values.max(initial=0) > maxval:
        raise MapError(f"a PGM pixel exceeds its maxval {maxval}", path)
    if maxval != 255:
        values = (values * 255 + maxval // 2) // maxval
    return values.reshape(height, width).astype(np.uint8)


def _read_with_pillow(raw: bytes, path: Path) -> tuple[np.ndarray, np.ndarray | None]:
    import io

    from PIL import Image, UnidentifiedImageError

    try:
        img: Image.Image = Image.open(io.BytesIO(raw))
        img.load()
    except (UnidentifiedImageError, OSError, ValueError) as e:
        raise MapError(f"cannot read the image (PGM or PNG expected): {e}", path) from None
    if img.mode == "P":
        img = img.convert("RGBA" if "transparency" in img.info else "RGB")
    alpha = None
    if img.mode in ("LA", "RGBA", "La", "RGBa", "PA"):
        alpha = np.asarray(img.getchannel("A"), np.uint8)
    if img.mode.startswith("I;16") or img.mode == "I":
        v = np.asarray(img, np.int64)
        grey = ((np.clip(v, 0, 65535) * 255 + 32767) // 65535).astype(np.uint8)
    else:
        grey = np.asarray(img.convert("L"), np.uint8)
    return grey, alpha


# --------------------------------------------------------------------------- writing


def write_map(occ_map: OccupancyMap, yaml_path: str | Path) -> Path:
    """Write ``occ_map`` as nav2's ``map_saver`` does in trinary mode: YAML + PGM.

    Cells of value <= 25 are written free (grey 254), >= 65 occupied (0), the
    rest and unknown as 205; the YAML carries map_saver's fixed thresholds
    0.65 / 0.196, so reading it back gives 0 / 100 / -1. The image is
    ``<yaml stem>.pgm`` beside the YAML. Returns the image path.
    """
    path = Path(yaml_path)
    image = path.with_suffix(".pgm")
    d = occ_map.data.astype(np.int16)
    grey = np.full(d.shape, _SAVE_UNKNOWN, np.uint8)
    lo, hi = (round(t * 100) for t in _SAVE_THRESH)
    known = (d >= 0) & (d <= 100)
    grey[known & (d <= lo)] = _SAVE_FREE
    grey[known & (d >= hi)] = _SAVE_OCCUPIED
    grey = grey[::-1]
    header = f"P5\n# CREATOR: buvc.config.maps {occ_map.resolution:.3f} m/pix\n"
    header += f"{occ_map.width} {occ_map.height}\n255\n"
    image.write_bytes(header.encode("ascii") + grey.tobytes())
    x, y, yaw = occ_map.origin
    path.write_text(
        f"image: {image.name}\nmode: trinary\nresolution: {occ_map.resolution:.3f}\n"
        f"origin: [{x:.3f}, {y:.3f}, {yaw:.7g}]\nnegate: 0\n"
        f"occupied_thresh: {_YAML_THRESH[1]}\nfree_thresh: {_YAML_THRESH[0]}\n",
        encoding="utf-8",
    )
    return image


# --------------------------------------------------------------------------- environment


def map_environment(occ_map: OccupancyMap, positions: ArrayLike) -> Environment:
    """The free space of ``occ_map`` that holds the robots, as an Environment.

    Parameters
    ----------
    occ_map
        The map; only cells of value 0 are free.
    positions
        ``(n, 2)`` robot positions in the map frame; all must be on free cells
        4-connected to one another.

    Raises
    ------
    MapError
        If a robot is off the map or not on a free cell, or the robots are in
        free areas not connected through free cells.

    Examples
    --------
    >>> d = np.zeros((4, 4), np.int8); d[1:3, 1:3] = 100
    >>> env = map_environment(OccupancyMap(d, 1.0), [[0.5, 0.5]])
    >>> env.free_area, len(env.obstacles)
    (12.0, 1)
    """
    pts = np.asarray(positions, float).reshape(-1, 2)
    labels, _ = ndimage.label(occ_map.data == FREE)
    cells = occ_map.cell_of(pts)
    found = set()
    for i, (r, c) in enumerate(cells):
        if not (0 <= r < occ_map.height and 0 <= c < occ_map.width):
            raise MapError(
                f"robot {i} at ({pts[i, 0]:g}, {pts[i, 1]:g}) is outside the map "
                f"{_show_bounds(occ_map.bounds)}"
            )
        value = int(occ_map.data[r, c])
        if value != FREE:
            what = "unknown" if value == UNKNOWN else f"occupied ({value})"
            raise MapError(
                f"robot {i} at ({pts[i, 0]:g}, {pts[i, 1]:g}) is on an {what} "
                f"cell of the map, not a free one"
            )
        found.add(int(labels[r, c]))
    if len(found) > 1:
        first = {int(labels[r, c]): i for i, (r, c) in reversed(list(enumerate(cells)))}
        a, b = sorted(first[k] for k in found)[:2]
        raise MapError(
            f"robots {a} and {b} are in free areas of the map that no free path "
            "connects; put all robots in one area"
        )
    if not found:
        raise MapError("no robots to place on the map")
    free = shapely.orient_polygons(_cells_polygon(labels == found.pop(), occ_map))
    region = Polygon(np.asarray(free.exterior.coords))
    obstacles = tuple(Polygon(np.asarray(h.coords)[::-1]) for h in free.interiors)  # CCW
    return Environment(region, obstacles)


def _cells_polygon(mask: np.ndarray, occ_map: OccupancyMap) -> BaseGeometry:
    """The union of the cell squares of ``mask``: exact, in metres, one polygon."""
    pad = np.pad(mask, ((0, 0), (1, 1))).astype(np.int8)
    step = np.diff(pad, axis=1)
    rows, starts = np.nonzero(step == 1)
    _, ends = np.nonzero(step == -1)  # same row order: one end per start
    boxes = shapely.box(starts, rows, ends, rows + 1)  # in cell units: exact integers
    geom = shapely.simplify(shapely.union_all(boxes), 0)  # drops collinear vertices only
    if geom.geom_type != "Polygon":  # 4-connected cells always union to one polygon
        raise MapError(f"the free area is not one polygon ({geom.geom_type})")
    x, y, _ = occ_map.origin
    h = occ_map.resolution
    return shapely.transform(geom, lambda c: np.round(c * h + (x, y), _DIGITS))


def _show_bounds(b: tuple[float, float, float, float]) -> str:
    return f"[{b[0]:g}, {b[2]:g}] x [{b[1]:g}, {b[3]:g}]"


# --------------------------------------------------------------------------- making maps


def rasterize(
    environment: Environment, resolution: float, *, wall: float = 0.1, padding: int = 5
) -> OccupancyMap:
    """A map of an environment, as a SLAM run might give it.

    A cell is free when its square lies in F, occupied when it is not but lies
    within ``wall`` metres of F (walls and obstacle rims), and unknown
    otherwise (outside the walls, inside large obstacles). The grid covers the
    region's bounding box plus ``padding`` cells on each side; the origin is
    its lower-left corner, yaw 0.

    Examples
    --------
    >>> env = Environment(Polygon.rectangle(0, 0, 1, 1))
    >>> m = rasterize(env, 0.25, wall=0.25, padding=2)
    >>> m.data.shape, int((m.data == 0).sum()), int((m.data == 100).sum())
    ((8, 8), 16, 20)
    """
    xmin, ymin, xmax, ymax = environment.bounds
    h = float(resolution)
    nx = math.ceil(round((xmax - xmin) / h, 9)) + 2 * padding
    ny = math.ceil(round((ymax - ymin) / h, 9)) + 2 * padding
    cols, rows = np.meshgrid(np.arange(nx), np.arange(ny))
    x0 = xmin + (cols - padding) * h
    y0 = ymin + (rows - padding) * h
    boxes = shapely.box(x0, y0, x0 + h, y0 + h)
    free_space = environment.free_geometry
    tight = free_space.buffer(1e-9 * h)  # float noise on cell edges must not make walls
    shapely.prepare(tight)
    data = np.full((ny, nx), UNKNOWN, np.int8)
    near = shapely.dwithin(free_space, boxes, wall - 1e-6 * h)  # a cell at exactly wall is not
    data[near] = OCCUPIED
    data[shapely.covers(tight, boxes)] = FREE
    origin = (round(xmin - padding * h, _DIGITS), round(ymin - padding * h, _DIGITS), 0.0)
    return OccupancyMap(data, h, origin)


def paper_room(resolution: float = 0.05) -> OccupancyMap:
    """The room of the paper's TurtleBot3 experiment (Sec. 7) as a map.

    5 m x 5 m with a 1 m box in the middle ([2, 3] x [2, 3], as the
    ``turtlebot-buvc-obstacle`` scenario places it), 0.1 m walls and unknown
    space outside them and inside the box, as a SLAM map shows them. The
    shipped ``scenarios/maps/paper-room.yaml`` is ``write_map(paper_room(), ...)``.
    """
    env = Environment(Polygon.rectangle(0, 0, 5, 5), (Polygon.rectangle(2, 2, 3, 3),))
    return rasterize(env, resolution, wall=0.1, padding=5)


__all__ = [
    "FREE",
    "MODES",
    "OCCUPIED",
    "UNKNOWN",
    "OccupancyMap",
    "map_environment",
    "occupancy",
    "paper_room",
    "rasterize",
    "read_map",
    "write_map",
]
