"""Whether a problem is clearly well determined, in compiled code: the test of `estimators.conditioning`.

The compiled path solves only problems that the test of `conditioning` accepts with a margin of `MARGIN` (rounding
at most MAX_IMPRECISION / MARGIN of the gap s2 + d s3), and leaves every other problem to the numpy path, which
refuses it, warns, or solves it. So the compiled path never decides a case near a threshold differently from the
reference: where its singular values and LAPACK's could fall on different sides, it does not decide at all.
"""

import math

import numpy as np
from numba import njit

from .. import conditioning
from ..conditioning import EPS, MAX_IMPRECISION, SOLVE_ROUNDING
from . import small, sums

MARGIN = 4.0

summation_depth = njit(inline="always")(conditioning.summation_depth)  # the same code, compiled


@njit(inline="always")
def _sum_of_squared_minors(h, inverse) -> float:
    """sum of the squared 2x2 minors of h * inverse."""
    total = 0.0
    for i, j in ((0, 1), (0, 2), (1, 2)):
        for k, m in ((0, 1), (0, 2), (1, 2)):
            total += ((h[i, k] * inverse) * (h[j, m] * inverse) - (h[i, m] * inverse) * (h[j, k] * inverse)) ** 2
    return total


@njit
def rounding_and_gap(H, features, magnitude) -> tuple[float, float]:
    """(rounding of H, the gap s2 + d s3 or a lower bound on it) as `conditioning.assess_matrix` computes them.

    The gap comes from the minors bound where that already certifies the margin, else from the singular values.
    Both are computed on H scaled to entries of order 1, so no product of entries underflows or overflows.
    """
    rounding = (summation_depth(features) + SOLVE_ROUNDING) * EPS * magnitude
    scale = small.max_abs(H)
    if scale == 0:
        return rounding, 0.0
    inverse = 1 / scale
    det = small.det3(H) * inverse**3
    frobenius2 = 0.0
    for i in range(3):
        for j in range(3):
            frobenius2 += (H[i, j] * inverse) ** 2
    e2 = max(_sum_of_squared_minors(H, inverse) - 16 * EPS * frobenius2**2, 0.0)
    bound = scale * math.sqrt(e2 / 3) / math.sqrt(frobenius2)
    if det > 0 and MARGIN * rounding <= MAX_IMPRECISION * bound:
        return rounding, bound
    U, s, V = np.empty((3, 3)), np.empty(3), np.empty((3, 3))
    small.svd3(H, U, s, V)
    sign = -1.0 if det < 0 else 1.0
    return rounding, s[1] + sign * s[2]


@njit(inline="always")
def clearly_well_determined(rounding, gap) -> bool:
    return gap > 0 and MARGIN * rounding <= MAX_IMPRECISION * gap


@njit(inline="always")
def clearly_unusable(rounding, gap) -> bool:
    """Clearly undetermined or ill-conditioned: the numpy path would not solve from these features."""
    return rounding >= MARGIN * MAX_IMPRECISION * gap


@njit(inline="always")
def accepts(m, H) -> bool:
    """The features fix one rigid transform, clearly: a point (`sums.fill` requires one) and a unique rotation of
    the cross-covariance H (`sums.cross_covariance`)."""
    rounding, gap = rounding_and_gap(H, m[sums.FEATURES], sums.cross_magnitude(m))
    return clearly_well_determined(rounding, gap)
