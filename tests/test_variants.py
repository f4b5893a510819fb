"""The rank correlation of the lambda variants equals scipy's Spearman coefficient."""

from __future__ import annotations

import warnings

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import rankdata, spearmanr

from buvc.experiments.variants import mean_ranks, rank_correlation

values = st.lists(st.integers(0, 4) | st.floats(0, 1), min_size=2, max_size=12)


@settings(max_examples=200, deadline=None)
@given(data=st.data(), x=values)
def test_rank_correlation_is_scipys_spearman_bit_for_bit(data, x):
    y = data.draw(st.lists(st.integers(0, 4) | st.floats(0, 1), min_size=len(x), max_size=len(x)))
    assert np.array_equal(mean_ranks(x), rankdata(x))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # scipy warns on constant input
        want = spearmanr(np.asarray(x, float), np.asarray(y, float))[0]
    got = rank_correlation(x, y)
    assert got == want or (np.isnan(got) and np.isnan(want))
