"""`historical-svd-uncentred`: the rotation from the SVD of sum p0 p^T, the raw coordinates not centred.

The defect: Arun's H = sum q q'^T (eq. 11) is taken over the centred points q = p - p-bar; this variant forms
it from the raw coordinates, then t = c - R c0 (eq. 10) as usual. Skipping the centring looks harmless on the
usual first tests: noise-free, sum p0 p^T = (sum p0 p0^T) R^T + W c0 t^T still gives the true rotation when the
translation is zero or the model is centred at its origin.

What it changes: H gains the rank-one term W c0 c^T (W points), so the rotation is no longer the least-squares
one unless c0 or c is zero, and differs the more, the farther the clouds lie from their origins compared with
their spread. The rotation angle theta changes with it, so Table 3's equal theta columns argue against this
defect. The centroids are those of the given coordinates, whatever frame the moments are taken in.
"""

import numpy as np

from ..geometry import homogeneous
from ..moments import Moments
from .common import proper_rotation, variant


@variant("historical-svd-uncentred", "the rotation from the SVD of sum p0 p^T of the uncentred coordinates")
def solve(m: Moments) -> np.ndarray:
    """R from sum p0 p^T = sum (p0 - c0)(p - c)^T + W c0 c^T (eq. 11 uncentred), with Umeyama's correction."""
    # The moments' centred term is divided by L^2 (and weighted by point_share); the rank-one term must be too.
    c0, c = (centroid / m.scale[..., None] for centroid in (m.model_centroid, m.measured_centroid))
    share = (m.point_share * m.point_weight)[..., None, None]
    R = proper_rotation(m.centred_cross + share * c0[..., :, None] * c[..., None, :])
    return homogeneous(R, m.translation(R))
