"""The cell kinds as a registry: each kind's rules decide its cells' parameters."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from buvc.cli import main
from buvc.config.cell_kinds import CELL_KINDS, KINDS, cell_kind
from buvc.config.scenario import CellSettings
from buvc.errors import ScenarioError
from buvc.world.localization import LocalizationSettings, robust_margins
from buvc.world.robots import Robots

DOCS = Path(__file__).resolve().parents[1] / "docs" / "scenarios.md"
LOCALIZATION = st.sampled_from(
    [
        LocalizationSettings(),
        LocalizationSettings(model="uniform", bound=0.05),
        LocalizationSettings(model="gaussian", sigma=0.02, delta=0.05),
        LocalizationSettings(model="drift", bound=0.01, drift=0.004, period=4),
    ]
)


@settings(max_examples=40, deadline=None)
@given(
    st.sampled_from(CELL_KINDS),
    LOCALIZATION,
    st.lists(st.tuples(st.floats(0, 0.5), st.floats(0, 1)), min_size=1, max_size=6),
)
def test_each_kind_puts_in_what_its_rules_say(name, loc, robots):
    """The cells' radii, uncertainties and safety radii, computed here from the kind's
    three rules and the localisation margins alone, are the settings' own."""
    radii = np.array([r for r, _ in robots])
    lams = np.array([lam for _, lam in robots])
    team = Robots(np.arange(2 * len(robots), dtype=float).reshape(-1, 2), radii, lams)
    cells = CellSettings(kind=name, communication_range=3.0, localization=loc)
    rules = KINDS[name]
    pair, wall = robust_margins(loc, lams) if rules.margins else (0.0, 0.0)
    want_r = (radii if rules.radii else np.zeros_like(radii)) + pair
    np.testing.assert_array_equal(cells.effective_radii(team), want_r)
    np.testing.assert_array_equal(
        cells.effective_uncertainties(team), lams if rules.uncertainties else np.zeros_like(lams)
    )
    np.testing.assert_array_equal(cells.safety_radii(team), radii + wall)
    # the safe default cell range r_c / 2 - r_i uses the grown radii when margins apply
    grown = want_r if rules.margins else radii
    np.testing.assert_array_equal(cells.ranges(team), np.maximum(1.5 - grown, 0.0))


def test_the_registry_is_the_papers_four_kinds():
    """voronoi < buffered < buvc < robust, each adding one rule; only voronoi is plain."""
    assert CELL_KINDS == ("voronoi", "buffered", "buvc", "robust")
    rules = [(k.radii, k.uncertainties, k.margins) for k in KINDS.values()]
    assert rules == [
        (False, False, False),
        (True, False, False),
        (True, True, False),
        (True, True, True),
    ]
    assert [k.name for k in KINDS.values() if k.plain] == ["voronoi"]
    with pytest.raises(TypeError):
        KINDS["mine"] = cell_kind("buvc")  # type: ignore[index]


def test_docs_list_every_kind():
    """docs/scenarios.md's ``cells.kind`` line names exactly the registry's kinds."""
    text = DOCS.read_text(encoding="utf-8")
    start = text.index("  kind: buvc")
    block = text[start : text.index("communication_range", start)]
    named = [k for k in re.findall(r"\b([a-z]+)\b", block) if k in KINDS]
    assert sorted(set(named)) == sorted(CELL_KINDS)


def test_an_unknown_kind_is_refused():
    with pytest.raises(ScenarioError, match=r"cells.kind: unknown cell kind 'bvc'; choose one"):
        CellSettings(kind="bvc")


def test_cli_refuses_an_unknown_kind_in_one_line(capsys):
    assert main(["cells", "paper-1", "--set", "cells.kind=bvc"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "cells.kind" in err[0] and "buvc" in err[0], err
