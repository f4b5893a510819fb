"""The paper's Table 2 iteration counts with the built-in settings, and the claim
"more uncertainty, larger cell" on the distinct-lambda variants."""

from __future__ import annotations

import numpy as np
import pytest

import buvc
from buvc.experiments.report import PAPER_SCENARIOS, PAPER_TABLE2
from buvc.experiments.variants import DISTINCT_LAMBDAS, LAMBDA_VARIANTS, load, rank_correlation
from buvc.sim import run
from buvc.world.density import ConstantDensity

FACTOR = 1.5


@pytest.fixture(scope="module", params=PAPER_SCENARIOS)
def paper_run(request):
    return request.param, run(buvc.load(request.param))


def test_iterations_within_a_factor_of_table_2(paper_run):
    name, result = paper_run
    paper = PAPER_TABLE2[name][0]
    assert result.converged, name
    assert paper / FACTOR <= result.iterations <= paper * FACTOR, (name, result.iterations, paper)
    # Safe all the way.
    assert result.pair_gaps.min() >= 0 and result.clearances.min() >= 0


# paper-6-lambda (555 iterations, the costliest) is left to the report: its
# rank correlation of mass with lambda is 0.83 there.
@pytest.fixture(scope="module", params=[v for v in LAMBDA_VARIANTS if v != "paper-6-lambda"])
def lambda_run(request):
    return request.param, run(load(request.param))


def test_variants_give_distinct_lambdas():
    for name in LAMBDA_VARIANTS:
        sc = load(name)
        base = buvc.load(name.removesuffix("-lambda"))
        assert sc.robots.uncertainties.tolist() == list(DISTINCT_LAMBDAS)
        np.testing.assert_array_equal(sc.robots.positions, base.robots.positions)
        assert type(sc.density) is type(base.density) and sc.cells == base.cells


def test_more_uncertainty_larger_share(lambda_run):
    """Constant density: areas follow lambda; Gaussian: masses do (areas need not)."""
    name, result = lambda_run
    assert result.converged, name
    lam = result.scenario.robots.uncertainties
    area, mass = result.areas[-1], result.masses[-1]
    if isinstance(result.scenario.density, ConstantDensity):
        assert rank_correlation(lam, area) >= 0.85, (name, area)
    else:
        assert rank_correlation(lam, mass) >= 0.75, (name, mass)
    # The more uncertain third of the team holds more than the more certain third.
    share = area if isinstance(result.scenario.density, ConstantDensity) else mass
    order = np.argsort(lam)
    assert share[order[-3:]].sum() > 1.5 * share[order[:3]].sum(), (name, share[order])


def test_paper_stop_rule_waits_for_every_robot():
    from buvc.config.scenario import StopSettings
    from buvc.core.stop_rule import Sample, StopState, update_stop

    # Mean 0.0034 < 5e-3, but one robot 0.01 from its centroid.
    errors = np.array([0.0, 0.0, 0.01])
    for rule, converged in (("target", True), ("paper", False)):
        s, settings = StopState(), StopSettings(tolerance=5e-3, rule=rule)
        for k in range(3):
            s = update_stop(s, settings, Sample(k, 1.0, errors, errors, 0.1))
        assert s.converged is converged, rule


def test_paper_stop_rule_in_a_run():
    sc = buvc.load("paper-2", ["stop.rule=paper", "grid.resolution=0.02"])
    result = run(sc)
    assert result.converged
    tol = sc.stop.tolerance
    assert np.all(result.errors[-3:] < tol)  # every robot, the last three iterations
    assert not np.all(result.errors[-4] < tol) or result.iterations < 3
    with pytest.raises(buvc.ScenarioError, match="stop.rule"):
        buvc.load("paper-2", ["stop.rule=fastest"])
