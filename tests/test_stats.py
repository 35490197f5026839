"""Paired statistics."""

import numpy as np
import pytest

from experiments.stats import paired_difference


def test_paired_difference_of_a_known_shift(rng):
    a = rng.normal(0, 1, 2000)
    spread = rng.normal(0, 0.01, 1000)
    result = paired_difference(a + 0.5 + np.r_[spread, -spread], a)  # differences average exactly 0.5
    assert result.low < 0.5 < result.high and result.differs and result.trials == 2000
    assert result.mean == pytest.approx(0.5, abs=0.01)
    assert not result.equivalent(0.1) and result.equivalent(0.6)


def test_no_difference_is_not_significant(rng):
    a = rng.normal(0, 1, 50)
    result = paired_difference(a, a + rng.normal(0, 1e-9, 50))
    assert result.low < 0 < result.high and not result.differs and result.equivalent(1e-8)


def test_failed_runs_are_left_out():
    result = paired_difference(np.array([1.0, np.nan, 3.0, 4.0]), np.array([0.0, 1.0, np.nan, 2.0]))
    assert result.trials == 2 and result.mean == pytest.approx(1.5)
    assert np.isnan(paired_difference(np.array([1.0]), np.array([0.0])).mean)
