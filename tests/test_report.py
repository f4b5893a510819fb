"""The report's figure section: present only with figures, the detour scenarios under both
obstacle strategies; `buvc paper --no-figures` end to end."""

from __future__ import annotations

from buvc.cli import main
from buvc.report import Row, figures_markdown, report_markdown

SUMMARY = {"iterations": 10, "cost": 1.0, "coverage_cost": 1.2, "mean_position_error": 1e-3,
           "converged": True, "min_pair_gap": 0.1, "min_obstacle_clearance": 0.05,
           "substituted_steps": 3}


def row(name, strategy="project", figure=True):
    folder = name if strategy == "project" else f"{name}-{strategy}"
    return Row(name, strategy, SUMMARY, f"{folder}/figure.png" if figure else None,
               f"{folder}/animation.gif" if figure else None)


def test_no_figures_no_heading():
    text = report_markdown([row("paper-1", figure=False)],
                           [(row("u-turn", "paper", False), row("u-turn", figure=False))], 1.0)
    assert "Figures" not in text and "![" not in text
    assert figures_markdown([row("paper-1", figure=False)]) == []


def test_detour_scenarios_show_both_strategies():
    parts = "\n".join(figures_markdown([row("paper-1")],
                                       [(row("u-turn", "paper"), row("u-turn")),
                                        (row("paper-5", "paper", False), row("paper-5"))]))
    assert "## Figures" in parts and "![paper-1](paper-1/figure.png)" in parts
    assert "### u-turn: `paper` against `project`" in parts
    assert "(u-turn-paper/figure.png)" in parts and "(u-turn/figure.png)" in parts
    assert "paper-5: `paper`" not in parts  # only one strategy drawn: no comparison
    assert "stop rule" in parts  # the note says what panel (f) shows


def test_paper_command_without_figures(tmp_path, capsys):
    assert main(["paper", "--only", "hole-detour", "--no-figures", "--quiet",
                 "--out", str(tmp_path), "--jobs", "1"]) == 0
    report = (tmp_path / "report.md").read_text()
    assert "## Figures" not in report and "hole-detour" in report
    assert not list(tmp_path.rglob("*.png"))
