"""`arun-svd`: Arun, Huang & Blostein (1987) with Umeyama's (1991) reflection correction.

Directions enter the cross-covariance beside the centred points, which keeps the estimator the exact
minimiser of the joint cost E: sum a |R n0 - n|^2 differs from -2 tr(R^T sum a n n0^T) by a constant.
"""

import numpy as np

from .geometry import homogeneous
from .moments import Moments
from .registry import register

REFERENCE = (
    "K. S. Arun, T. S. Huang, S. D. Blostein, Least-squares fitting of two 3-D point sets, IEEE TPAMI "
    "9(5):698-700, 1987; S. Umeyama, Least-squares estimation of transformation parameters between two "
    "point patterns, IEEE TPAMI 13(4):376-380, 1991"
)


@register(
    "arun-svd",
    summary="Arun-Huang-Blostein SVD of the cross-covariance, with Umeyama's reflection correction",
    reference=REFERENCE,
    supports_directions=True,
    takes="moments",
    compiled=True,
)
def solve(m: Moments) -> np.ndarray:
    """Arun's H = sum q q'^T (eq. 11) and X = V U^T (eq. 13); Umeyama's S (eqs. 39-43) keeps det(R) = +1."""
    H = m.cross_covariance
    U, _, Vt = np.linalg.svd(H)
    V, Ut = np.swapaxes(Vt, -1, -2), np.swapaxes(U, -1, -2)
    reflection_fix = np.ones((*H.shape[:-2], 3))
    reflection_fix[..., 2] = np.sign(np.linalg.det(V @ Ut))
    R = (V * reflection_fix[..., None, :]) @ Ut
    # Arun eq. 10: T = p' - R p, the centroids' difference after rotation.
    return homogeneous(R, m.translation(R))
