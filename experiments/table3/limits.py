"""The limits of the Table 3 protocol: the lowest first-order sd any geometry and origin in the stand-in's box allow,
and the probability that an aggregate falls to a published value even there (docs/design.md, Sec. 15)."""

import functools
from itertools import combinations, permutations

import numpy as np
from scipy import stats

from .. import scenes
from ..shared_settings import Protocol
from ..stats import holm
from .convolution import convolve, trimmed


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
        centre = (
            np.array(
                [
                    sq[0] * (b[1] - c[1]) + sq[1] * (c[1] - a[1]) + sq[2] * (a[1] - b[1]),
                    sq[0] * (c[0] - b[0]) + sq[1] * (a[0] - c[0]) + sq[2] * (b[0] - a[0]),
                ]
            )
            / d
        )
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


@functools.cache
def _mean_sd_distribution(sets: int, draws: int, ddof: int) -> tuple[np.ndarray, np.ndarray]:
    """The support and CDF of the sum of `sets` independent sample sds (unit sd): each is sqrt(chi2(draws - 1) /
    (draws - ddof)), discretised and convolved (by squaring, so 25 sets cost five convolutions). A distribution
    is (offset, masses): bin k holds the sums whose grid indices add up to offset + k."""
    edges = np.arange(0.0, 4.0 + GRID_STEP, GRID_STEP)  # P(s > 4) < 1e-30 for draws >= 5
    single = trimmed(0, np.diff(stats.chi2.cdf((draws - ddof) * edges**2, draws - 1)))
    total, power, remaining = (0, np.array([1.0])), single, sets
    while remaining:
        if remaining & 1:
            total = trimmed(total[0] + power[0], convolve(total[1], power[1]))
        power, remaining = trimmed(2 * power[0], convolve(power[1], power[1])), remaining >> 1
    offset, mass = total
    sums = GRID_STEP * (offset + np.arange(len(mass)) + sets / 2)
    return sums, np.minimum(np.cumsum(mass), 1.0)


def protocol_limits(settings: Protocol, n: int) -> dict[str, float]:
    """Per parameter (`PARAMETERS`' order): the limit at N = n for the settings' noise and motion, in the box of
    the settings' model."""
    sigma = settings.noise.sigma
    extents = np.ptp(scenes.model_of(settings.scene).vertices, axis=0)
    theta = rotation_limit_deg(sigma, n, extents, settings.motion.axis)
    return {p: translation_limit(sigma, n) for p in "xyz"} | {"theta_deg": theta}


def with_holm(rows: list[dict]) -> list[dict]:
    """The rows, each with its `probability_at_most` Holm-adjusted over all of them as one family."""
    for row, adjusted in zip(rows, holm([r["probability_at_most"] for r in rows]), strict=True):
        row["probability_holm"] = float(adjusted)
    return rows
