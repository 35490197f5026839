"""How measured medians are judged against their first-order prediction: per row, whether the prediction lies in
the measured median's interval; per group of rows, whether more rows miss than chance allows (docs/design.md,
Sec. 15)."""

import pandas as pd
from scipy import stats

CHANCE = 0.99
"""A noise level (a direction weight, in the mixed study) departs from first order when more of its cells have the
prediction outside the measured median's interval than chance allows: each interval misses an exact prediction
with probability at most 1 - confidence, independently across the cells of one level, so the count is at most
binomial; the bound is its quantile at CHANCE shared by every level and both metrics (Bonferroni), so that an exact
prediction is called departing somewhere with probability at most 1 - CHANCE."""


METRICS = ("rotation", "translation")


def within(errors: pd.DataFrame, statistic: str) -> pd.Series:
    """Per row: the first-order median inside the measured median's interval (`rotation` or `translation`)."""
    unit = "_deg" if statistic == "rotation" else ""
    predicted = errors[f"predicted_median_{statistic}{unit}"]
    low, high = errors[f"median_{statistic}_low{unit}"], errors[f"median_{statistic}_high{unit}"]
    return (low <= predicted) & (predicted <= high)


def inside_counts(rows: pd.DataFrame) -> dict[str, int]:
    """Per metric of METRICS: how many rows have the first-order median inside the measured median's interval."""
    return {s: int(within(rows, s).sum()) for s in METRICS}


def departing(rows: pd.DataFrame, by: str, confidence: float) -> dict[float, tuple[int, int]] | None:
    """Values of `by` (noise level, direction weight) where more cells have the prediction outside the measured
    median's interval (rotation or translation) than chance allows: value -> (cells outside, cells); None when no
    value has cells enough for chance to allow fewer than all of them outside."""
    out, decidable = {}, False
    groups = rows.groupby(by)
    quantile = 1 - (1 - CHANCE) / (2 * groups.ngroups)
    for value, group in groups:
        allowed = stats.binom.ppf(quantile, len(group), 1 - confidence)
        outside = max(int((~within(group, s)).sum()) for s in METRICS)
        decidable |= bool(allowed < len(group))
        if outside > allowed:
            out[float(value)] = (outside, len(group))
    return out if decidable else None
