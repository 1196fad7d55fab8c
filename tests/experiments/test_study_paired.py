"""The study's paired statistics: the exact McNemar test against the binomial, the cluster
bootstrap's intervals (property tests)."""

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from sct_drake.experiments.study.paired import cluster_bootstrap, discordant, mcnemar_exact, median_ci, paired_difference


def test_mcnemar_exact_matches_known_values():
    assert mcnemar_exact(0, 0) == 1.0
    assert mcnemar_exact(0, 5) == pytest.approx(2 / 32)  # 2 * 0.5^5
    assert mcnemar_exact(1, 9) == pytest.approx(2 * (1 + 10) / 1024)
    assert mcnemar_exact(5, 5) == 1.0


@given(b=st.integers(0, 60), c=st.integers(0, 60))
def test_mcnemar_is_symmetric_a_probability_and_falls_as_the_pairs_grow_apart(b, c):
    p = mcnemar_exact(b, c)
    assert p == mcnemar_exact(c, b) and 0.0 < p <= 1.0
    if b < c:
        assert mcnemar_exact(b, c + 1) <= p + 1e-12


@settings(max_examples=30, deadline=None)
@given(pairs=st.lists(st.lists(st.tuples(st.booleans(), st.booleans()), min_size=1, max_size=3), min_size=1, max_size=20))
def test_the_paired_difference_lies_in_its_bootstrap_interval_within_minus_one_and_one(pairs):
    result = paired_difference(pairs, seed=1)
    flat = [p for c in pairs for p in c]
    b, c = discordant(flat)
    assert result["diff"] == pytest.approx((b - c) / len(flat))
    low, high = result["diff_ci"]
    assert -1.0 <= low <= high <= 1.0
    assert low - 1e-9 <= result["diff"] <= high + 1e-9 or len(pairs) < 3
    assert result["clusters"] == len(pairs) and result["mcnemar_p"] == mcnemar_exact(b, c)


def test_identical_conditions_give_a_zero_width_interval_and_p_one():
    result = paired_difference([[(True, True)], [(False, False)]] * 10)
    assert result["diff"] == 0.0 and result["diff_ci"] == [0.0, 0.0] and result["mcnemar_p"] == 1.0


def test_the_bootstrap_resamples_clusters_not_trials():
    # 10 clusters of 10 identical outcomes: the cluster bootstrap's interval is that of 10
    # observations, wider than one over 100 independent trials would be.
    clusters = [[1.0] * 10 if k < 5 else [0.0] * 10 for k in range(10)]
    low, high = cluster_bootstrap(clusters, lambda xs: float(np.mean(xs)), seed=0)
    rng = np.random.default_rng(0)
    flat = np.array([v for c in clusters for v in c])
    naive = np.percentile([rng.choice(flat, len(flat)).mean() for _ in range(2000)], [2.5, 97.5])
    assert high - low > 1.5 * (naive[1] - naive[0])
    assert cluster_bootstrap([], np.mean) is None


@settings(max_examples=30, deadline=None)
@given(values=st.lists(st.lists(st.floats(0, 100), min_size=1, max_size=4), min_size=1, max_size=15))
def test_the_median_interval_holds_values_of_the_data(values):
    m, ci = median_ci(values, seed=2)
    flat = [v for c in values for v in c]
    assert m == pytest.approx(float(np.median(flat)))
    assert min(flat) - 1e-9 <= ci[0] <= ci[1] <= max(flat) + 1e-9
    assert median_ci([[math.nan]]) == (None, None)
