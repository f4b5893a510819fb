"""The paper report: our Table 2 beside the paper's, and the strategy comparison."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

PAPER_SCENARIOS = ("paper-1", "paper-2", "paper-3", "paper-4", "paper-5", "paper-6")
TURTLEBOT_SCENARIOS = ("turtlebot-cvt", "turtlebot-buvc", "turtlebot-buvc-obstacle")
OBSTACLE_SCENARIOS = ("paper-5", "paper-6", "turtlebot-buvc-obstacle", "u-turn", "hole-detour")
DETOUR_SCENARIOS = ("u-turn", "hole-detour")

# Table 2 of Cao et al. (2023): iterations, cost and mean position error "when stable".
PAPER_TABLE2 = {
    "paper-1": (140, 0.0074, 0.00083),
    "paper-2": (123, 0.0079, 0.00094),
    "paper-3": (189, 0.0078, 0.00012),
    "paper-4": (267, 0.0019, 0.00089),
    "paper-5": (146, 0.0036, 0.00110),
    "paper-6": (119, 0.0047, 0.00121),
}


@dataclass(frozen=True)
class Row:
    """One run's line of the report."""

    scenario: str
    strategy: str
    summary: dict
    figure: str | None = None
    animation: str | None = None


def _fmt(x, spec=".4g") -> str:
    return "—" if x is None else format(x, spec)


def table2(rows: Sequence[Row]) -> str:
    """Markdown: the paper's Table 2 columns beside ours, plus our safety columns."""
    head = (
        "| scenario | iterations (paper) | iterations (ours) | cost (paper) | cost (ours) "
        "| whole-space cost (ours) | mean error (paper) | mean error (ours) | converged "
        "| min pair gap | min clearance |\n"
        "|---|---:|---:|---:|---:|---:|---:|---:|:---:|---:|---:|"
    )
    lines = [head]
    for r in rows:
        s = r.summary
        it, cost, err = PAPER_TABLE2.get(r.scenario, (None, None, None))
        lines.append(
            f"| {r.scenario} | {_fmt(it, 'd')} | {s['iterations']} | {_fmt(cost)} "
            f"| {s['cost']:.4g} | {_fmt(s.get('coverage_cost'))} | {_fmt(err)} "
            f"| {s['mean_position_error']:.2g} "
            f"| {'yes' if s['converged'] else 'no'} | {_fmt(s['min_pair_gap'], '.3f')} "
            f"| {_fmt(s['min_obstacle_clearance'], '.3f')} |"
        )
    return "\n".join(lines)


def strategy_table(pairs: Sequence[tuple[Row, Row]]) -> str:
    """Markdown: ``paper`` against ``project`` on the scenarios with obstacles."""
    lines = [
        "| scenario | strategy | converged | iterations | final cost | substituted steps "
        "| min clearance |",
        "|---|---|:---:|---:|---:|---:|---:|",
    ]
    for pair in pairs:
        for r in pair:
            s = r.summary
            lines.append(
                f"| {r.scenario} | {r.strategy} | {'yes' if s['converged'] else 'no'} "
                f"| {s['iterations']} | {s['cost']:.4g} | {s.get('substituted_steps', 0)} "
                f"| {_fmt(s['min_obstacle_clearance'], '.3f')} |"
            )
    return "\n".join(lines)


DIFFERENCES = """\
Why our numbers differ from the paper's: the paper's MATLAB settings are not
published. We map its 1000 x 1000 area to a 5 x 5 region (Table 1's positions
fit it) on a 1000 x 1000 grid, integrate Eq. 13 with dt = 0.1 and K_p = K_d = 1
under a speed limit of 1, and call a run stable when the mean distance to the
pursued target stays below 1e-3 of the region's size for three iterations while
the cost has stopped falling. The paper's cost values are of another scale
(they are not the raw Eq. 2 integral over a 5 x 5 region: its plain-CVT optimum
for nine robots is 9 s^4/6 = 11.574 with s = 5/3), so compare the cost columns
by their trend between scenarios, not by value. Iteration counts depend on dt
and the gains; the paper's Eq. 13 with K_d = 1 is under-damped, which is why
our runs need more iterations than the paper reports. The limited-range
scenarios (3-6) converge slowest because neighbour sets switch as distances
cross r_c.
"""


