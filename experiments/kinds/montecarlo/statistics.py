"""The statistics of the Table 3 protocol: aggregations, their intervals, the first-order prediction and the limits.

Every estimate of the protocol is, to first order, Gaussian about the truth with the covariance of
`estimators.covariance` (docs/design.md, Sec. 15). Hence the sample standard deviation of one point set's `draws`
estimates is sigma_k sqrt(chi2(draws - 1) / (draws - 1)), sigma_k that set's predicted standard deviation, and
every aggregate's distribution follows from the sigma_k alone.
"""

import functools
import warnings
from collections.abc import Callable
from itertools import combinations, permutations

import numba
import numpy as np
from scipy import special, stats

from rigidbench import estimators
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
    return (value * np.exp(-np.nanquantile(t, 1 - alpha / 2, axis=0) * log_se),
            value * np.exp(-np.nanquantile(t, alpha / 2, axis=0) * log_se))  # fmt: skip


POPULATION_SETS = 100_000
"""Random point sets whose mean first-order sd stands for all the sets the protocol can draw: its relative standard
error is the sets' coefficient of variation (at most 0.55, at N = 5) / sqrt(100,000) < 0.2%."""


def population_set_sd(rng: np.random.Generator, vertices: np.ndarray, n: int, T_true: np.ndarray,
                      sigma: float) -> np.ndarray:  # fmt: skip
    """(4,): the mean first-order sd of a set of n distinct vertices over the sets the protocol draws from."""
    chosen = np.argsort(rng.random((POPULATION_SETS, len(vertices))), axis=1)[:, :n]
    return predicted_set_sd(vertices[chosen], T_true, sigma).mean(axis=0)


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


def predicted_set_sd(model_points: np.ndarray, T_true: np.ndarray, sigma: float) -> np.ndarray:
    """(..., 4): each point set's first-order standard deviations of x, y, z and theta (degrees)."""
    sd = estimators.pose_standard_deviations(estimators.covariance(model_points, T_true, point_sigma=sigma), T_true)
    return np.concatenate([sd[..., :3], np.degrees(sd[..., 3:])], axis=-1)


def c4(draws: int) -> float:
    """E[s] / sigma for the sample standard deviation (ddof 1) of `draws` Gaussian values."""
    return float(np.sqrt(2 / (draws - 1)) * np.exp(special.gammaln(draws / 2) - special.gammaln((draws - 1) / 2)))


def expected_sample_sd(sd, draws: int, ddof: int):
    """E[s] of the sample sd (this ddof) of `draws` Gaussian values of standard deviation `sd`."""
    return c4(draws) * (np.sqrt((draws - 1) / draws) if ddof == 0 else 1.0) * sd


def expected_mean_of_set_sd(set_sd: np.ndarray, draws: int, ddof: int) -> np.ndarray:
    """The expected mean-of-set-sd aggregate, given each set's predicted sd: (..., sets, 4) -> (..., 4)."""
    return expected_sample_sd(set_sd.mean(axis=-2), draws, ddof)


def translation_limit(sigma: float, n_points: int) -> float:
    """The lowest first-order sd of each translation coordinate for any geometry and origin: cov(t) >= sigma^2
    / N I, the Schur complement of the information (Sec. 15), with equality when the origin is the centroid."""
    return sigma / np.sqrt(n_points)


def rotation_limit_deg(sigma: float, n_points: int, extents, axis) -> float:
    """The lowest first-order sd of theta (degrees) for N points anywhere in a box of these extents, with its
    sides in any order along the model's axes (and any origin: theta does not depend on it).

    var(theta) = sigma^2 u^T M^-1 u >= sigma^2 / (u^T M u), M the centred inertia and u the rotation axis, and
    u^T M u = N var(projection of the points onto the plane normal to u) <= N rho^2, rho the radius of the
    smallest circle holding the box's projected corners (no distribution on a disc has a larger variance)."""
    u = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    plane = np.linalg.svd(np.eye(3) - np.outer(u, u))[0][:, :2]  # an orthonormal basis of the plane normal to u
    corners = np.array(np.meshgrid([0, 1], [0, 1], [0, 1])).reshape(3, -1).T
    rho = max(_enclosing_radius(corners * np.array(order, dtype=float) @ plane) for order in permutations(extents))
    return float(np.degrees(sigma / (np.sqrt(n_points) * rho)))


def _enclosing_radius(points: np.ndarray) -> float:
    """The radius of the smallest circle holding a few 2-D points: the smallest circle on two or three of them
    that holds them all."""
    candidates = []
    for a, b in combinations(points, 2):
        candidates.append(((a + b) / 2, np.linalg.norm(a - b) / 2))
    for a, b, c in combinations(points, 3):
        d = 2 * (a[0] * (b[1] - c[1]) + b[0] * (c[1] - a[1]) + c[0] * (a[1] - b[1]))
        if abs(d) < 1e-12 * np.abs(points).max() ** 2:
            continue  # collinear: a two-point circle covers it
        sq = [p @ p for p in (a, b, c)]
        centre = np.array([
            sq[0] * (b[1] - c[1]) + sq[1] * (c[1] - a[1]) + sq[2] * (a[1] - b[1]),
            sq[0] * (c[0] - b[0]) + sq[1] * (a[0] - c[0]) + sq[2] * (b[0] - a[0]),
        ]) / d  # fmt: skip
        candidates.append((centre, np.linalg.norm(a - centre)))
    slack = 1 + 1e-12
    return min(r for centre, r in candidates if (np.linalg.norm(points - centre, axis=1) <= r * slack).all())


