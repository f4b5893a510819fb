"""The paper report: our Table 2 beside the paper's, and the strategy comparison."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

PAPER_SCENARIOS = ("paper-1", "paper-2", "paper-3", "paper-4", "paper-5", "paper-6")
TURTLEBOT_SCENARIOS = ("turtlebot-cvt", "turtlebot-buvc", "turtlebot-buvc-obstacle")
OBSTACLE_SCENARIOS = (
    "paper-5",
    "paper-6",
    "paper-wall",
    "turtlebot-buvc-obstacle",
    "u-turn",
    "hole-detour",
)
DETOUR_SCENARIOS = ("u-turn", "hole-detour")
WALL_SCENARIO = "paper-wall"  # centroids behind an obstacle: Algorithm 1 at work

# Sec. 7: the TurtleBot3 runs' time to the final allocation, in seconds.
PAPER_TURTLEBOT_SECONDS = {"turtlebot-buvc": 26.0, "turtlebot-buvc-obstacle": 41.0}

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
    dt: float | None = None  # the controller's time step: simulated s = iterations x dt
    extra: dict | None = None  # per-run numbers some tables need (masses, hidden area, ...)


def _fmt(x, spec=".4g") -> str:
    return "—" if x is None else format(x, spec)


def _seconds(r: Row) -> float | None:
    return None if r.dt is None else r.summary["iterations"] * r.dt


def table2(rows: Sequence[Row]) -> str:
    """Markdown: the paper's Table 2 columns beside ours, plus our safety columns.

    The cost column is the whole-space cost (every free point charged to its
    nearest robot), which follows the paper's trend; the cost over the cells,
    which falls with the cell range, is kept beside it.
    """
    head = (
        "| scenario | iterations (paper) | iterations (ours) | simulated s (ours) | ratio "
        "| cost (paper) | cost (ours, whole space) | cost over cells (ours) "
        "| mean error (paper) | mean error (ours) | converged | min pair gap | min clearance |\n"
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|:---:|---:|---:|"
    )
    lines = [head]
    for r in rows:
        s = r.summary
        it, cost, err = PAPER_TABLE2.get(r.scenario, (None, None, None))
        ratio = None if it is None else s["iterations"] / it
        lines.append(
            f"| {r.scenario} | {_fmt(it, 'd')} | {s['iterations']} | {_fmt(_seconds(r), '.1f')} "
            f"| {_fmt(ratio, '.2f')} | {_fmt(cost)} | {_fmt(s.get('coverage_cost'))} "
            f"| {s['cost']:.4g} | {_fmt(err)} | {s['mean_position_error']:.2g} "
            f"| {'yes' if s['converged'] else 'no'} | {_fmt(s['min_pair_gap'], '.3f')} "
            f"| {_fmt(s['min_obstacle_clearance'], '.3f')} |"
        )
    return "\n".join(lines)


def turtlebot_table(rows: Sequence[Row]) -> str:
    """Markdown: the simulated TurtleBot3 runs in seconds beside the paper's 26 s and 41 s."""
    lines = [
        "| scenario | simulated s (paper) | iterations (ours) | simulated s (ours) | converged "
        "| min pair gap | min clearance |",
        "|---|---:|---:|---:|:---:|---:|---:|",
    ]
    for r in rows:
        s = r.summary
        lines.append(
            f"| {r.scenario} | {_fmt(PAPER_TURTLEBOT_SECONDS.get(r.scenario), '.0f')} "
            f"| {s['iterations']} | {_fmt(_seconds(r), '.1f')} "
            f"| {'yes' if s['converged'] else 'no'} | {_fmt(s['min_pair_gap'], '.3f')} "
            f"| {_fmt(s['min_obstacle_clearance'], '.3f')} |"
        )
    return "\n".join(lines)


def lambda_table(rows: Sequence[Row]) -> str:
    """Markdown: the distinct-lambda variants, areas and masses against lambda.

    ``rho`` is Spearman's rank correlation with lambda (1: the same order).
    """
    lines = [
        "| variant | density | iterations | simulated s | rho(lambda, area) | rho(lambda, mass) "
        "| areas, lambda = 0.1 .. 0.9 | masses, lambda = 0.1 .. 0.9 |",
        "|---|---|---:|---:|---:|---:|---|---|",
    ]
    for r in rows:
        x = r.extra or {}
        lines.append(
            f"| {r.scenario} | {x.get('density', '—')} | {r.summary['iterations']} "
            f"| {_fmt(_seconds(r), '.1f')} | {_fmt(x.get('rho_area'), '.2f')} "
            f"| {_fmt(x.get('rho_mass'), '.2f')} "
            f"| {' '.join(format(a, '.2f') for a in x.get('areas_by_lambda', []))} "
            f"| {' '.join(format(m, '.3f') for m in x.get('masses_by_lambda', []))} |"
        )
    return "\n".join(lines)


