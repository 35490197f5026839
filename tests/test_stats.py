"""Paired comparisons: the median difference, its distribution-free interval, ties at rounding."""

import numpy as np
import pytest
from scipy import stats

from rigidbench.experiments.stats import median_interval, paired_difference


def test_paired_difference_of_a_known_shift(rng):
    a = rng.normal(0, 1, 2000)
    spread = rng.normal(0, 0.01, 1000)
    result = paired_difference(a + 0.5 + np.r_[spread, -spread], a)  # differences centred exactly on 0.5
    assert result.low < 0.5 < result.high and result.differs and result.trials == 2000
    assert result.median == pytest.approx(0.5, abs=0.01)
    assert not result.equivalent(0.1) and result.equivalent(0.6)


def test_no_difference_is_not_called_one(rng):
    a = rng.normal(0, 1, 500)
    result = paired_difference(a + rng.normal(0, 1e-3, 500), a)
    assert result.low < 0 < result.high and not result.differs and result.equivalent(1e-2)


def test_the_interval_covers_the_median_as_often_as_it_says():
    # 2,000 samples of 40 from a skewed distribution: the 95% interval must cover the true median at least 95% of
    # the time (it is exact for any continuous distribution), up to 3 standard errors of the coverage estimate.
    rng = np.random.default_rng(5)
    samples = rng.lognormal(0, 1, (2000, 40))
    covered = [low <= 1.0 <= high for _, low, high in map(median_interval, samples)]
    assert np.mean(covered) >= 0.95 - 3 * np.sqrt(0.95 * 0.05 / 2000)


def test_the_interval_is_the_sign_tests_order_statistics():
    values = np.arange(1.0, 21.0)  # n = 20: P(B(20, 1/2) <= 5) = 0.0207 <= 0.025 < P(B <= 6) = 0.0577
    assert stats.binom.cdf(5, 20, 0.5) <= 0.025 < stats.binom.cdf(6, 20, 0.5)
    assert median_interval(values) == (10.5, 6.0, 15.0)
    assert np.isnan(median_interval(values[:5])[1])  # five values cannot give 95%


def test_heavy_tails_do_not_move_the_verdict(rng):
    # A mean with a t interval follows a few wild draws; the median and its interval do not.
    a = rng.normal(1.0, 0.1, 200)
    b = a - 0.2 + rng.normal(0, 0.01, 200)
    wild = b.copy()
    wild[:3] = [180.0, 150.0, 170.0]
    calm, heavy = paired_difference(a, b), paired_difference(a, wild)
    assert calm.differs and heavy.differs and abs(heavy.median - calm.median) < 0.01


def test_ties_at_rounding_count_as_zero(rng):
    # Two answers that agree to rounding must not be called different because one rounds lower every time.
    a = rng.normal(1.0, 0.1, 300)
    b = a + 1e-15
    assert paired_difference(a, b).differs
    tied = paired_difference(a, b, same=np.ones(300, bool))
    assert tied.median == tied.low == tied.high == 0 and not tied.differs


def test_failed_runs_are_left_out():
    result = paired_difference(np.array([1.0, np.nan, 3.0, 4.0]), np.array([0.0, 1.0, np.nan, 2.0]))
    assert result.trials == 2 and result.median == pytest.approx(1.5) and not result.differs
