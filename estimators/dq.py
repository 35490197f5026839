"""`dq`: the dual-quaternion estimator of Walker, Shao & Volz (1991), Steps 1-4 (eqs. 35-47).

The paper's position quaternion is p = (1/2) [p; 0] (eq. 26), so its point terms measure |p - p~|^2 / 4.
To minimise the suite's one cost E = sum a |R n0 - n|^2 + sum b |R p0 + t - p|^2 the point weights are
beta = 4 b and the direction weights alpha = a (docs/design.md, Sec. 5). Points enter through their weighted
sums in the scaled frame of `Moments` (about a reference point of each cloud, divided by the problem's extent,
weights divided by the largest; docs/design.md, Sec. 8): a change of origin and units under which the minimiser
of E is unchanged, and which keeps every sum accurate whatever the coordinates and weights. The point terms
carry the factor `point_share` of that frame; Steps 1-4 are otherwise the paper's.

Eliminating s (eq. 45) leaves A = 2 L(H) + c I, where L is the bilinear map of `dualquat.product_sum` and H the
centred cross-covariance of points (weights b) and directions (weights a): the same eigenvector as Horn's N.
That is why the eigenvector can be polished by the Newton step of `linalg.polish_rotation` on H.
"""

import numpy as np

from . import dualquat
from .geometry import from_reference_frames
from .linalg import rotation_quaternion
from .moments import Moments
from .registry import register

REFERENCE = (
    "M. W. Walker, L. Shao, R. A. Volz, Estimating 3-D location parameters using dual number quaternions, "
    "CVGIP: Image Understanding 54(3):358-367, 1991"
)


@register(
    "dq",
    summary="Walker-Shao-Volz dual quaternion: one 4x4 eigenproblem for rotation and translation together",
    reference=REFERENCE,
    supports_directions=True,
    takes="moments",
    compiled=True,
)
def solve(m: Moments) -> np.ndarray:
    """Steps 1-4 of the DQ algorithm on the sufficient statistics of a batch of problems."""
    share = m.point_share[..., None, None]  # the point terms' weight in the scaled cost; f below
    beta_sum = 4 * m.point_weight  # without f: it cancels between C2 and C3 in s, and is restored in A
    # Step 1, eq. 35: with beta = 4 b and p = (1/2) [p; 0] the point term is sum b Q([p~])^T W([p0]),
    # and both sums are bilinear, so they follow from the 3x3 cross-moments (dualquat.product_sum).
    measured_by_model = np.swapaxes(share * m.cross + m.direction_cross, -1, -2)
    C1 = -2 * dualquat.product_sum(measured_by_model)
    # Eq. 36; C2 + C2^T = 2 (sum beta) I, inverted as a scalar.
    inverse_C2_sym = 1 / (2 * beta_sum)[..., None, None]
    # Eq. 37: 2 sum beta (W(p0) - Q(p~)) = 4 (W([sum b p0; 0]) - Q([sum b p~; 0])) by linearity.
    C3 = 4 * (dualquat.W(dualquat.pure(m.model_sum)) - dualquat.Q(dualquat.pure(m.measured_sum)))
    # Step 2, eq. 47, with the true C2 = f C2 and C3 = f C3: C3^T (C2 + C2^T)^-1 C3 scales by f.
    A = 0.5 * (share * (np.swapaxes(C3, -1, -2) @ (inverse_C2_sym * C3)) - C1 - np.swapaxes(C1, -1, -2))
    # Step 3: r is the eigenvector of A's largest eigenvalue (eqs. 46, 50), polished by one Newton step on
    # the rotation (A is 2 L(H) + const I for the centred cross-covariance H, see the module notes); s from
    # eq. 45, where f cancels.
    r = rotation_quaternion(A, m.cross_covariance)
    s = -(inverse_C2_sym * C3 @ r[..., None])[..., 0]
    # Step 4: T from (r, s) (eqs. 17-20), in the scaled frames, then back to the given ones. r is a unit
    # eigenvector and r^T s = -r^T C3 r / (4 sum beta) = 0 because C3 is skew-symmetric (eq. 44).
    T = dualquat.unchecked_transform(r, s)
    return from_reference_frames(T, m.model_origin, m.measured_origin, np.where(m.scale > 0, m.scale, 1.0))
