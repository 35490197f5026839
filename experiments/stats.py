"""Paired comparisons: two estimators on the same draws, summarised by the mean difference and its interval."""

from dataclasses import dataclass

import numpy as np
from scipy import stats


@dataclass(frozen=True)
class PairedDifference:
    """Mean of (a - b) over paired trials with a t confidence interval."""

    mean: float
    low: float
    high: float
    trials: int

    @property
    def differs(self) -> bool:
        """True when the interval excludes zero: the two differ on these draws."""
        return bool(self.low > 0 or self.high < 0)

    def equivalent(self, margin: float) -> bool:
        """True when the whole interval lies within +-margin: any difference is smaller than that."""
        return bool(max(abs(self.low), abs(self.high)) <= margin)


def paired_difference(a: np.ndarray, b: np.ndarray, confidence: float = 0.95) -> PairedDifference:
    """The paired difference of two error samples of equal length (NaN pairs, failed runs, are left out)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    keep = np.isfinite(a) & np.isfinite(b)
    difference = a[keep] - b[keep]
    n = len(difference)
    if n < 2:
        return PairedDifference(float("nan"), float("nan"), float("nan"), n)
    mean = float(difference.mean())
    half_width = float(stats.t.ppf((1 + confidence) / 2, n - 1) * difference.std(ddof=1) / np.sqrt(n))
    return PairedDifference(mean, mean - half_width, mean + half_width, n)
