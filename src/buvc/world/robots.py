"""The robot team: positions, sizes and positioning uncertainties."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np
from numpy.typing import ArrayLike

__all__ = ["Robots", "per_robot"]


def per_robot(values: ArrayLike, n: int) -> np.ndarray:
    """``values`` as an ``(n,)`` float array: itself when it already is one, else
    broadcast (a read-only view). Callers only read it.

    Examples
    --------
    >>> per_robot(0.5, 3).tolist()
    [0.5, 0.5, 0.5]
    """
    a = np.asarray(values, dtype=float)
    if a.shape == (n,):
        return a
    return np.full(n, float(a)) if a.ndim == 0 else np.broadcast_to(a, (n,))


@dataclass(frozen=True)
class Robots:
    """An immutable team of ``n`` disc robots.

    Parameters
    ----------
    positions
        ``(n, 2)`` centres.
    radii
        ``(n,)`` radii ``r_i >= 0``.
    uncertainties
        ``(n,)`` positioning-uncertainty factors ``lambda_i`` in ``[0, 1]``.
    communication_ranges
        ``(n,)`` per-robot communication ranges ``r_c,i`` (``inf``: unlimited; NaN:
        the cells' ``communication_range``), or ``None``: that one range for all
        (docs/method.md, Range).
    headings
        ``(n,)`` start headings in the map frame (rad, counter-clockwise from +x), or
        ``None``: every robot starts facing +x (:meth:`start_headings`).

    Examples
    --------
    >>> team = Robots.make([[0, 0], [1, 0]], radius=0.2, uncertainty=0.5)
    >>> team.n
    2
    """

    positions: np.ndarray
    radii: np.ndarray
    uncertainties: np.ndarray
    communication_ranges: np.ndarray | None = None
    headings: np.ndarray | None = None

    def __post_init__(self) -> None:
        p = np.array(self.positions, dtype=float).reshape(-1, 2)
        r = per_robot(self.radii, len(p)).copy()
        lam = per_robot(self.uncertainties, len(p)).copy()
        for a in (p, r, lam):
            a.setflags(write=False)
        if self.communication_ranges is not None:
            rc = per_robot(self.communication_ranges, len(p)).copy()
            rc.setflags(write=False)
            object.__setattr__(self, "communication_ranges", rc)
        if self.headings is not None:
            h = per_robot(self.headings, len(p)).copy()
            h.setflags(write=False)
            object.__setattr__(self, "headings", h)
        object.__setattr__(self, "positions", p)
        object.__setattr__(self, "radii", r)
        object.__setattr__(self, "uncertainties", lam)

    @classmethod
    def make(
        cls, positions: ArrayLike, radius: ArrayLike = 0.0, uncertainty: ArrayLike = 0.0
    ) -> Robots:
        """Build a team, broadcasting scalar ``radius`` and ``uncertainty``."""
        return cls(
            np.asarray(positions, dtype=float),
            np.asarray(radius, dtype=float),
            np.asarray(uncertainty, dtype=float),
        )

    @property
    def n(self) -> int:
        return len(self.positions)

    def with_positions(self, positions: np.ndarray) -> Robots:
        """The same robots at new positions (the other, already checked, arrays shared)."""
        p = np.array(positions, dtype=float).reshape(-1, 2)
        if len(p) != self.n:
            return Robots(
                p, self.radii, self.uncertainties, self.communication_ranges, self.headings
            )
        p.setflags(write=False)
        team = object.__new__(Robots)
        for f in fields(self):
            object.__setattr__(team, f.name, p if f.name == "positions" else getattr(self, f.name))
        return team

    def start_headings(self) -> np.ndarray:
        """The ``(n,)`` start headings (zeros when the scenario gives none).

        >>> Robots.make([[0, 0], [1, 0]]).start_headings()
        array([0., 0.])
        """
        return np.zeros(self.n) if self.headings is None else np.array(self.headings)

    def subset(self, index: np.ndarray | Sequence[int]) -> Robots:
        """The robots selected by ``index`` (an index array or boolean mask)."""
        rc, h = self.communication_ranges, self.headings
        return Robots(
            self.positions[index],
            self.radii[index],
            self.uncertainties[index],
            None if rc is None else rc[index],
            None if h is None else h[index],
        )
