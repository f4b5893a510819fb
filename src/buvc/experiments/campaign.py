"""Safety campaigns over noise levels: true contacts and the price of robustness.

A campaign is a set of :class:`Point` s — a scenario, a cell kind, a
localisation model and a noise level — each run as seeded Monte Carlo trials
(:func:`buvc.experiments.montecarlo.run_trials`: random starts near the scenario's own,
the same starts for every kind and level) and reduced to one summary
(:func:`run_point`): the trials with a true contact and their Clopper-Pearson
95 % interval, the whole-space coverage cost at the end and the iterations
until that cost settles. ``buvc paper`` runs a small campaign
(:data:`REPORT_SCENARIOS`, :data:`REPORT_LEVELS`, a few trials per point);
``benchmarks/campaign.py`` runs the large one.

One noise level ``L`` means the same size of error in every model
(:func:`noise_overrides`), so the models share an axis:

* ``uniform``: the error is a point of the disc of radius ``lambda_i L``;
* ``drift``: fixes within ``lambda_i L / 2`` every :data:`DRIFT_PERIOD`
  iterations and a random walk in between whose steps add up to at most
  ``lambda_i L / 2`` before the next fix (so the bound is ``lambda_i L``, as
  for ``uniform``);
* ``gaussian``: ``sigma = L / 2`` per axis (times ``lambda_i``; 95 % of the
  errors are within about ``1.22 lambda_i L``), unbounded: the ``robust``
  kind uses its chance-constrained margin for the risk ``delta``.

Examples
--------
>>> noise_overrides("drift", 0.2)
['localization.model=drift', 'localization.bound=0.1', 'localization.drift=0.0111111', \
'localization.period=10']
>>> p = Point("paper-2", "robust", 0.2, trials=2, iterations=3, resolution=0.25)
>>> cell = run_point(p)
>>> cell["trials"], cell["contacts"], cell["kind"], cell["model"]
(2, 0, 'robust', 'uniform')
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from buvc.config import cell_kinds

KINDS = cell_kinds.CELL_KINDS  # every kind, in the docs' order
MODELS = ("uniform", "gaussian", "drift")
DRIFT_PERIOD = 10
REPORT_SCENARIOS = ("paper-2", "turtlebot-buvc")
REPORT_LEVELS = (0.0, 0.2, 0.4, 0.8)
REPORT_TRIALS = 4
REPORT_RESOLUTION = 0.1
REPORT_ITERATIONS = {"paper-2": 100, "turtlebot-buvc": 400}
"""Iteration caps of the report's campaign: paper-2 settles within 100 from random
starts; the TurtleBot3 unicycles (0.22 m/s) need about 200-250."""


def noise_overrides(
    model: str, level: float, delta: float = 0.01, period: int = DRIFT_PERIOD
) -> list[str]:
    """``--set`` overrides giving ``model`` the noise level ``level`` (module docstring)."""
    level = float(level)
    if model == "uniform":
        return ["localization.model=uniform", f"localization.bound={level:g}"]
    if model == "gaussian":
        return [
            "localization.model=gaussian",
            f"localization.sigma={level / 2:g}",
            f"localization.delta={delta:g}",
        ]
    if model == "drift":
        return [
            "localization.model=drift",
            f"localization.bound={level / 2:g}",
            f"localization.drift={level / 2 / (period - 1):g}",
            f"localization.period={period}",
        ]
    raise ValueError(f"unknown noise model {model!r}; choose one of {', '.join(MODELS)}")


@dataclass(frozen=True)
class Point:
    """One point of a campaign: ``trials`` seeded trials of one setting.

    ``scenario`` is a built-in name or a file; ``resolution`` and
    ``iterations`` coarsen the runs (``grid.resolution``,
    ``stop.max_iterations``); ``delta`` is the chance constraint's risk
    (``gaussian`` only).
    """

    scenario: str
    kind: str
    level: float
    model: str = "uniform"
    trials: int = REPORT_TRIALS
    resolution: float = REPORT_RESOLUTION
    iterations: int = 100
    delta: float = 0.01

    def overrides(self) -> list[str]:
        """The ``--set`` overrides of this point."""
        return [
            f"grid.resolution={self.resolution:g}",
            f"stop.max_iterations={self.iterations}",
            f"cells.kind={self.kind}",
            *noise_overrides(self.model, self.level, self.delta),
        ]

    def folder(self) -> str:
        """A folder name for this point's trial rows."""
        return f"{self.kind}-{self.model}-{self.level:g}"


def grid(
    scenarios: Iterable[str],
    levels: Iterable[float],
    *,
    kinds: Sequence[str] = KINDS,
    models: Sequence[str] = ("uniform",),
    **settings: Any,
) -> list[Point]:
    """Every (scenario, model, kind, level) point, in that order."""
    levels = list(levels)
    return [
        Point(s, k, float(lv), m, **settings)
        for s in scenarios
        for m in models
        for k in kinds
        for lv in levels
    ]


def report_points(trials: int = REPORT_TRIALS) -> list[Point]:
    """The campaign of ``buvc paper``: :data:`REPORT_SCENARIOS` x :data:`KINDS` x
    :data:`REPORT_LEVELS`, uniform error, ``trials`` trials per point.

    Examples
    --------
    >>> pts = report_points(2)
    >>> len(pts), pts[0].scenario, pts[-1].iterations
    (32, 'paper-2', 400)
    """
    return [
        p
        for s in REPORT_SCENARIOS
        for p in grid([s], REPORT_LEVELS, trials=trials, iterations=REPORT_ITERATIONS[s])
    ]


