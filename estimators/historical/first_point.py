"""`historical-svd-translation-first-point`: the least-squares rotation R, but t = p_1 - R p0_1.

The defect: the translation from the first correspondence instead of the centroids of Arun's eq. 10. Walker, Shao
& Volz (1991, Sec. 1) describe the SVD translation as t = f(R, p~_i, p_i), a function of the points; once R is
known, any one pair gives t exactly on noise-free data, so a program checked on noise-free data cannot tell.

What it changes: R is the least-squares rotation (to rounding, `arun-svd`'s), so theta is the same by
construction; t carries the noise of one measured point instead of the centroid's, and the rotation error acts
through |p0_1| instead of |c0|: its standard deviation stays near the noise level sigma on each axis however many
points there are, instead of falling with them.
"""

import numpy as np

from ..geometry import homogeneous
from .common import centroids_and_cross, proper_rotation, variant


@variant(
    "historical-svd-translation-first-point",
    "the least-squares rotation R, but t = p_1 - R p0_1 from the first correspondence",
    takes="arrays",
)
def solve(model_points: np.ndarray, measured_points: np.ndarray, **_: np.ndarray) -> np.ndarray:
    """Arun's R (eqs. 11, 13, with Umeyama's correction), then eq. 10 with the first pair for the centroids."""
    _, _, H = centroids_and_cross(model_points, measured_points)
    R = proper_rotation(H)
    return homogeneous(R, measured_points[..., 0, :] - (R @ model_points[..., 0, :, None])[..., 0])
