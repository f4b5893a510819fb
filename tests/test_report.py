"""The report's figure section: present only with figures, the detour scenarios under both
obstacle strategies; `buvc paper --no-figures` end to end."""

from __future__ import annotations

from buvc.cli import main
from buvc.experiments.report import Row, figures_markdown, report_markdown

SUMMARY = {
    "iterations": 10,
    "cost": 1.0,
    "coverage_cost": 1.2,
    "mean_position_error": 1e-3,
    "converged": True,
    "min_pair_gap": 0.1,
    "min_obstacle_clearance": 0.05,
    "substituted_steps": 3,
}


def row(name, strategy="project", figure=True):
    folder = name if strategy == "project" else f"{name}-{strategy}"
    return Row(
        name,
        strategy,
        SUMMARY,
        f"{folder}/figure.png" if figure else None,
        f"{folder}/animation.gif" if figure else None,
    )


def test_no_figures_no_heading():
    text = report_markdown(
        [row("paper-1", figure=False)],
        [(row("u-turn", "paper", False), row("u-turn", figure=False))],
        1.0,
    )
    assert "Figures" not in text and "![" not in text
    assert figures_markdown([row("paper-1", figure=False)]) == []


def test_detour_scenarios_show_both_strategies():
    parts = "\n".join(
        figures_markdown(
            [row("paper-1")],
            [
                (row("u-turn", "paper"), row("u-turn")),
                (row("paper-5", "paper", False), row("paper-5")),
            ],
        )
    )
    assert "## Figures" in parts and "![paper-1](paper-1/figure.png)" in parts
    assert "### u-turn: `paper` against `project`" in parts
    assert "(u-turn-paper/figure.png)" in parts and "(u-turn/figure.png)" in parts
    assert "paper-5: `paper`" not in parts  # only one strategy drawn: no comparison
    assert "stop rule" in parts  # the note says what panel (f) shows


def test_paper_command_without_figures(tmp_path, capsys):
    assert (
        main(
            [
                "paper",
                "--only",
                "hole-detour",
                "--no-figures",
                "--quiet",
                "--out",
                str(tmp_path),
                "--jobs",
                "1",
            ]
        )
        == 0
    )
    report = (tmp_path / "report.md").read_text()
    assert "## Figures" not in report and "hole-detour" in report
    assert not list(tmp_path.rglob("*.png"))


