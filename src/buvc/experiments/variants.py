"""Variants of the paper's scenarios that exercise its claims.

Table 1 gives all nine robots the same uncertainty (lambda = 0.5), so paper-2..6
cannot show the claim "a more uncertain robot gets a larger cell". The
``-lambda`` variants give the nine robots distinct uncertainties
``DISTINCT_LAMBDAS`` (in Table 1's order) and change nothing else.

What the claim means at convergence: under a constant density a larger
lambda goes with a larger area; under a non-uniform density the cells also
shrink where the density is high, so the ordering holds for the cell's mass
(its share of the density), not necessarily for its area.
:func:`rank_correlation` measures both.

Examples
--------
>>> sc = load("paper-2-lambda")
>>> sc.name, sc.robots.uncertainties.tolist()[:3]
('paper-2-lambda', [0.1, 0.2, 0.3])
>>> round(rank_correlation([0.1, 0.2, 0.3], [1.0, 3.0, 2.0]), 2)
0.5
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from buvc.config import load as config
from buvc.config.scenario import Scenario
from buvc.world.robots import Robots

__all__ = [
    "DISTINCT_LAMBDAS",
    "LAMBDA_BASES",
    "LAMBDA_VARIANTS",
    "SUFFIX",
    "load",
    "mean_ranks",
    "rank_correlation",
]

DISTINCT_LAMBDAS = (0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9)
LAMBDA_BASES = ("paper-2", "paper-3", "paper-4", "paper-5", "paper-6")
SUFFIX = "-lambda"
LAMBDA_VARIANTS = tuple(b + SUFFIX for b in LAMBDA_BASES)


def load(name: str, overrides: Sequence[str] = ()) -> Scenario:
    """A built-in scenario, a scenario file, or one of ``LAMBDA_VARIANTS``."""
    if name not in LAMBDA_VARIANTS:
        return config.load(name, list(overrides))
    base = config.load(name[: -len(SUFFIX)], list(overrides))
    team = base.robots
    lams = np.resize(np.array(DISTINCT_LAMBDAS), team.n)
    return base.replace(
        name=name,
        robots=Robots(team.positions, team.radii, lams),
        description=f"{base.description}; distinct lambda 0.1 .. 0.9",
    )


def rank_correlation(x: ArrayLike, y: ArrayLike) -> float:
    """Spearman's rank correlation of ``x`` and ``y`` (ties share their mean rank).

    The Pearson correlation of the ranks, as ``scipy.stats.spearmanr`` computes it
    (``nan`` when either is constant), without importing ``scipy.stats`` (most of a
    short run's start-up).

    Examples
    --------
    >>> round(rank_correlation([1, 2, 3, 4], [1, 3, 2, 4]), 6)
    0.8
    """
    a, b = mean_ranks(x), mean_ranks(y)
    if np.ptp(a) == 0 or np.ptp(b) == 0:
        return float("nan")
    return float(np.corrcoef(np.column_stack([a, b]), rowvar=False)[1, 0])


def mean_ranks(values: ArrayLike) -> np.ndarray:
    """1-based ranks of ``values``, ties sharing their mean rank.

    Examples
    --------
    >>> mean_ranks([3.0, 1.0, 3.0]).tolist()
    [2.5, 1.0, 2.5]
    """
    v = np.asarray(values, float).ravel()
    order = np.argsort(v, kind="mergesort")
    s = v[order]
    first = np.r_[True, s[1:] != s[:-1]]
    dense = np.cumsum(first)  # 1-based group of each sorted value
    ends = np.r_[np.flatnonzero(first), len(s)]  # groups' start offsets, then n
    ranks = np.empty(len(v))
    ranks[order] = 0.5 * (ends[dense] + ends[dense - 1] + 1)
    return ranks
