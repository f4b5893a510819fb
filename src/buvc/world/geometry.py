"""Small pure geometry helpers over numpy arrays (points, segments, polygons)."""

from __future__ import annotations

import numpy as np

__all__ = ["point_segment_distance", "polygon_edges"]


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


def polygon_edges(ring: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start and end points of the edges of a ring, closed or not.

    A repeated first vertex is dropped only when it is exactly equal: a
    tolerance would merge real vertices at large coordinates (UTM, ~1e6 m).

    Examples
    --------
    >>> a, b = polygon_edges(np.array([[5e5, 4e6], [5e5 + 1, 4e6], [5e5 + 1e-3, 4e6 + 1e-3]]))
    >>> len(a), b[-1].tolist()
    (3, [500000.0, 4000000.0])
    """
    ring = np.asarray(ring, float)
    if len(ring) > 1 and np.array_equal(ring[0], ring[-1]):
        ring = ring[:-1]
    return ring, np.roll(ring, -1, axis=0)
