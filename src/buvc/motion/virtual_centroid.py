"""Algorithm 1's virtual centroid, as the paper's listing gives it (docs/method.md,
"Obstacle strategies").

Robot ``i`` replaces its centroid ``c_i`` by a virtual centroid ``p_i + delta t``
only when both tests of Algorithm 1, line 7, hold:

* ``p_i`` lies in the band ``O + r_i`` of an obstacle ``O``: within ``r_i + delta``
  of an obstacle or a hole of the region (the obstacle dilated by the robot's
  radius, plus one step). The region's outer boundary is *not* an obstacle;
* ``c_i`` lies in the invisible set ``S_i`` or in an obstacle: the straight
  segment ``p_i c_i`` (a line, not the robot's disc) crosses an obstacle or a
  hole. A centroid the robot sees is pursued, however close the robot stands to
  a wall; the safe step clips what would touch it.

``O`` is the obstacle nearest to ``p_i`` (the one whose band holds the robot).
Then ``t`` is the unit tangent of ``O`` at its point nearest to ``p_i``, in the
sense of the robot's last motion ``p_{i,k-1} -> p_{i,k}`` projected on it
(line 10). When that motion is perpendicular to the boundary (within
:data:`PERPENDICULAR_DEG` degrees of its normal) or zero, line 9: ``t`` is the
unit direction ``p_{i,k} -> p_{j,k}`` to the nearest robot ``j``. A robot
alone in the run (no ``j``: line 9 is undefined) heads for ``c_i``.

There is no other fallback: the direction is either line 10's or line 9's.

The ``paper-body`` strategy (``body=True``) is this project's variant for robots
with a size, not the paper's: a robot of radius ``r_i`` cannot follow a segment
that grazes a wall, nor stand on a centroid closer than ``r_i`` to one. There
``c_i`` counts as hidden when the robot's *disc*, swept along ``p_i c_i``, meets an
obstacle or a hole (the outer ring still excluded), and ``O`` is the first one
it meets; the band, the tangent and lines 9-10 are as above.

Examples
--------
>>> from buvc.world.environment import Circle, Environment, Polygon
>>> env = Environment(Polygon.rectangle(0, 0, 4, 4), (Circle((2.0, 2.0), 1.0),))
>>> p = np.array([[0.75, 2.0], [0.5, 0.5]])  # robot 0 0.25 from the disc, radius 0.2
>>> behind = np.array([3.5, 2.0])             # hidden behind the disc
>>> choice = virtual_centroid(0, p, p - [[0.1, 0.05], [0, 0]], behind, 0.2, env, 0.3)
>>> choice.part, np.round(choice.target, 3).tolist()   # part 1: the disc (0 is the edge)
(1, [0.75, 2.3])
>>> virtual_centroid(0, p, p, np.array([0.3, 3.5]), 0.2, env, 0.3).part  # c_i visible
-1
>>> far = np.array([[0.2, 2.0], [0.5, 0.5]])  # 0.8 from the disc: beyond r + delta = 0.5
>>> virtual_centroid(0, far, far, behind, 0.2, env, 0.3).part
-1
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from buvc.motion.safe import ray_cast
from buvc.world.boundary import BoundaryPart, boundary_pieces
from buvc.world.environment import Environment

PERPENDICULAR_DEG = 5.0  # a motion this close to the normal has no tangential sense


@dataclass(frozen=True)
class Choice:
    """What Algorithm 1 gives robot ``i``: its target and the band's obstacle.

    ``part`` is the index into :func:`boundary_parts` of the obstacle the
    virtual centroid follows, or ``-1`` when the robot heads for its centroid.
    ``line`` is the listing's line that gave the direction (9 or 10; 0 for none).
    """

    target: np.ndarray
    part: int
    line: int = 0


def boundary_parts(env: Environment) -> tuple[BoundaryPart, ...]:
    """The pieces of ``env``'s boundary: region rings, polygon rings, then circles.

    Piece 0 is the region's outer ring, which is no obstacle (:func:`obstacle_parts`).
    They depend only on the world: an :class:`~buvc.world.environment.Environment` builds
    them once (:func:`split_boundary`) and keeps them as ``env.boundary_parts``.

    Examples
    --------
    >>> from buvc.world.environment import Circle, Polygon
    >>> env = Environment(Polygon.rectangle(0, 0, 4, 4), (Circle((2.0, 2.0), 1.0),))
    >>> parts = boundary_parts(env)
    >>> len(parts), parts is boundary_parts(env)
    (2, True)
    """
    parts = getattr(env, "boundary_parts", None)
    return parts if isinstance(parts, tuple) else split_boundary(env)


def split_boundary(env) -> tuple[BoundaryPart, ...]:
    """:func:`boundary_parts` computed afresh (:func:`buvc.world.boundary.boundary_pieces` of
    the world's rings and circles)."""
    return boundary_pieces(env.rings, env.circles)


def obstacle_parts(env: Environment) -> range:
    """Indices into :func:`boundary_parts` of the obstacles and holes: all but the
    region's outer ring (piece 0)."""
    return range(1, len(boundary_parts(env)))


def crosses(p, c, part: BoundaryPart) -> bool:
    """Whether the segment ``p c`` crosses ``part``: properly crosses one of its edges, or
    passes through the inside of its circle (touching a corner or the rim is not crossing).

    Examples
    --------
    >>> from buvc.world.boundary import boundary_pieces
    >>> (disc,) = boundary_pieces([], (np.array([[1.0, 0.0]]), np.array([0.5])))
    >>> crosses([0.0, 0.0], [2.0, 0.0], disc), crosses([0.0, 0.5], [2.0, 0.5], disc)
    (True, False)
    """
    px, py = (float(v) for v in p)
    qx, qy = (float(v) for v in c)
    a, b = part.segments
    if len(a):
        ax, ay, bx, by = a[:, 0], a[:, 1], b[:, 0], b[:, 1]
        o1 = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
        o2 = (bx - ax) * (qy - ay) - (by - ay) * (qx - ax)
        o3 = (qx - px) * (ay - py) - (qy - py) * (ax - px)
        o4 = (qx - px) * (by - py) - (qy - py) * (bx - px)
        if np.any((o1 * o2 < 0) & (o3 * o4 < 0)):
            return True
    centres, radii = part.circles
    if len(radii):
        dx, dy = qx - px, qy - py
        ll = dx * dx + dy * dy
        cx, cy = centres[:, 0], centres[:, 1]
        t = np.clip(((cx - px) * dx + (cy - py) * dy) / (ll if ll > 0 else 1.0), 0.0, 1.0)
        gap2 = (px + t * dx - cx) ** 2 + (py + t * dy - cy) ** 2
        if np.any(gap2 < radii * radii * (1.0 - 1e-12)):
            return True
    return False


def centroid_hidden(p, c, env: Environment, parts=None) -> bool:
    """Algorithm 1's ``c_i in S_i or in O``: the segment ``p_i c_i`` crosses an obstacle
    or a hole (the region's outer ring excluded)."""
    parts = boundary_parts(env) if parts is None else parts
    return any(crosses(p, c, parts[k]) for k in range(1, len(parts)))


def disc_blocker(p, c, radius: float, env: Environment, parts=None) -> int:
    """The first obstacle or hole (index into :func:`boundary_parts`) that a disc of
    ``radius`` meets on the way ``p -> c``, or ``-1`` (``paper-body``'s hidden test)."""
    p = np.asarray(p, float)
    d = np.asarray(c, float) - p
    length = float(np.hypot(*d))
    if length < 1e-12:
        return -1
    parts = boundary_parts(env) if parts is None else parts
    u = (d / length)[None]
    hits = [float(ray_cast(p, u, radius, parts[k])[0]) for k in range(1, len(parts))]
    if not hits:
        return -1
    k = int(np.argmin(hits))
    return k + 1 if hits[k] < length else -1


def band_obstacle(p, radius: float, delta: float, env: Environment, parts=None):
    """The obstacle or hole nearest to ``p``, its nearest point and distance, if that
    distance is at most ``radius + delta`` (Algorithm 1's ``p_i in O + r_i``); else ``None``."""
    parts = boundary_parts(env) if parts is None else parts
    best = None
    for k in range(1, len(parts)):
        point, dist = parts[k].nearest(np.asarray(p, float))
        if best is None or dist < best[2]:
            best = (k, point, dist)
    if best is None or best[2] > radius + delta:
        return None
    return best


def _tangential(motion, tangent) -> float:
    """+1 / -1: the sense of ``motion`` along ``tangent``; 0 when it is perpendicular."""
    m = float(np.hypot(*motion))
    if m < 1e-12:
        return 0.0
    cos_t = float(motion @ tangent) / m
    if abs(cos_t) < np.sin(np.radians(PERPENDICULAR_DEG)):
        return 0.0
    return float(np.sign(cos_t))


def virtual_centroid(
    i: int,
    positions: np.ndarray,
    previous: np.ndarray,
    centroid: np.ndarray,
    radius: float,
    env: Environment,
    delta: float,
    parts: tuple[BoundaryPart, ...] | None = None,
    body: bool = False,
) -> Choice:
    """Algorithm 1, lines 7-12, for robot ``i`` (``body``: the ``paper-body`` variant).

    Parameters
    ----------
    i
        The robot.
    positions, previous
        ``(n, 2)`` every robot's position now (``p_k``) and one iteration ago
        (``p_{k-1}``); robot ``i``'s own rows and its nearest robot's position are used.
    centroid
        ``c_i``, the centroid of robot ``i``'s cell.
    radius
        ``r_i`` (plus whatever margin the safe step keeps from walls).
    env
        The free space.
    delta
        Algorithm 1's step: the virtual centroid's distance from ``p_i`` and
        the width of the band beyond ``r_i``.
    parts
        :func:`boundary_parts` of ``env``, to reuse across calls.
    body
        The ``paper-body`` tests (the robot's disc, not a line; see the module).
    """
    parts = boundary_parts(env) if parts is None else parts
    p = np.asarray(positions[i], float)
    c = np.asarray(centroid, float)
    if body:
        k = disc_blocker(p, c, radius, env, parts)
        if k < 0:
            return Choice(c.copy(), -1)
        point, dist = parts[k].nearest(p)
        band = (k, point, dist) if dist <= radius + delta else None
    else:
        band = band_obstacle(p, radius, delta, env, parts)
        if band is not None and not centroid_hidden(p, c, env, parts):
            band = None
    if band is None:
        return Choice(c.copy(), -1)
    k, point, dist = band
    normal = (p - point) / max(dist, 1e-12)
    tangent = np.array([-normal[1], normal[0]])
    sense = _tangential(p - np.asarray(previous[i], float), tangent)
    if sense != 0.0:  # line 10: the last motion projected on the boundary
        return Choice(p + delta * sense * tangent, k, 10)
    gap = np.hypot(*(np.asarray(positions, float) - p).T)
    gap[i] = np.inf
    if not np.isfinite(gap).any() or gap.min() < 1e-12:
        return Choice(c.copy(), -1)  # no other robot (or one at p_i): line 9 is undefined
    j = int(np.argmin(gap))
    return Choice(p + delta * (positions[j] - p) / gap[j], k, 9)  # line 9: toward p_j


def can_hide(env: Environment) -> bool:
    """Whether any point of ``env`` can be hidden from another: it has an obstacle, a
    hole, or a reflex corner of its outer ring.

    Examples
    --------
    >>> from buvc.world.environment import Polygon
    >>> can_hide(Environment(Polygon.rectangle(0, 0, 2, 1)))
    False
    >>> can_hide(Environment(Polygon(np.array([[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]]))))
    True
    """
    if env.obstacles or env.region.holes:
        return True
    ring = np.asarray(env.region.exterior, float)
    edge = np.roll(ring, -1, axis=0) - ring
    after = np.roll(edge, -1, axis=0)
    turn = edge[:, 0] * after[:, 1] - edge[:, 1] * after[:, 0]
    return bool((turn > 1e-12).any() and (turn < -1e-12).any())


def hidden_area_of(engine, robots, cells, partition) -> np.ndarray:
    """:func:`hidden_areas` of the robots of ``partition`` (the cells at ``robots``' positions
    under ``cells``), reusing its areas: one more partition, the other visibility setting.

    Zero, with no partition at all, where nothing can be hidden (:func:`can_hide`).
    """
    if not can_hide(engine.environment):
        return np.zeros(len(partition.areas))
    other = engine.partition(robots, replace(cells, visibility=not cells.visibility)).areas
    seen_all, seen = (partition.areas, other) if not cells.visibility else (other, partition.areas)
    return np.maximum(np.asarray(seen_all, float) - np.asarray(seen, float), 0.0)


def hidden_areas(engine, robots, cells) -> np.ndarray:
    """Each robot's hidden area: the part of its cell in its invisible set ``S_i``.

    The cell of Sec. 4.1 (convex cell minus the obstacles) less the points the
    robot sees, computed by ``engine`` with visibility off and on.
    """
    seen_all = engine.partition(robots, replace(cells, visibility=False)).areas
    seen = engine.partition(robots, replace(cells, visibility=True)).areas
    return np.maximum(np.asarray(seen_all) - np.asarray(seen), 0.0)
