"""The first-order prediction of the Table 3 aggregates.

Every estimate of the protocol is, to first order, Gaussian about the truth with the covariance of
`estimators.covariance` (docs/design.md, Sec. 15). Hence the sample standard deviation of one point set's `draws`
estimates is sigma_k sqrt(chi2(draws - 1) / (draws - 1)), sigma_k that set's predicted standard deviation, and
every aggregate's distribution follows from the sigma_k alone.
"""

import numpy as np
from scipy import special, stats

from rigidbench import estimators

from .convolution import convolve, trimmed
from .draws import distinct_vertex_sets
from .statistics import CONFIDENCE

POPULATION_SETS = 100_000
"""Random point sets whose mean first-order sd stands for all the sets the protocol can draw: its relative standard
error is the sets' coefficient of variation (at most 0.55, at N = 5) / sqrt(100,000) < 0.2%."""


def population_set_sd(
    rng: np.random.Generator, vertices: np.ndarray, n: int, T_true: np.ndarray, sigma: float
) -> np.ndarray:
    """(4,): the mean first-order sd of a set of n distinct vertices over the sets the protocol draws from."""
    return predicted_set_sd(distinct_vertex_sets(rng, vertices, n, POPULATION_SETS), T_true, sigma).mean(axis=0)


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
        term = trimmed(0, np.diff(stats.chi2.cdf((draws - ddof) * (edges / sigma) ** 2, draws - 1)))
        total = trimmed(total[0] + term[0], convolve(total[1], term[1]))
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