def test_paper_campaign_table_without_figures(tmp_path, capsys):
    """``buvc paper --only campaign``: every point of the small campaign in the report's
    table with its trial count and interval, the price of robustness, the large campaign
    cited as separate; --no-figures keeps the table and draws nothing."""
    import json

    from buvc.experiments.campaign import KINDS, REPORT_LEVELS, REPORT_SCENARIOS

    assert (
        main(
            [
                "paper",
                "--only",
                "campaign",
                "--campaign-trials",
                "1",
                "--no-figures",
                "--quiet",
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    report = (tmp_path / "report.md").read_text()
    assert "## Localisation error: true contacts against noise level" in report
    assert "## Table 2" not in report  # no paper runs asked for
    cells = json.loads((tmp_path / "campaign" / "campaign.json").read_text())["cells"]
    assert len(cells) == len(REPORT_SCENARIOS) * len(KINDS) * len(REPORT_LEVELS)
    assert {(c["scenario"], c["kind"], c["level"]) for c in cells} == {
        (s, k, lv) for s in REPORT_SCENARIOS for k in KINDS for lv in REPORT_LEVELS
    }
    for c in cells:
        assert c["trials"] == 1 and 0 <= c["contact_rate_95"][0] <= c["contact_rate_95"][1]
        line = f"| {c['scenario']} | uniform | {c['kind']} | {c['level']:g} | {c['contacts']} / 1 ("
        assert line in report
    assert "robust / buvc" in report and "benchmarks/campaign.py" in report
    assert "separate run" in report
    assert not list(tmp_path.rglob("*.png"))


def test_paper_campaign_flags_are_checked_first(tmp_path, capsys):
    assert (
        main(["paper", "--no-campaign", "--campaign-trials", "3", "--out", str(tmp_path / "r")])
        == 2
    )
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--campaign-trials" in err
    assert main(["paper", "--campaign-trials", "0", "--out", str(tmp_path / "r")]) == 2
    assert not (tmp_path / "r").exists()


def test_earlier_campaign_is_kept_by_a_partial_rerun(tmp_path, capsys):
    """``--force --only SCENARIO`` keeps an earlier report's campaign folder and section."""
    import json

    cell = {
        "scenario": "paper-2",
        "kind": "robust",
        "level": 0.4,
        "model": "uniform",
        "trials": 7,
        "contacts": 0,
        "pair_contacts": 0,
        "wall_contacts": 0,
        "contact_rate": 0.0,
        "contact_rate_95": [0.0, 0.41],
        "min_pair_gap": 0.01,
        "min_clearance": 0.02,
        "coverage_cost": 15.0,
        "settle_median": 60.0,
        "iterations": 100,
        "resolution": 0.1,
        "delta": 0.01,
        "trial_seconds": 2.0,
    }
    (tmp_path / "campaign").mkdir()
    (tmp_path / "campaign" / "campaign.json").write_text(
        json.dumps({"settings": {"points": 32}, "cells": [cell]})
    )
    (tmp_path / "report.md").write_text("old\n")
    assert (
        main(
            [
                "paper",
                "--only",
                "hole-detour",
                "--no-figures",
                "--quiet",
                "--force",
                "--out",
                str(tmp_path),
                "--jobs",
                "1",
            ]
        )
        == 0
    )
    report = (tmp_path / "report.md").read_text()
    assert "| paper-2 | uniform | robust | 0.4 | 0 / 7 (0, 0) | 0.00 [0.00, 0.41]" in report
    assert "Only 1 of the 32 points finished" in report and "hole-detour" in report
    assert (tmp_path / "campaign" / "campaign.json").exists()


def test_campaign_folder_figure_and_report_link(tmp_path):
    """The campaign's folder holds its JSON, table and figure; the report links the figure."""
    import json

    from buvc.experiments.campaign import save
    from buvc.experiments.report import campaign_section

    cells = [
        {
            "scenario": s,
            "kind": k,
            "level": lv,
            "model": "uniform",
            "trials": 3,
            "contacts": int(k == "buvc" and lv > 0),
            "pair_contacts": 0,
            "wall_contacts": 0,
            "contact_rate": 0.0,
            "contact_rate_95": [0.0, 0.7],
            "min_pair_gap": 0.01,
            "min_clearance": 0.02,
            "coverage_cost": 10.0 + lv,
            "settle_median": 40.0,
            "iterations": 100,
            "resolution": 0.1,
            "delta": 0.01,
            "trial_seconds": 1.0,
        }
        for s in ("paper-2", "turtlebot-buvc")
        for k in ("buvc", "robust")
        for lv in (0.0, 0.4)
    ]
    names = save(tmp_path / "campaign", cells, {"points": 8})
    assert names == ["campaign.png"]
    assert (tmp_path / "campaign" / "campaign.png").read_bytes()[:4] == b"\x89PNG"
    assert json.loads((tmp_path / "campaign" / "campaign.json").read_text())["cells"] == cells
    text = "\n".join(campaign_section(cells, "campaign/campaign.png", 8))
    assert "![campaign](campaign/campaign.png)" in text and "Only" not in text
    assert "| paper-2 | 0.4 | 1.00 | 40 | 40 |" in text  # robust / buvc cost, settling


def test_nonconvex_table_from_real_runs():
    import buvc
    from buvc.experiments.nonconvex import hidden_share, measure, nonconvex_section
    from buvc.sim import run

    rows = []
    for vis in (True, False):
        for strategy in ("paper", "project"):
            sc = buvc.load(
                "paper-wall",
                [
                    f"cells.visibility={str(vis).lower()}",
                    f"obstacle_strategy={strategy}",
                    "grid.resolution=0.05",
                    "stop.max_iterations=15",
                ],
            )
            result = run(sc)
            rows.append(measure("paper-wall", strategy, vis, result))
            # The share is the hidden area over the Sec. 4.1 cell, from the run's series.
            whole = result.areas + (result.hidden_areas if vis else 0.0)
            assert hidden_share(result) <= 1.0 and hidden_share(result) == max(
                float((h / w) if w > 1e-12 else 0.0)
                for h, w in zip(result.hidden_areas.ravel(), whole.ravel(), strict=True)
            )
    assert all(r["hidden_share"] > 0.01 for r in rows)
    text = "\n".join(nonconvex_section(rows))
    assert "### `paper-wall`" in text
    assert text.count("| on | paper |") == 1 and text.count("| off | project |") == 1
    # Without visibility the cells keep their hidden part; Algorithm 1 substitutes.
    off_paper = next(r for r in rows if not r["visibility"] and r["strategy"] == "paper")
    assert off_paper["substituted"] > 0


def test_paper_only_unknown_names_the_tables(tmp_path, capsys):
    assert main(["paper", "--only", "nope", "--out", str(tmp_path)]) == 2
    assert "nonconvex" in capsys.readouterr().err
