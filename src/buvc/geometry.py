"""Small pure geometry helpers over numpy arrays (points, segments, polygons)."""

from __future__ import annotations

import numpy as np


def point_segment_distance(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from each point to each segment.

    Parameters
    ----------
    points
        ``(p, 2)`` points.
    a, b
        ``(s, 2)`` segment end points.

    Returns
    -------
    ``(p, s)`` distances.
    """
    points = np.asarray(points, float).reshape(-1, 2)
    a = np.asarray(a, float).reshape(-1, 2)
    b = np.asarray(b, float).reshape(-1, 2)
    ab = b - a
    ll = np.einsum("ij,ij->i", ab, ab)
    ap = points[:, None, :] - a[None, :, :]
    t = np.einsum("psk,sk->ps", ap, ab) / np.where(ll > 0, ll, 1.0)
    t = np.clip(t, 0.0, 1.0)
    closest = a[None] + t[..., None] * ab[None]
    return np.hypot(*(points[:, None, :] - closest).transpose(2, 0, 1))


def segments_intersect(p0, p1, a, b) -> np.ndarray:
    """Whether segment ``p0 p1`` (one, shape ``(2,)``) properly meets each segment ``a b``."""
    p0 = np.asarray(p0, float)
    p1 = np.asarray(p1, float)
    a = np.asarray(a, float).reshape(-1, 2)
    b = np.asarray(b, float).reshape(-1, 2)

    def cross(o, u, v):
        return (u[..., 0] - o[..., 0]) * (v[..., 1] - o[..., 1]) - (u[..., 1] - o[..., 1]) * (
            v[..., 0] - o[..., 0]
        )

    d1 = cross(a, b, p0)
    d2 = cross(a, b, p1)
    d3 = cross(p0, p1, a)
    d4 = cross(p0, p1, b)
    return (d1 * d2 <= 0) & (d3 * d4 <= 0) & ~((d1 == 0) & (d2 == 0) & (d3 == 0) & (d4 == 0))


def segment_segment_distance(p0, p1, a, b) -> np.ndarray:
    """Distance between segment ``p0 p1`` and each segment ``a b`` (``(s,)``)."""
    p0 = np.asarray(p0, float)
    p1 = np.asarray(p1, float)
    a = np.asarray(a, float).reshape(-1, 2)
    b = np.asarray(b, float).reshape(-1, 2)
    d = np.minimum(
        point_segment_distance(np.stack([p0, p1]), a, b).min(axis=0),
        np.minimum(
            point_segment_distance(a, p0[None], p1[None])[:, 0],
            point_segment_distance(b, p0[None], p1[None])[:, 0],
        ),
    )
    return np.where(segments_intersect(p0, p1, a, b), 0.0, d)


def polygon_edges(ring: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and end points of the edges of a closed ring given without repetition."""
    ring = np.asarray(ring, float)
    if len(ring) > 1 and np.allclose(ring[0], ring[-1]):
        ring = ring[:-1]
    return ring, np.roll(ring, -1, axis=0)


def polygon_area(ring: np.ndarray) -> float:
    """Signed area of a ring (positive when counter-clockwise)."""
    x, y = np.asarray(ring, float).T
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
