"""`historical-svd-transposed-translation`: the least-squares rotation R, but the translation t = c - R^T c0.

The defect: Arun's T = p' - R p (eq. 10) evaluated with the transpose of the rotation the program reports. Arun
writes p' = R p + T with column vectors; a program that stores matrices the other way round (row vectors,
p^T R), or whose SVD routine hands back V^T where another returns V, holds R^T in one place and R in another, and
a check of the reported rotation alone does not see it. Walker, Shao & Volz
(1991) ran their SVD in Turbo Pascal with the Mathpak 87 library (Sec. 4).

What it changes: R is `arun-svd`'s exactly, so the rotation angle theta is the same by construction; t moves from
c - R c0 by (R - R^T) c0 = 2 sin(theta) n x c0 for a rotation by theta about the unit axis n (eq. 62), zero only
when the model centroid c0 lies on the rotation axis, so noise-free data do not give back the true translation.
"""

import numpy as np

from .. import arun_svd
from ..geometry import homogeneous
from ..moments import Moments
from .common import variant


@variant("historical-svd-transposed-translation", "the least-squares rotation R, but the translation c - R^T c0")
def solve(m: Moments) -> np.ndarray:
    """Arun's R (eq. 13, with Umeyama's correction), then eq. 10 with R^T where R belongs."""
    R = arun_svd.solve(m)[..., :3, :3]
    return homogeneous(R, m.translation(np.swapaxes(R, -1, -2)))