def run_point(
    point: Point,
    *,
    workers: int | None = 1,
    scheduler: str | None = None,
    out: str | Path | None = None,
) -> dict:
    """Run one point's trials (seeds ``0 .. trials - 1``); its summary as a plain dict.

    With ``out``, the rows go to ``out/<scenario>/<kind>-<model>-<level>/`` as
    trials finish (:class:`buvc.experiments.trial_store.TrialStore`) and a rerun resumes.
    """
    from buvc.experiments import montecarlo as mc
    from buvc.experiments.trial_store import TrialStore, campaign_config
    from buvc.experiments.variants import load

    over = point.overrides()
    sc = load(point.scenario, over)
    store = None
    if out is not None:
        store = TrialStore(
            Path(out) / sc.name / point.folder(), campaign_config(sc, over), resume=True
        )
    camp = mc.run_trials(sc, range(point.trials), workers=workers, scheduler=scheduler, store=store)
    if store is not None:
        store.close()
    s = camp.summary()
    tol = mc.CONTACT_TOL
    return {
        **asdict(point),
        "scenario": sc.name,
        "trials": s["trials"],
        "contacts": s["contacts"],
        "pair_contacts": sum(r["min_pair_gap"] < -tol for r in camp.rows),
        "wall_contacts": sum(r["min_clearance"] < -tol for r in camp.rows),
        "contact_rate": s["contact_rate"],
        "contact_rate_95": s["contact_rate_95"],
        "min_pair_gap": s["min_pair_gap"],
        "min_clearance": s["min_clearance"],
        "coverage_cost": s["coverage_cost"],
        "settle_median": s["settle_iterations"]["median"],
        "max_localization_error": s["max_localization_error"],
        "seconds": s["seconds"],
        "ran": s["ran"],
        "trial_seconds": camp.trial_seconds,
        "overhead_share": s["overhead_share"],
    }


def table(cells: Sequence[dict]) -> str:
    """The campaign as a Markdown table (one line per point)."""
    lines = [
        "| scenario | noise model | kind | L | contacts / trials (pair, wall) "
        "| contact rate [95 % CI] | min true gap | min true clearance | coverage cost "
        "| settle iterations (median) |",
        "|---|---|---|---:|---:|---|---:|---:|---:|---:|",
    ]
    for c in cells:
        lo, hi = c["contact_rate_95"]
        model = c.get("model", "uniform")
        rules = cell_kinds.KINDS.get(c["kind"])
        if model == "gaussian" and rules is not None and rules.margins:  # chance-constrained
            model += f" (delta {c.get('delta', 0.01):g})"
        lines.append(
            f"| {c['scenario']} | {model} | {c['kind']} | {c['level']:g} "
            f"| {c['contacts']} / {c['trials']} ({c.get('pair_contacts', '—')}, "
            f"{c.get('wall_contacts', '—')}) | {c['contact_rate']:.2f} [{lo:.2f}, {hi:.2f}] "
            f"| {c['min_pair_gap']:.3f} | {c['min_clearance']:.3f} | {c['coverage_cost']:.3f} "
            f"| {c['settle_median']:.0f} |"
        )
    return "\n".join(lines) + "\n"


def price(cells: Sequence[dict]) -> list[dict]:
    """Robust against buvc at each (scenario, model, level): cost ratio, settling.

    Examples
    --------
    >>> cells = [{"scenario": "s", "model": "uniform", "level": 0.2, "kind": k,
    ...           "coverage_cost": c, "settle_median": i}
    ...          for k, c, i in (("buvc", 2.0, 30), ("robust", 3.0, 40))]
    >>> price(cells)
    [{'scenario': 's', 'model': 'uniform', 'level': 0.2, 'cost_ratio': 1.5, 'settle_buvc': 30, \
'settle_robust': 40}]
    """
    by = {(c["scenario"], c.get("model", "uniform"), c["level"], c["kind"]): c for c in cells}
    out = []
    for (s, m, lv, k), robust in by.items():
        base = by.get((s, m, lv, "buvc"))
        if k != "robust" or base is None:
            continue
        ratio = robust["coverage_cost"] / base["coverage_cost"] if base["coverage_cost"] else None
        out.append(
            {
                "scenario": s,
                "model": m,
                "level": lv,
                "cost_ratio": ratio,
                "settle_buvc": base["settle_median"],
                "settle_robust": robust["settle_median"],
            }
        )
    return out


def save(
    folder: str | Path, cells: Sequence[dict], settings: dict, *, figure: bool = True
) -> list[str]:
    """Write ``campaign.json``, ``campaign.md`` and (``figure``) ``campaign.png``
    (one ``campaign-<model>.png`` per model when there are several models and
    scenarios); each file atomically. Returns the names of the figures written."""
    from buvc.outputs import atomic_path, write_text

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    write_text(
        folder / "campaign.json", json.dumps({"settings": settings, "cells": list(cells)}, indent=1)
    )
    write_text(folder / "campaign.md", table(cells))
    if not figure or not cells:
        return []
    from buvc.viz.campaign import plot_campaign

    models = list(dict.fromkeys(c.get("model", "uniform") for c in cells))
    scenarios = set(c["scenario"] for c in cells)
    # One scenario: its models side by side; several: one figure per model.
    groups = (
        {"campaign.png": list(cells)}
        if len(models) == 1 or len(scenarios) == 1
        else {
            f"campaign-{m}.png": [c for c in cells if c.get("model", "uniform") == m]
            for m in models
        }
    )
    for name, group in groups.items():
        with atomic_path(folder / name) as tmp:
            plot_campaign(group, tmp)
    return list(groups)


__all__ = [
    "KINDS",
    "MODELS",
    "Point",
    "grid",
    "noise_overrides",
    "price",
    "report_points",
    "run_point",
    "save",
    "table",
]