LAMBDA_NOTE = """\
Table 1 gives every robot lambda = 0.5, so the claim "more uncertainty, larger
cell" cannot show in paper-2..6 themselves. These variants give the nine robots
lambda = 0.1, 0.2, ..., 0.9 in Table 1's order and change nothing else. Under the
constant density (paper-2, paper-3) the converged areas follow lambda; under the
Gaussian density (paper-4..6) the masses (each cell's share of the density)
follow it, but the areas need not: a cell near the density's peak is small
however uncertain its robot. The order is a rank correlation, not strict: the
buffer moves toward the more certain of two neighbours, but where a robot ends
also depends on its place among the others.
"""


def wall_section(row: Row) -> str:
    """Markdown: what Algorithm 1 did where centroids fall behind the obstacle."""
    s, x = row.summary, row.extra or {}
    return "\n".join(
        [
            f"`{row.scenario}` ({'converged' if s['converged'] else 'not converged'} after "
            f"{s['iterations']} iterations, {_fmt(_seconds(row), '.1f')} s): a plate across the "
            "middle, the density behind it, cells of Sec. 4.1 (hidden points kept). "
            "Algorithm 1 as listed substitutes only for a robot within r_i + delta of the "
            "plate whose centroid is hidden behind it. "
            f"Virtual centroids were used in {s.get('substituted_steps', 0)} robot-steps by "
            f"{x.get('robots_substituted', '—')} robots; the hidden area (cell points in S_i) "
            f"is {_fmt(x.get('hidden_area_start'), '.3f')} at the start and "
            f"{_fmt(x.get('hidden_area_end'), '.3f')} at the end; min clearance "
            f"{_fmt(s['min_obstacle_clearance'], '.3f')}.",
        ]
    )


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
fit it) on a 1000 x 1000 grid, integrate Eq. 13 with dt = 0.25, K_p = 1 and
K_d = 0.95 under a speed limit of 1 (dt and K_d chosen by a sweep so that all
six iteration counts fall within x1.5 of the paper's), cap range-limited cells
at the provably safe r_c/2 - r_i, and call a run stable when the mean distance
to the pursued target stays below 1e-3 of the region's size for three
iterations while the cost has stopped falling (`stop.rule: paper`, every
robot within tolerance of its centroid, is the paper's own test). Part of the
paper's ordering holds (2 faster than 1, 3 slower than 2, 5 and 6 faster than
4); part does not (our 3, constant density with a range, is slower than 4,
and the disc of 6 slows it more than the corner block of 5). The paper's cost
values are of another scale (its plain-CVT optimum for nine robots in a 5 x 5
square would be 9 s^4/6 = 11.574 with s = 5/3), so compare the cost columns by
their trend between scenarios, not by value.
"""


def _table2_section(rows: Sequence[Row]) -> list[str]:
    return [
        "## Table 2, ours beside the paper's",
        "",
        table2(rows),
        "",
        DIFFERENCES,
        "`simulated s` is iterations x dt (the robots' time, not the computer's); "
        "`ratio` our iterations over the paper's. "
        "`cost (ours, whole space)` charges every free point to its nearest robot at the "
        "squared distance capped at the cell range (it falls in every run and, like the "
        "paper's, rises from scenario 1 to 2, where the cost over the cells halves); "
        "`cost over cells` is Eq. 2 summed over the cells, which buffers and the cell range "
        "shrink, so it need not fall. "
        "Safety columns: `min pair gap` is the smallest |p_i - p_j| - r_i - r_j over all pairs "
        "and iterations (>= 0: no two robots ever touch); `min clearance` the smallest "
        "distance from a robot to an obstacle or the region's edge minus its radius.",
        "",
    ]


def report_markdown(
    rows: Sequence[Row],
    pairs: Sequence[tuple[Row, Row]],
    seconds: float,
    turtlebot: Sequence[Row] = (),
    lambdas: Sequence[Row] = (),
    wall: Row | None = None,
    campaign: tuple[Sequence[dict], str | None, int] | None = None,
    nonconvex: Sequence[dict] = (),
    *,
    ran: int = 0,
    kept: int = 0,
) -> str:
    """The whole ``report.md``.

    ``seconds`` is the wall time of the job that wrote it, which ran ``ran``
    runs; ``kept`` more were finished by an earlier job into the same folder.
    ``campaign``: ``(cells, figure, points planned)`` of the localisation-error
    campaign (:func:`campaign_section`). ``nonconvex``: the rows of
    :func:`buvc.experiments.nonconvex.measure`, one table per scenario.
    """
    from buvc.experiments.nonconvex import nonconvex_section

    parts = [
        "# buvc: the paper's scenarios",
        "",
        "Cao et al., *Distributed Weighted Coverage for Multi-Robot Systems in Non-Convex "
        "Environment*, Appl. Sci. 2023, 13, 8530 — reproduced with `buvc paper`.",
        "",
    ]
    if rows:
        parts += _table2_section(rows)
    if turtlebot:
        parts += [
            "## TurtleBot3 experiment (paper Sec. 7), simulated",
            "",
            turtlebot_table(turtlebot),
            "",
            "The paper's robots reach their final allocation after 26 s (Sec. 7.2) and "
            "41 s (Sec. 7.3); ours are simulated unicycles at the Burger's limits "
            "(0.22 m/s, 2.84 rad/s), simulated s = iterations x dt.",
            "",
        ]
    if lambdas:
        parts += [
            "## More uncertainty, larger cell: distinct lambda",
            "",
            lambda_table(lambdas),
            "",
            LAMBDA_NOTE,
        ]
    if wall is not None:
        parts += [
            "## Centroids behind an obstacle: Algorithm 1 at work",
            "",
            wall_section(wall),
            "",
        ]
        if wall.figure:
            parts += [f"![{wall.scenario}]({wall.figure})", ""]
    if pairs:
        parts += [
            "## Obstacle strategies: `paper` (Algorithm 1) against `project`",
            "",
            strategy_table(pairs),
            "",
            "`project` drives to the closest point of the cell that the robot reaches by a "
            "straight safe segment; `paper` (Algorithm 1, lines 7-11) steps delta along the "
            "obstacle's tangent, or toward the nearest robot (line 9), only for a robot in an "
            "obstacle's band whose centroid is hidden behind an obstacle. All keep every robot "
            "clear of obstacles. Where no centroid is ever substituted (0 substituted steps) "
            "the strategies are the same run.",
            "",
        ]
    parts += nonconvex_section(nonconvex)
    if campaign is not None:
        parts += campaign_section(*campaign)
    parts += figures_markdown([*rows, *turtlebot], pairs)
    parts += [footer(seconds, ran, kept), ""]
    return "\n".join(parts)


def footer(seconds: float, ran: int, kept: int = 0) -> str:
    """The report's last line: what the job that wrote it ran, in how long.

    >>> footer(30.4, 12)
    '_This job ran all 12 runs in 30 s (wall time)._'
    >>> footer(3.2, 1, kept=11)
    '_This job ran 1 of these 12 runs, in 3 s (wall time); 11 were kept from an earlier job._'
    """
    if kept <= 0:
        return f"_This job ran all {ran} runs in {seconds:.0f} s (wall time)._"
    return (
        f"_This job ran {ran} of these {ran + kept} runs, in {seconds:.0f} s (wall time); "
        f"{kept} were kept from an earlier job._"
    )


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
            parts += [
                f"Animation (cells beside the cost and the stop rule): "
                f"[{r.animation}]({r.animation})",
                "",
            ]
    for a, b in both:
        parts += [
            f"### {a.scenario}: `{a.strategy}` against `{b.strategy}`",
            "",
            f"`{a.strategy}` strategy:",
            "",
            f"![{a.scenario} {a.strategy}]({a.figure})",
            "",
            f"`{b.strategy}` strategy:",
            "",
            f"![{b.scenario} {b.strategy}]({b.figure})",
            "",
        ]
        for r in (a, b):
            if r.animation:
                parts += [f"Animation ({r.strategy}): [{r.animation}]({r.animation})", ""]
    return parts


LARGE_CAMPAIGN = """\
**The large campaign is a separate run, not repeated here.** `benchmarks/campaign.py`
(in the repository) runs the same comparison with many more trials per point, with the
`gaussian` (the robust kind's chance constraint) and `drift` models beside `uniform`,
and on `benchmarks/campaign-crowd.yaml`, a world where a density peak presses the
robots together (there BUVC's true discs do overlap under noise and robust cells keep
them apart); its figures are `docs/img/campaign*.png` and its measured rates, trial
counts and intervals are in README.md, section "Localisation error, robust cells and
Monte Carlo campaigns". More trials here: `buvc paper --only campaign --campaign-trials N`.
"""


def campaign_section(
    cells: Sequence[dict], figure: str | None = None, planned: int | None = None
) -> list[str]:
    """The report's campaign: what was run, the figure, the table, the price of robustness.

    Examples
    --------
    >>> cell = {"scenario": "paper-2", "kind": "robust", "level": 0.2, "model": "uniform",
    ...         "trials": 4, "contacts": 0, "pair_contacts": 0, "wall_contacts": 0,
    ...         "contact_rate": 0.0, "contact_rate_95": [0.0, 0.6024], "min_pair_gap": 0.01,
    ...         "min_clearance": 0.02, "coverage_cost": 14.0, "settle_median": 59.0,
    ...         "iterations": 100, "resolution": 0.1, "trial_seconds": 1.0}
    >>> text = "\\n".join(campaign_section([cell], "campaign/campaign.png", 1))
    >>> "0 / 4" in text and "[0.00, 0.60]" in text and "benchmarks/campaign.py" in text
    True
    """
    from buvc.experiments.campaign import price, table

    trials = sorted({int(c["trials"]) for c in cells})
    levels = sorted({float(c["level"]) for c in cells})
    names = list(dict.fromkeys(c["scenario"] for c in cells))
    caps = ", ".join(
        f"{n} {max(int(c['iterations']) for c in cells if c['scenario'] == n)}" for n in names
    )
    total = sum(int(c["trials"]) for c in cells)
    contacts = sum(int(c["contacts"]) for c in cells)
    cpu = sum(float(c.get("trial_seconds", 0.0)) for c in cells)
    parts = [
        "## Localisation error: true contacts against noise level (a small campaign)",
        "",
        f"{'/'.join(map(str, trials))} seeded trials per point (seeds 0, 1, ...; random starts "
        f"near each scenario's own, the same for every kind and level) of "
        f"{', '.join(names)}, for each cell kind, under uniform localisation error "
        f"|e_i| <= lambda_i L with L in {{{', '.join(f'{x:g}' for x in levels)}}}: robots "
        "plan on estimates, contacts are counted on the true positions (a trial has a "
        "contact if in any iteration a true pair gap or wall clearance is below zero). "
        f"Grid {cells[0].get('resolution', 0.1):g}, at most {caps} iterations. "
        f"{total} trials, {contacts} with a true contact; the trials took {cpu:.0f} s in "
        "the workers (wall clock, summed).",
        "",
    ]
    if planned is not None and len(cells) < planned:
        parts += [f"> Only {len(cells)} of the {planned} points finished.", ""]
    parts += [
        f"With {'/'.join(map(str, trials))} trials a point's interval is wide: a rate of 0 "
        "says only that the rate is below the interval's upper end (Clopper-Pearson 95 %). "
        "These counts are far too small for the safety claim; they show the trend and the "
        "price of robustness.",
        "",
    ]
    if figure:
        parts += [f"![campaign]({figure})", ""]
    parts += [table(cells), ""]
    rows = price(cells)
    if rows:
        parts += [
            "The price of robustness, robust against buvc cells on the same seeds "
            "(whole-space coverage cost at the end; iterations until it settles within "
            '2 % of its final value; robots that hold still "settle" early):',
            "",
            "| scenario | L | coverage cost, robust / buvc | settle iterations, buvc "
            "| settle iterations, robust |",
            "|---|---:|---:|---:|---:|",
        ]
        for r in rows:
            ratio = "—" if r["cost_ratio"] is None else f"{r['cost_ratio']:.2f}"
            parts.append(
                f"| {r['scenario']} | {r['level']:g} | {ratio} "
                f"| {r['settle_buvc']:.0f} | {r['settle_robust']:.0f} |"
            )
        parts.append("")
    parts += [LARGE_CAMPAIGN]
    return parts
