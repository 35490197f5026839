"""`horn-orthonormal`: Horn, Hilden & Negahdaripour (1988), the orthonormal-matrix closed form.

The rotation is R = M S^-1 with S = (M^T M)^(1/2), M = sum r'_r r'_l^T (measured by model). Writing
M^T M = sum l_i u_i u_i^T (l1 >= l2 >= l3), S^-1 = sum u_i u_i^T / sqrt(l_i), so R u_i = M u_i / sqrt(l_i).
sqrt(l_i) is evaluated as |M u_i|, equal in exact arithmetic, because l_i from M^T M carries an absolute
error of eps l1 that would leave the columns off unit length. The third column still points wrong by about
eps sqrt(l1 / l3), and the product is a reflection when det M < 0, so when l3 <= RANK_TWO_RATIO l1 or
det M <= 0 the solver uses HHN's rank-two form: R u_i = M u_i / sqrt(l_i) for i = 1, 2 and
R (u1 x u2) = R u1 x R u2, the proper rotation closest to M. It is exact for any M with l2 > 0 and equals
Umeyama's reflection-corrected answer when det M < 0. Because M^T M squares the condition number, the method
cannot resolve nearly collinear features that SVD still handles; it raises DegenerateInputError for them
(RESOLVABLE_RATIO) rather than return a rotation that is off by degrees. Above that limit, two Newton steps on
SO(3) of the method's own objective tr(R^T M) remove the rounding that forming M^T M adds (`POLISH_STEPS`).
"""

import numpy as np

from . import dualquat
from .errors import DegenerateInputError, batch_location
from .geometry import homogeneous
from .linalg import polish_rotation
from .moments import Moments
from .registry import register
from .thresholds import POLISH_STEPS, RANK_TWO_RATIO, RESOLVABLE_RATIO

REFERENCE = (
    "B. K. P. Horn, H. M. Hilden, S. Negahdaripour, Closed-form solution of absolute orientation using "
    "orthonormal matrices, J. Opt. Soc. Am. A 5(7):1127-1135, 1988"
)


@register(
    "horn-orthonormal",
    summary="Horn-Hilden-Negahdaripour orthonormal matrix: R = M (M^T M)^(-1/2), rank-two form when needed",
    reference=REFERENCE,
    supports_directions=True,
    takes="moments",
    compiled=True,
)
def solve(m: Moments) -> np.ndarray:
    """R = M (M^T M)^(-1/2) from the eigen-decomposition of M^T M; the rank-two form where M is near singular."""
    M = np.swapaxes(m.cross_covariance, -1, -2)
    # R is invariant to scaling M; entries of order 1 keep M^T M from underflowing when the weights concentrate.
    M = M / np.maximum(np.abs(M).max(axis=(-2, -1), keepdims=True), np.finfo(float).tiny)
    eigenvalues, U = np.linalg.eigh(np.swapaxes(M, -1, -2) @ M)
    eigenvalues, U = eigenvalues[..., ::-1], U[..., ::-1]  # descending: l1 >= l2 >= l3
    images = M @ U
    roots = np.linalg.norm(images, axis=-2, keepdims=True)  # sqrt(l_i) = |M u_i|
    columns = images / np.maximum(roots, np.finfo(float).tiny)  # R u_i for each i
    unresolvable = eigenvalues[..., 1] <= RESOLVABLE_RATIO * eigenvalues[..., 0]
    if unresolvable.any():
        raise DegenerateInputError(
            f"{batch_location(unresolvable, unresolvable.shape)}the features are too close to collinear for the "
            "orthonormal-matrix method: M^T M squares their condition number, so its second eigenvector is "
            "rounding noise. Use arun-svd or a quaternion method for such data."
        )
    full_rank = (eigenvalues[..., 2] > RANK_TWO_RATIO * eigenvalues[..., 0]) & (np.linalg.det(M) > 0)
    u3 = np.cross(U[..., :, 0], U[..., :, 1])
    rank_two_u = np.stack([U[..., :, 0], U[..., :, 1], u3], -1)
    rank_two_columns = np.stack(
        [columns[..., :, 0], columns[..., :, 1], np.cross(columns[..., :, 0], columns[..., :, 1])], -1
    )
    R_full = columns @ np.swapaxes(U, -1, -2)
    R_rank_two = rank_two_columns @ np.swapaxes(rank_two_u, -1, -2)
    R = np.where(full_rank[..., None, None], R_full, R_rank_two)
    # M^T M squares the condition number, and with it the rounding of R; Newton steps on SO(3) for the same
    # objective tr(R^T M) (which R = M S^-1 maximises) take it back to the rounding of M itself.
    r = dualquat.rotation_to_quaternion(R).reshape(-1, 4)
    for _ in range(POLISH_STEPS):
        r = polish_rotation(r, m.cross_covariance.reshape(-1, 3, 3))
    R = dualquat.rotation_matrix(r).reshape(R.shape)
    return homogeneous(R, m.translation(R))