def probability_mean_sd_at_most(value: float, sd: float, sets: int, draws: int, ddof: int = 1) -> float:
    """P(the mean over `sets` of the sample sd of `draws` Gaussian values of standard deviation `sd` <= value)."""
    sums, cumulative = _mean_sd_distribution(sets, draws, ddof)
    below = np.searchsorted(sums, sets * value / sd, side="right")
    return float(cumulative[below - 1]) if below else 0.0


GRID_STEP = 5e-3
"""In units of sd. Each set's sd is placed at the midpoint of its grid cell, so the sum of `sets` roundings has a
standard deviation of GRID_STEP sqrt(sets / 12): under 1% of the spread of the sum."""
NEGLIGIBLE = 1e-40
"""Bins of a distribution below this fraction of its largest are dropped after each convolution (probabilities
below about 1e-42 read as 0): the support then grows like sqrt(sets), not like sets."""


@functools.cache
def _mean_sd_distribution(sets: int, draws: int, ddof: int) -> tuple[np.ndarray, np.ndarray]:
    """The support and CDF of the sum of `sets` independent sample sds (unit sd): each is sqrt(chi2(draws - 1) /
    (draws - ddof)), discretised and convolved (by squaring, so 25 sets cost five convolutions). A distribution
    is (offset, masses): bin k holds the sums whose grid indices add up to offset + k."""
    edges = np.arange(0.0, 4.0 + GRID_STEP, GRID_STEP)  # P(s > 4) < 1e-30 for draws >= 5
    single = _trimmed(0, np.diff(stats.chi2.cdf((draws - ddof) * edges**2, draws - 1)))
    total, power, remaining = (0, np.array([1.0])), single, sets
    while remaining:
        if remaining & 1:
            total = _trimmed(total[0] + power[0], _convolve(total[1], power[1]))
        power, remaining = _trimmed(2 * power[0], _convolve(power[1], power[1])), remaining >> 1
    offset, mass = total
    sums = GRID_STEP * (offset + np.arange(len(mass)) + sets / 2)
    return sums, np.minimum(np.cumsum(mass), 1.0)


def _trimmed(offset: int, mass: np.ndarray) -> tuple[int, np.ndarray]:
    kept = np.flatnonzero(mass >= NEGLIGIBLE * mass.max())
    return offset + int(kept[0]), mass[kept[0] : kept[-1] + 1].copy()


@numba.njit(cache=True)
def _convolve(a: np.ndarray, b: np.ndarray) -> np.ndarray:  # pragma: no cover (compiled)
    """The full discrete convolution, each output summed in one fixed order. np.convolve hands long sums to BLAS,
    which splits them over as many threads as it is allowed, so its last bits depend on the process (a Dask
    worker runs BLAS on one thread); this loop gives the same bits everywhere."""
    out = np.zeros(len(a) + len(b) - 1)
    for i in range(len(a)):
        weight = a[i]
        for j in range(len(b)):
            out[i + j] += weight * b[j]
    return out


CONDITIONAL_BINS = 200
"""Grid cells per standard deviation of the conditional sum below: each set's term is placed at its cells'
midpoints, so the sum's rounding has a standard deviation of sqrt(sets / 12) / 200, under 1% of its spread."""


def conditional_mean_sd_distribution(set_sd: np.ndarray, draws: int, ddof: int) -> tuple[np.ndarray, np.ndarray]:
    """(points, CDF at each) of the stated aggregate given the drawn point sets, to first order: mean_k sigma_k
    s_k, with sigma_k (sets,) each set's predicted sd and s_k the sample sd (this ddof) of `draws` standard
    normals, sqrt(chi2(draws - 1) / (draws - ddof)), independent over the sets. Each term is discretised on one
    grid and the terms convolved; the points are the upper edges of the sum's grid cells, so the CDF read
    between them by linear interpolation moves continuously with the value and the sigma_k."""
    sets = len(set_sd)
    unit_sd = np.sqrt((draws - 1) / (draws - ddof) - expected_sample_sd(1.0, draws, ddof) ** 2)
    step = unit_sd * np.sqrt((set_sd**2).sum()) / CONDITIONAL_BINS
    top = np.sqrt(stats.chi2.isf(1e-30, draws - 1) / (draws - ddof))  # P(s_k > top) = 1e-30
    total = (0, np.array([1.0]))
    for sigma in set_sd:
        edges = np.arange(0.0, sigma * top + step, step)
        term = _trimmed(0, np.diff(stats.chi2.cdf((draws - ddof) * (edges / sigma) ** 2, draws - 1)))
        total = _trimmed(total[0] + term[0], _convolve(total[1], term[1]))
    offset, mass = total
    upper_edges = step * (offset + np.arange(len(mass)) + (sets + 1) / 2) / sets
    return upper_edges, np.minimum(np.cumsum(mass), 1.0)


def conditional_p_and_range(
    values: np.ndarray, set_sd: np.ndarray, draws: int, ddof: int
) -> tuple[np.ndarray, float, float]:
    """(two-sided p of each stated aggregate in `values`, low, high): where each falls in the aggregate's
    first-order distribution given the drawn point sets, and that distribution's central CONFIDENCE range."""
    points, cumulative = conditional_mean_sd_distribution(np.asarray(set_sd, dtype=float), draws, ddof)
    below = np.interp(values, points, cumulative, left=0.0, right=1.0)
    alpha = 1 - CONFIDENCE
    low, high = (float(np.interp(q, cumulative, points)) for q in (alpha / 2, 1 - alpha / 2))
    return np.minimum(1.0, 2 * np.minimum(below, 1 - below)), low, high
