"""The cell kinds: what each puts into the cell formula.

A scenario names its kind (``cells.kind``, docs/scenarios.md); the code asks the
kind's :class:`CellKind` what it does instead of comparing names. The formula is
docs/method.md's "Cells, weights and buffers": the half-plane of robot ``i`` toward
``j`` is ``(q - p_i) . u_ij <= (1 + (lambda_i - lambda_j) / 2) (D - r_i - r_j) / 2``.

Examples
--------
>>> cell_kind("buffered")
CellKind(name='buffered', radii=True, uncertainties=False, margins=False)
>>> [k.name for k in KINDS.values() if k.uncertainties]
['buvc', 'robust']
>>> cell_kind("bvc")
Traceback (most recent call last):
...
buvc.errors.ScenarioError: cells.kind: unknown cell kind 'bvc'; choose one of voronoi, \
buffered, buvc, robust
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

from buvc.errors import ScenarioError

__all__ = ["CELL_KINDS", "KINDS", "CellKind", "cell_kind"]


@dataclass(frozen=True)
class CellKind:
    """One cell kind: which robot properties enter its cells.

    Attributes
    ----------
    name
        The kind's name in a scenario (``cells.kind``).
    radii
        The robots' radii ``r_i`` enter the half-planes (buffered cells); without
        them, ``r_i = 0`` in the formula.
    uncertainties
        The positioning uncertainties ``lambda_i`` enter the half-planes (the
        paper's BUVC); without them, ``lambda_i = 0``.
    margins
        Every radius grows by the localisation model's error margins
        (:func:`buvc.world.localization.robust_margins`): the pair margin in the
        cells and the default cell range, the wall margin in the safe step.
    """

    name: str
    radii: bool
    uncertainties: bool
    margins: bool

    @property
    def plain(self) -> bool:
        """Plain Voronoi cells: no radius, uncertainty or margin enters them.

        >>> cell_kind("voronoi").plain, cell_kind("buvc").plain
        (True, False)
        """
        return not (self.radii or self.uncertainties or self.margins)


#: Every kind by name, in the order the docs list them (read-only).
KINDS: Mapping[str, CellKind] = MappingProxyType(
    {
        k.name: k
        for k in (
            CellKind("voronoi", radii=False, uncertainties=False, margins=False),
            CellKind("buffered", radii=True, uncertainties=False, margins=False),
            CellKind("buvc", radii=True, uncertainties=True, margins=False),
            CellKind("robust", radii=True, uncertainties=True, margins=True),
        )
    }
)

#: The kinds' names (the choices of ``cells.kind``).
CELL_KINDS = tuple(KINDS)


def cell_kind(name: str) -> CellKind:
    """The kind called ``name``.

    Raises
    ------
    buvc.errors.ScenarioError
        For a name that is not a kind, listing the kinds.
    """
    kind = KINDS.get(name)
    if kind is None:
        raise ScenarioError(
            f"unknown cell kind {name!r}; choose one of {', '.join(CELL_KINDS)}", key="cells.kind"
        )
    return kind
