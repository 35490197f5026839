"""`historical-svd-transposed`: the rotation transposed, R' = U V^T instead of V U^T, and t = c - R' c0 with it.

The defect: Arun's X = V U^T (eq. 13) read as U V^T. SVD routines differ in whether they return V or V^T, and
Arun's H = sum q q'^T is model by measured where measured by model (H^T, whose SVD swaps U and V) is as natural to
form; either slip gives the transpose of the least-squares rotation, which a program checked on the rotation
angle alone does not notice.

What it changes: R' = R^T is the rotation by the same angle theta about the reversed axis, so theta, Table 3's
only rotation statistic, is unchanged by construction while the rotation error is 2 theta; the translation
c - R^T c0 is that of `historical-svd-transposed-translation`, so Table 3's columns (standard deviations of x, y,
z and theta) cannot tell the two defects apart.
"""

import numpy as np

from .. import arun_svd
from ..geometry import homogeneous
from ..moments import Moments
from .common import variant


@variant("historical-svd-transposed", "the rotation transposed (U V^T for V U^T), and t = c - R^T c0 with it")
def solve(m: Moments) -> np.ndarray:
    """Arun's R (eq. 13, with Umeyama's correction) transposed, then eq. 10 with that rotation."""
    R = np.swapaxes(arun_svd.solve(m)[..., :3, :3], -1, -2)
    return homogeneous(R, m.translation(R))
