"""Paired comparisons: two estimators on the same draws, summarised by the median difference and its interval.

Errors of estimators are heavy-tailed (a few near-degenerate draws carry most of the variance), so a mean with
a t interval moves with those few draws: with the rounding of another CPU, for example. The median of the paired
differences, with its distribution-free interval from order statistics (the sign test's), moves only as far
as the draws near the middle do.
"""

from dataclasses import dataclass

import numpy as np
from scipy import stats

SAME_TO_ROUNDING_DEG = 1e-8
"""Two estimates of one problem within this angle are the same answer to double precision. Exact solvers of
one problem differ by about eps times its conditioning (the ratio of the cross-covariance's singular values,
up to 1e8 in the noise sweep's N = 4 problems with 10% noise): measured at most 3e-12 deg across the built-ins and
peers and five platform variants (scripts/rounding-spread.sh), and 8e-10 deg before the orthonormal-matrix method
was polished; the bound covers solvers that square the condition number."""


@dataclass(frozen=True)
class PairedDifference:
    """Median of (a - b) over paired trials with a distribution-free confidence interval."""

    median: float
    low: float
    high: float
    trials: int

    @property
    def differs(self) -> bool:
        """True when the interval excludes zero: one is better than the other on most of these draws."""
        return bool(self.low > 0 or self.high < 0)

    def equivalent(self, margin: float) -> bool:
        """True when the whole interval lies within +-margin: any difference is smaller than that."""
        return bool(max(abs(self.low), abs(self.high)) <= margin)


def median_interval(values: np.ndarray, confidence: float = 0.95) -> tuple[float, float, float]:
    """(median, low, high): the interval [x_(k), x_(n+1-k)] of the sorted values covers the median with at
    least `confidence` for any continuous distribution, k the largest with P(Binomial(n, 1/2) < k) <= alpha/2.
    NaN bounds when there are too few values for that confidence (n < 6 at 95%)."""
    x = np.sort(np.asarray(values, dtype=float))
    n = len(x)
    if n == 0:
        return float("nan"), float("nan"), float("nan")
    alpha = 1 - confidence
    k = int(stats.binom.ppf(alpha / 2, n, 0.5))  # smallest k with P(B <= k) >= alpha / 2
    if stats.binom.cdf(k, n, 0.5) > alpha / 2:
        k -= 1  # now P(B <= k) <= alpha / 2, so the interval uses the (k + 1)-th smallest
    median = float(np.median(x))
    if k < 0:
        return median, float("nan"), float("nan")
    return median, float(x[k]), float(x[n - 1 - k])


def paired_difference(
    a: np.ndarray, b: np.ndarray, confidence: float = 0.95, same: np.ndarray | None = None
) -> PairedDifference:
    """The paired difference of two error samples of equal length (NaN pairs, failed runs, are left out).

    `same` marks the trials where the two estimates agree to rounding: their errors differ only by rounding
    too, so those differences count as exactly zero, and which of two equal answers rounds lower decides nothing.
    """
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    difference = a - b
    if same is not None:
        difference = np.where(same, 0.0, difference)
    difference = difference[np.isfinite(a) & np.isfinite(b)]
    median, low, high = median_interval(difference, confidence)
    return PairedDifference(median, low, high, len(difference))


def holm(p_values) -> np.ndarray:
    """Holm's step-down adjustment: each p-value multiplied by the number of hypotheses not yet rejected before it
    (in ascending order), made monotone and capped at 1. Rejecting where the adjusted p is below alpha keeps the
    chance of any false rejection among all of them at most alpha, whatever their dependence."""
    p = np.asarray(p_values, dtype=float)
    order = np.argsort(p, kind="stable")
    scaled = (len(p) - np.arange(len(p))) * p[order]
    adjusted = np.empty_like(p)
    adjusted[order] = np.minimum(np.maximum.accumulate(scaled), 1.0)
    return adjusted
