"""The statistics of the Table 3 aggregates: the estimated parameters, the aggregations of a size's sets x draws
estimates, and their bootstrap intervals over the point sets, the protocol's sampling unit (docs/design.md,
Sec. 15)."""

import warnings
from collections.abc import Callable

import numpy as np

from rigidbench.estimators import dualquat

RESAMPLES = 1000
"""Bootstrap resamplings for the 95% intervals: the interval's ends move by about 1% of its width."""
CONFIDENCE = 0.95
INTERVAL_SETS = 10
"""Fewer point sets give no interval (NaN): a resampling of a handful of sets, most of them repeats of one, has a
standard error near zero, and the bootstrap-t's quantiles then run to infinity."""


def estimated_parameters(T: np.ndarray) -> np.ndarray:
    """(..., 4): the translation x, y, z and the rotation angle theta in degrees (from the quaternion), the order
    of `PARAMETERS`."""
    r = dualquat.rotation_to_quaternion(T[..., :3, :3])
    theta = 2 * np.arctan2(np.linalg.norm(r[..., :3], axis=-1), r[..., 3])
    return np.concatenate([T[..., :3, 3], np.degrees(theta)[..., None]], axis=-1)


def _set_sd(parameters: np.ndarray, ddof: int) -> np.ndarray:
    return parameters.std(axis=-2, ddof=ddof)


AGGREGATIONS: dict[str, Callable[[np.ndarray, int], np.ndarray]] = {
    # parameters (..., sets, draws, 4) -> (..., 4)
    "single-set": lambda p, ddof: _set_sd(p[..., 0, :, :], ddof),
    "mean-of-set-sd": lambda p, ddof: _set_sd(p, ddof).mean(axis=-2),
    "pooled-sd": lambda p, ddof: p.reshape(*p.shape[:-3], -1, p.shape[-1]).std(axis=-2, ddof=ddof),
    "rms-of-set-sd": lambda p, ddof: np.sqrt((_set_sd(p, ddof) ** 2).mean(axis=-2)),
    "median-of-set-sd": lambda p, ddof: np.median(_set_sd(p, ddof), axis=-2),
}
"""How the sets x draws estimates of one size become one number per parameter: the paper says only that the
standard deviations are computed from each set's draws, so each of these is a reading of it."""


def set_sd(parameters: np.ndarray, ddof: int) -> np.ndarray:
    """(..., sets, 4): each point set's sd over its finite draws (NaN marks a refused trial; a set with fewer than
    two finite draws has none): the per-set values that mean-of-set-sd averages."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a set with fewer than two valid draws: its sd is NaN
        sd = np.nanstd(parameters, axis=-2, ddof=ddof)
    return np.where(np.isfinite(parameters).sum(axis=-2) >= 2, sd, np.nan)


def mean_of_set_sd_of_valid(parameters: np.ndarray, ddof: int) -> np.ndarray:
    """mean-of-set-sd over the finite estimates only (NaN marks a refused trial): each set's sd over its valid
    draws, averaged over the sets that have one."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # no set has two valid draws: NaN
        return np.nanmean(set_sd(parameters, ddof), axis=-2)


def resampled_sets(sets: int, rng: np.random.Generator) -> np.ndarray:
    """(RESAMPLES, sets): resamplings of the point sets, the protocol's sampling unit (each set keeps its draws).
    Estimators given the same resamplings get paired intervals, like their draws."""
    return rng.integers(0, sets, (RESAMPLES, sets))


def mean_and_se(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The mean over the sets (axis -2) of per-set values, NaN sets left out, and its standard error."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a resampling without two distinct valid sets
        count = np.isfinite(values).sum(axis=-2)
        return np.nanmean(values, axis=-2), np.nanstd(values, axis=-2, ddof=1) / np.sqrt(count)


def ratio_and_se(numerator: np.ndarray, denominator: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """mean(numerator) / mean(denominator) over paired sets, with its linearised standard error."""
    ratio = np.nanmean(numerator, axis=-2) / np.nanmean(denominator, axis=-2)
    residual = numerator - ratio[..., None, :] * denominator
    return ratio, mean_and_se(residual)[1] / np.nanmean(denominator, axis=-2)


def studentized_interval(
    statistic: Callable[..., tuple[np.ndarray, np.ndarray]], samples: tuple[np.ndarray, ...], chosen: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The CONFIDENCE bootstrap-t interval of a positive statistic(*samples) -> (value, standard error), each
    sample (sets, 4) resampled by whole sets (`chosen`, from `resampled_sets`).

    Percentile intervals over 25 sets cover too rarely (their spread is the ddof-0 one, and the aggregate is
    skewed where a few sets are near-degenerate); studentizing each resampling by its own standard error
    corrects both to second order (tests/test_table3_coverage.py measures the coverage). It works on the log of
    the statistic (standard error se / value), so the interval of an sd or a ratio of sds stays positive."""
    value, se = statistic(*samples)
    if chosen.shape[1] < INTERVAL_SETS:
        return np.full_like(value, np.nan), np.full_like(value, np.nan)
    resampled, resampled_se = statistic(*(sample[chosen] for sample in samples))
    deviation = np.log(resampled) - np.log(value)
    with np.errstate(divide="ignore", invalid="ignore"):
        # No deviation counts as none (a ratio of identical columns); a resampling of one repeated set has no
        # standard error and says nothing.
        t = np.where(deviation == 0, 0.0, deviation / (resampled_se / resampled))
    t[~np.isfinite(t)] = np.nan
    alpha = 1 - CONFIDENCE
    log_se = se / value
    return (
        value * np.exp(-np.nanquantile(t, 1 - alpha / 2, axis=0) * log_se),
        value * np.exp(-np.nanquantile(t, alpha / 2, axis=0) * log_se),
    )


def expected_aggregate_interval(
    set_sds: np.ndarray, set_first_order: np.ndarray, population_first_order: np.ndarray, chosen: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(expected, low, high), (4,) each: the mean-of-set-sd aggregate's expectation over replications of the
    protocol, with its CONFIDENCE interval, from one run's per-set sds (sets, 4) and first-order sds (sets, 4).

    The ratio estimator of survey sampling: mean(s_k) / mean(sigma_k) over the drawn sets, times the mean sigma_k
    of every set the protocol can draw (`population_set_sd`). The first-order sd is known for every possible set,
    so the variation between sets it explains (most of it: at N = 5 the set sds' skewness over the possible sets is
    6-8, from a few nearly collinear sets that 25 draws rarely hold) leaves the interval; only the ratio's spread
    remains, bootstrapped over whole sets (bootstrap-t). tests/test_table3_coverage.py measures the coverage."""
    low, high = studentized_interval(ratio_and_se, (set_sds, set_first_order), chosen)
    ratio = np.nanmean(set_sds, axis=-2) / np.nanmean(set_first_order, axis=-2)
    return ratio * population_first_order, low * population_first_order, high * population_first_order
