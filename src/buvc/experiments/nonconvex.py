"""The report's non-convex tables: each obstacle scenario with and without visibility,
under each obstacle strategy (docs/method.md, "Obstacle strategies").

One table per scenario: the largest hidden share of a cell over the run (the part of
a Sec. 4.1 cell its robot cannot see), the substituted robot-steps, iterations,
whether it converged, and the final cost over the cells.

Examples
--------
>>> rows = [{"scenario": "s", "visibility": v, "strategy": "paper", "hidden_share": 0.2,
...          "substituted": 3, "robots_substituted": 1, "iterations": 10, "converged": True,
...          "cost": 0.5, "min_clearance": 0.01} for v in (True, False)]
>>> print(nonconvex_section(rows)[3].splitlines()[0])
### `s`
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

# The scenarios with obstacles, holes or dents, each run six ways.
NONCONVEX_SCENARIOS = (
    "paper-5",
    "paper-6",
    "paper-wall",
    "hole-detour",
    "u-turn",
    "turtlebot-buvc-obstacle",
)
STRATEGIES = ("paper", "paper-body", "project")
VISIBILITIES = (True, False)


def variants(names: Sequence[str] = NONCONVEX_SCENARIOS) -> list[tuple[str, str, bool]]:
    """Every ``(scenario, strategy, visibility)`` the tables need."""
    return [(n, s, v) for n in names for v in VISIBILITIES for s in STRATEGIES]


def hidden_share(result) -> float:
    """The largest hidden share of a cell over the run: hidden area over the area of the
    Sec. 4.1 cell (the visible cell plus its hidden part when visibility is on)."""
    hidden = result.hidden_areas
    if hidden is None or not hidden.size:
        return 0.0
    whole = result.areas + (hidden if result.scenario.cells.visibility else 0.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        share = np.where(whole > 1e-12, hidden / np.where(whole > 1e-12, whole, 1.0), 0.0)
    return float(np.nanmax(share))


def measure(name: str, strategy: str, visibility: bool, result) -> dict:
    """The table's row of one run."""
    s = result.summary()
    return {
        "scenario": name,
        "strategy": strategy,
        "visibility": bool(visibility),
        "hidden_share": hidden_share(result),
        "substituted": int(result.substituted.sum()),
        "robots_substituted": int(result.substituted.any(axis=0).sum()),
        "iterations": int(s["iterations"]),
        "converged": bool(s["converged"]),
        "cost": float(s["cost"]),
        "min_clearance": s["min_obstacle_clearance"],
    }


NOTE = """\
`hidden share`: the largest part of a robot's Sec. 4.1 cell (convex cell minus the
obstacles) that the robot cannot see, over all robots and iterations. `visibility
on`: cells are what the robot sees (Sec. 4.2); `off`: the Sec. 4.1 cells, hidden
points kept. `substituted`: robot-steps with a substitute target (robots). `paper`
is Algorithm 1 as listed (only in an obstacle's band, with the centroid hidden
behind an obstacle); `paper-body` this project's variant for the robot's disc;
`project` the closest point reachable by a straight safe segment. A run that did
not converge stalled against a wall or reached its iteration limit.
"""


def nonconvex_section(rows: Sequence[dict]) -> list[str]:
    """The report's section: one markdown table per scenario, in the order of ``rows``."""
    if not rows:
        return []
    out = ["## Non-convex scenarios: visibility and obstacle strategies", "", NOTE]
    names = list(dict.fromkeys(r["scenario"] for r in rows))
    for name in names:
        mine = [r for r in rows if r["scenario"] == name]
        lines = [
            f"### `{name}`",
            "",
            "| visibility | strategy | hidden share | substituted | converged | iterations "
            "| final cost | min clearance |",
            "|---|---|---:|---:|:---:|---:|---:|---:|",
        ]
        for r in mine:
            clr = r["min_clearance"]
            lines.append(
                f"| {'on' if r['visibility'] else 'off'} | {r['strategy']} "
                f"| {100 * r['hidden_share']:.1f} % | {r['substituted']} "
                f"({r['robots_substituted']}) | {'yes' if r['converged'] else 'no'} "
                f"| {r['iterations']} | {r['cost']:.4g} "
                f"| {'—' if clr is None else format(clr, '.3f')} |"
            )
        out += ["\n".join(lines), ""]
    return out
