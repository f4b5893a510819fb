"""Algorithm 1's virtual centroid (docs/method.md, "Obstacle strategies").

Robot ``i`` replaces its centroid ``c_i`` by a virtual centroid
``p_i + delta t`` only when both tests of Algorithm 1, line 7, hold:

* ``c_i`` lies in the invisible set ``S_i`` or in an obstacle: the robot's disc,
  swept along the straight segment ``p_i c_i``, meets a piece of the free
  space's boundary (an obstacle, a hole, or a dent of the region's edge). The
  first piece it meets is *the blocking obstacle*;
* the robot is on that obstacle's band: within ``r_i + delta`` of it (the
  obstacle dilated by the robot's radius, plus one step).

Then ``t`` is the unit tangent of the blocking obstacle at the point nearest
to ``p_i``, in the sense of the robot's last motion projected on it (line 10);
when that projection vanishes, in the sense of the nearest robot's last motion
(line 9 and case (b) of Sec. 4.2). Otherwise the robot heads for ``c_i`` and
the safe step clips what would touch a wall.

Two fallbacks the paper does not give (named in docs/method.md):

* ``toward-centroid sense``: when neither motion gives a sense (both zero or
  perpendicular to the boundary, e.g. at the start of a run), the sense of
  ``c_i - p_i`` along the tangent, and ``+t`` if that too is zero;
* ``perpendicular``: a projection "vanishes" when the motion is within
  ``PERPENDICULAR_DEG`` degrees of the boundary's normal.

Examples
--------
>>> from buvc.world.environment import Circle, Environment, Polygon
>>> env = Environment(Polygon.rectangle(0, 0, 4, 4), (Circle((2.0, 2.0), 1.0),))
>>> p = np.array([[0.75, 2.0]])              # 0.25 from the disc, radius 0.2
>>> choice = virtual_centroid(0, p, p - [[0.1, 0.05]], np.array([3.5, 2.0]), 0.2, env, 0.3)
>>> choice.part, np.round(choice.target, 3).tolist()   # part 1: the disc (0 is the edge)
(1, [0.75, 2.3])
>>> far = np.array([[0.2 + 0.01, 2.0]])       # beyond r + delta = 0.5 of the disc
>>> virtual_centroid(0, far, far, np.array([3.5, 2.0]), 0.2, env, 0.3).part
-1
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import cast

import numpy as np

from buvc.motion.safe import ray_cast
from buvc.world.boundary import BoundaryPart as BoundaryPart
from buvc.world.boundary import boundary_pieces
from buvc.world.environment import Environment

PERPENDICULAR_DEG = 5.0  # a motion this close to the normal has no tangential sense


@dataclass(frozen=True)
class Choice:
    """What Algorithm 1 gives robot ``i``: its target and the blocking part.

    ``part`` is the index into :func:`boundary_parts` of the obstacle the
    virtual centroid follows, or ``-1`` when the robot heads for its centroid.
    """

    target: np.ndarray
    part: int


def boundary_parts(env: Environment) -> tuple[BoundaryPart, ...]:
    """The pieces of ``env``'s boundary: region rings, polygon rings, then circles.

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


def blocking_part(p, c, radius: float, env: Environment, parts=None) -> int:
    """The first piece the robot's disc meets on the way ``p -> c``, or ``-1``.

    ``-1`` means ``c`` is reachable straight and safely: not in ``S_i`` nor in
    an obstacle (for a robot of this radius).
    """
    p = np.asarray(p, float)
    d = np.asarray(c, float) - p
    length = float(np.hypot(*d))
    if length < 1e-12:
        return -1
    u = (d / length)[None]
    if ray_cast(p, u, radius, env)[0] >= length:  # the common case: nothing in the way
        return -1
    parts = boundary_parts(env) if parts is None else parts
    hits = [float(ray_cast(p, u, radius, cast(Environment, part))[0]) for part in parts]
    k = int(np.argmin(hits))
    return k if hits[k] < length else -1


def _sense(motion, tangent) -> float:
    """+1 / -1: the sense of ``motion`` along ``tangent``; 0 when it has none."""
    m = float(np.hypot(*motion))
    if m < 1e-9:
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
) -> Choice:
    """Algorithm 1, lines 7-12, for robot ``i``.

    Parameters
    ----------
    i
        The robot.
    positions, previous
        ``(n, 2)`` every robot's position now (``p_k``) and one iteration ago
        (``p_{k-1}``); robot ``i``'s own row and its nearest robot's are used.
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
    """
    p = np.asarray(positions[i], float)
    c = np.asarray(centroid, float)
    k = blocking_part(p, c, radius, env, parts)
    if k < 0:
        return Choice(c.copy(), -1)
    parts = boundary_parts(env) if parts is None else parts
    point, dist = parts[k].nearest(p)
    if dist > radius + delta:
        return Choice(c.copy(), -1)  # not on the band: head for c_i, the safe step clips
    normal = (p - point) / max(dist, 1e-12)
    tangent = np.array([-normal[1], normal[0]])
    sense = _sense(p - previous[i], tangent)  # line 10
    if sense == 0.0 and len(positions) > 1:  # line 9, case (b): the nearest robot's motion
        gap = np.hypot(*(positions - p).T)
        gap[i] = np.inf
        j = int(np.argmin(gap))
        sense = _sense(positions[j] - previous[j], tangent)
    if sense == 0.0:  # fallback: toward-centroid sense
        sense = float(np.sign((c - p) @ tangent)) or 1.0
    return Choice(p + delta * sense * tangent, k)


def hidden_areas(engine, robots, cells) -> np.ndarray:
    """Each robot's hidden area: the part of its cell in its invisible set ``S_i``.

    The cell of Sec. 4.1 (convex cell minus the obstacles) less the points the
    robot sees, computed by ``engine`` with visibility off and on.
    """
    seen_all = engine.partition(robots, replace(cells, visibility=False)).areas
    seen = engine.partition(robots, replace(cells, visibility=True)).areas
    return np.maximum(np.asarray(seen_all) - np.asarray(seen), 0.0)