def report_markdown(
    rows: Sequence[Row],
    pairs: Sequence[tuple[Row, Row]],
    seconds: float,
    turtlebot: Sequence[Row] = (),
) -> str:
    """The whole ``report.md``."""
    parts = [
        "# buvc: the paper's scenarios",
        "",
        "Cao et al., *Distributed Weighted Coverage for Multi-Robot Systems in Non-Convex "
        "Environment*, Appl. Sci. 2023, 13, 8530 — reproduced with `buvc paper`.",
        "",
        "## Table 2, ours beside the paper's",
        "",
        table2(rows),
        "",
        DIFFERENCES,
        "`whole-space cost` charges every free point to its nearest robot at the squared "
        "distance capped at the cell range (it falls in every run; the cost over the cells "
        "need not when the range is limited). "
        "Safety columns: `min pair gap` is the smallest |p_i - p_j| - r_i - r_j over all pairs "
        "and iterations (>= 0: no two robots ever touch); `min clearance` the smallest "
        "distance from a robot to an obstacle or the region's edge minus its radius.",
        "",
    ]
    if turtlebot:
        parts += ["## TurtleBot3 experiment (paper Sec. 7), simulated", "", table2(turtlebot), ""]
    if pairs:
        parts += [
            "## Obstacle strategies: `paper` (Algorithm 1) against `project`",
            "",
            strategy_table(pairs),
            "",
            "`project` drives to the closest point of the cell that the robot reaches by a "
            "straight safe segment; `paper` steps along the obstacle's tangent (Algorithm 1, "
            "lines 7-11). Both keep every robot clear of obstacles. Where no robot's centroid "
            "ever leaves straight, safe reach (0 substituted steps) the two strategies are the "
            "same run.",
            "",
        ]
    parts += figures_markdown([*rows, *turtlebot], pairs)
    parts += [f"_All runs took {seconds:.0f} s in total._", ""]
    return "\n".join(parts)


FIGURES_NOTE = """\
Each figure: (a)-(c) the cells at the start, at about a quarter of the run and at
the end (dark blue: buffer, no cell; hatched: hidden from the robot behind an
obstacle, where visibility is on), (d) the density, (e) the cost, (f) what the
stop rule tests (the mean distance to the pursued targets, black, against the
tolerance; each robot's distance faint), (g) the final areas, (h) the pair
distances against r_i + r_j. With a limited range, ticks along the bottom of (e)
and (f) mark the iterations where a pair crossed r_c and the cells switched.
"""


def figures_markdown(rows: Sequence[Row], pairs: Sequence[tuple[Row, Row]] = ()) -> list[str]:
    """The report's figure section: every run's figure, the detour scenarios under both
    obstacle strategies side by side; nothing at all (no heading) without figures."""
    shown = [r for r in rows if r.figure]
    both = [(a, b) for a, b in pairs if a.figure and b.figure]
    if not shown and not both:
        return []
    parts = ["## Figures", "", FIGURES_NOTE]
    for r in shown:
        parts += [f"### {r.scenario}", "", f"![{r.scenario}]({r.figure})", ""]
        if r.animation:
            parts += [f"Animation (cells beside the cost and the stop rule): "
                      f"[{r.animation}]({r.animation})", ""]
    for a, b in both:
        parts += [f"### {a.scenario}: `{a.strategy}` against `{b.strategy}`", "",
                  f"`{a.strategy}` strategy:", "", f"![{a.scenario} {a.strategy}]({a.figure})",
                  "", f"`{b.strategy}` strategy:", "", f"![{b.scenario} {b.strategy}]({b.figure})",
                  ""]
        for r in (a, b):
            if r.animation:
                parts += [f"Animation ({r.strategy}): [{r.animation}]({r.animation})", ""]
    return parts
