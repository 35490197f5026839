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

import estimators
from estimators import dualquat

RESAMPLES = 1000
"""Bootstrap resamplings for the 95% intervals: the percentile interval's ends move by about 1% of its width."""
CONFIDENCE = 0.95
CHUNK_ELEMENTS = 4_000_000
"""Resampled estimates held at once (32 MB): protocols of any number of point sets bootstrap in bounded memory."""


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


def mean_of_set_sd_of_valid(parameters: np.ndarray, ddof: int) -> np.ndarray:
    """mean-of-set-sd over the finite estimates only (NaN marks a refused trial): each set's sd over its valid
    draws (NaN below two), averaged over the sets that have one."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a set with fewer than two valid draws: its sd is NaN
        return np.nanmean(np.nanstd(parameters, axis=-2, ddof=ddof), axis=-2)


def bootstrap_aggregates(
    parameters: np.ndarray,
    ddof: int,
    rng: np.random.Generator,
    aggregate: Callable[[np.ndarray, int], np.ndarray] = AGGREGATIONS["mean-of-set-sd"],
) -> np.ndarray:
    """(RESAMPLES, 4): the aggregate of resamplings of the point sets and, within each, of the draws. A resampled
    set repeats draws, which shrinks its variance by (draws - 1) / draws on average, so the resampled deviations
    from each set's mean are scaled back by sqrt(draws / (draws - 1)). Generators seeded alike give the same
    resamplings, so estimators on the same draws get paired aggregates."""
    sets, draws = parameters.shape[:2]
    chosen_sets = rng.integers(0, sets, (RESAMPLES, sets))
    chunk = max(1, CHUNK_ELEMENTS // (sets * draws * parameters.shape[-1]))
    # The draws' indices come in chunks of resamplings; the generator yields the same values as in one call.
    return np.concatenate([
        _resampled_aggregate(parameters, chosen_sets[start:start + chunk],
                             rng.integers(0, draws, (len(chosen_sets[start:start + chunk]), sets, draws)), ddof,
                             aggregate)
        for start in range(0, RESAMPLES, chunk)
    ])  # fmt: skip


def _resampled_aggregate(parameters, chosen_sets, chosen_draws, ddof: int, aggregate) -> np.ndarray:
    draws = parameters.shape[1]
    resampled = parameters[chosen_sets[..., None], chosen_draws]  # (resamples, sets, draws, 4)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # refused trials (NaN) reach only a NaN-aware aggregate
        mean = (
            np.nanmean(resampled, axis=-2, keepdims=True)
            if np.isnan(resampled).any()
            else resampled.mean(axis=-2, keepdims=True)
        )
    return aggregate(mean + (resampled - mean) * np.sqrt(draws / (draws - 1)), ddof)


def percentile_interval(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) over the first axis: the central CONFIDENCE interval of resampled values."""
    alpha = 1 - CONFIDENCE
    return np.quantile(values, alpha / 2, axis=0), np.quantile(values, 1 - alpha / 2, axis=0)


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
