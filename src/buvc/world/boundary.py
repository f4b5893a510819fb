"""The boundary of the free space, prepared once per world, and how a disc meets it.

Two views of the same boundary, both built once and kept on the
:class:`~buvc.world.environment.Environment` (``env.walls``, ``env.boundary_parts``):

* :class:`Walls`: every straight edge and circle obstacle with its unit tangent,
  normal and length, for the safe step's ray casts;
* :class:`BoundaryPart`: one connected piece (a ring or a circle), the
  obstacle (or hole) of Algorithm 1 (:mod:`buvc.motion.virtual_centroid`; piece 0,
  the region's outer ring, is none).

:func:`cast_numpy` is the numpy ray cast of every robot's disc against the walls
(the reference of the compiled one; :func:`buvc.motion.safe.cast` picks one through
:func:`buvc.kernels.chosen`). Dot products are written out per component, so a
robot's result does not depend on how many robots are in the call. This module
needs only numpy: the world hands it its rings and circles.

Examples
--------
>>> square = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0], [0.0, 2.0]])
>>> parts = boundary_pieces([square], (np.array([[1.0, 1.0]]), np.array([0.5])))
>>> len(parts), parts[1].nearest(np.array([1.0, 2.0]))[1]
(2, 0.5)
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Protocol

import numpy as np

from buvc.world.geometry import point_segment_distance, polygon_edges

__all__ = [
    "BLOCK",
    "BoundaryPart",
    "HasBoundary",
    "Walls",
    "boundary_pieces",
    "cast_numpy",
    "walls_of",
]

BLOCK = 1 << 20  # numbers per temporary array in the ray casts


class HasBoundary(Protocol):
    """What :meth:`Walls.of` reads: an :class:`~buvc.world.environment.Environment`'s
    straight edges ``(a, b)`` and circles ``(centres, radii)``."""

    @property
    def segments(self) -> tuple[np.ndarray, np.ndarray]: ...

    @property
    def circles(self) -> tuple[np.ndarray, np.ndarray]: ...


@dataclass(frozen=True, eq=False)
class Walls:
    """The boundary of the free space, prepared for ray casts (one per world).

    Attributes
    ----------
    a, b
        ``(s, 2)`` straight boundary edges (region rings and polygon obstacles).
    tangent, normal, length, ok
        Per edge: unit tangent, unit normal, length, and whether it has one.
    centres, radii
        ``(c, 2)`` and ``(c,)`` circle obstacles.
    """

    a: np.ndarray
    b: np.ndarray
    tangent: np.ndarray
    normal: np.ndarray
    length: np.ndarray
    ok: np.ndarray
    centres: np.ndarray
    radii: np.ndarray

    @classmethod
    def of(cls, env: HasBoundary) -> Walls:
        """The walls of an :class:`~buvc.world.environment.Environment`."""
        a, b = env.segments
        centres, radii = env.circles
        ab = b - a
        length = np.hypot(ab[:, 0], ab[:, 1])
        ok = length > 0
        tang = ab / np.where(ok, length, 1.0)[:, None]
        normal = np.column_stack([-tang[:, 1], tang[:, 0]])
        return cls(a, b, tang, normal, length, ok, centres, radii)


def walls_of(env: HasBoundary) -> Walls:
    """The :class:`Walls` of ``env``: its cached ones, or built from anything with the
    ``segments`` and ``circles`` of an :class:`~buvc.world.environment.Environment`."""
    walls = getattr(env, "walls", None)
    return walls if isinstance(walls, Walls) else Walls.of(env)


@dataclass(frozen=True, eq=False)
class BoundaryPart:
    """One connected piece of the free space's boundary: a ring or a circle.

    It has the ``segments`` and ``circles`` attributes of an
    :class:`~buvc.world.environment.Environment`, so ``ray_cast`` works on it alone.
    """

    segments: tuple[np.ndarray, np.ndarray]
    circles: tuple[np.ndarray, np.ndarray]

    @cached_property
    def walls(self) -> Walls:
        """This piece prepared for ray casts, built once."""
        return Walls.of(self)

    def nearest(self, p: np.ndarray) -> tuple[np.ndarray, float]:
        """The point of this piece closest to ``p`` and its distance."""
        a, b = self.segments
        if len(a):
            d = point_segment_distance(p[None], a, b)[0]
            k = int(np.argmin(d))
            ab = b[k] - a[k]
            t = float(np.clip((p - a[k]) @ ab / max(float(ab @ ab), 1e-300), 0.0, 1.0))
            return a[k] + t * ab, float(d[k])
        (c,), (r,) = self.circles
        off = p - c
        dist = float(np.hypot(*off))
        rim = c + off / dist * r if dist > 0 else c + np.array([r, 0.0])
        return rim, abs(dist - float(r))


def boundary_pieces(
    rings: Sequence[np.ndarray], circles: tuple[np.ndarray, np.ndarray]
) -> tuple[BoundaryPart, ...]:
    """The connected pieces of a boundary: one per ring (in order), then one per circle.

    ``rings`` are ``(k, 2)`` vertex rings (a world's region rings, then its polygon
    obstacles'); ``circles`` is ``(centres (c, 2), radii (c,))``.
    """
    empty = np.zeros((0, 2))
    no_circle = (empty, np.zeros(0))
    parts = [BoundaryPart(polygon_edges(r), no_circle) for r in rings]
    centres, radii = circles
    for k in range(len(radii)):
        circ = (np.array([centres[k]], float), np.array([radii[k]], float))
        parts.append(BoundaryPart((empty, empty), circ))
    return tuple(parts)


def cast_numpy(p: np.ndarray, u: np.ndarray, radius: np.ndarray, walls: Walls) -> np.ndarray:
    """The numpy :func:`cast` (``p (m, 2)``, ``u (m, k, 2)``, ``radius (m,)``), in blocks."""
    m, k = u.shape[:2]
    best = np.full((m, k), np.inf)
    s = len(walls.a) * 2 + len(walls.radii)
    if s == 0 or m == 0:
        return best
    rows = max(1, BLOCK // max(k * s, 1))
    for lo in range(0, m, rows):
        sl = slice(lo, lo + rows)
        pp, uu, rr = p[sl], u[sl], radius[sl]
        out = best[sl]
        if len(walls.a):
            np.minimum(out, _hit_capsules(pp, uu, rr, walls), out=out)
            np.minimum(out, _hit_discs(pp, uu, walls.a, rr[:, None]), out=out)
        if len(walls.radii):
            np.minimum(
                out, _hit_discs(pp, uu, walls.centres, walls.radii[None] + rr[:, None]), out=out
            )
    return best


def _hit_discs(p: np.ndarray, u: np.ndarray, centres: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """First ``t >= 0`` at which ``p + t u`` enters each disc, minimised over discs.

    ``radii`` is ``(m, s)``: per robot and disc.
    """
    wx = p[:, 0, None] - centres[None, :, 0]  # (m, s)
    wy = p[:, 1, None] - centres[None, :, 1]
    bq = u[..., 0, None] * wx[:, None] + u[..., 1, None] * wy[:, None]  # (m, k, s)
    cq = (wx * wx + wy * wy - radii * radii)[:, None]
    disc = bq * bq - cq
    root = -bq - np.sqrt(np.maximum(disc, 0.0))
    # Only approaching hits count; a start on the rim moving outward is free.
    hit = (disc > 0) & (bq < 0) & (root >= -1e-12)
    t = np.where(hit, np.maximum(root, 0.0), np.inf)
    t = np.where((cq < 0) & (bq < 0), 0.0, t)
    return t.min(axis=2, initial=np.inf)


def _hit_capsules(p: np.ndarray, u: np.ndarray, r: np.ndarray, walls: Walls) -> np.ndarray:
    """First contact with the flat sides of each segment's capsule."""
    a, n, tang = walls.a, walls.normal, walls.tangent
    dx = p[:, 0, None] - a[None, :, 0]  # (m, s)
    dy = p[:, 1, None] - a[None, :, 1]
    dist0 = dx * n[None, :, 0] + dy * n[None, :, 1]
    speed = u[..., 0, None] * n[None, None, :, 0] + u[..., 1, None] * n[None, None, :, 1]
    # Move toward the segment's line: touch when |signed distance| = r.
    approaching = speed * np.sign(dist0)[:, None] < 0
    with np.errstate(over="ignore", invalid="ignore"):
        t = (np.abs(dist0) - r[:, None])[:, None] / np.where(approaching, np.abs(speed), 1.0)
    t = np.maximum(t, 0.0)
    qx = dx[:, None] + t * u[..., 0, None]  # q - a
    qy = dy[:, None] + t * u[..., 1, None]
    along = (qx * tang[None, None, :, 0] + qy * tang[None, None, :, 1]) / np.where(
        walls.ok, walls.length, 1.0
    )
    valid = approaching & walls.ok & (along >= 0) & (along <= 1)
    return np.where(valid, t, np.inf).min(axis=2, initial=np.inf)
