"""Wilson score intervals of the sweep's metrics (experiments.statistics, table1.metrics)."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from sct_drake.experiments.statistics import wilson_interval
from sct_drake.experiments.table1.metrics import compute_metrics, metric_intervals


@st.composite
def counts(draw):
    n = draw(st.integers(min_value=1, max_value=5000))
    return draw(st.integers(min_value=0, max_value=n)), n


@given(counts())
def test_the_interval_lies_in_0_1_and_holds_the_proportion(kn):
    k, n = kn
    low, high = wilson_interval(k, n)
    assert 0.0 <= low <= k / n <= high <= 1.0


@given(counts())
def test_the_interval_is_symmetric_under_swapping_successes_and_failures(kn):
    k, n = kn
    low, high = wilson_interval(k, n)
    low2, high2 = wilson_interval(n - k, n)
    assert low == pytest.approx(1.0 - high2, abs=1e-12) and high == pytest.approx(1.0 - low2, abs=1e-12)


@given(st.integers(min_value=1, max_value=400), st.integers(min_value=2, max_value=8))
def test_more_trials_at_the_same_proportion_narrow_the_interval(k, factor):
    n = 2 * k
    low, high = wilson_interval(k, n)
    low2, high2 = wilson_interval(factor * k, factor * n)
    assert high2 - low2 < high - low


def test_a_known_value_and_the_empty_case():
    # 157 of 164 (Table I seed 0 precision's counts): the textbook formula.
    k, n, z = 157, 164, 1.959963984540054
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    assert wilson_interval(k, n) == pytest.approx((centre - half, centre + half))
    assert wilson_interval(0, 0) is None
    with pytest.raises(ValueError):
        wilson_interval(5, 4)


def test_metric_intervals_use_the_counts_of_each_metric():
    rows = [{"predicted_fail": p, "failed": f} for p, f in [(True, True)] * 8 + [(True, False)] * 2 + [(False, False)] * 9 + [(False, True)]]
    metrics = compute_metrics(rows)
    intervals = metric_intervals(metrics)
    assert intervals["accuracy"] == pytest.approx(wilson_interval(17, 20), abs=1e-4)
    assert intervals["recall"] == pytest.approx(wilson_interval(8, 9), abs=1e-4)
    assert intervals["precision"] == pytest.approx(wilson_interval(8, 10), abs=1e-4)
    assert metric_intervals(compute_metrics([]))["recall"] is None
