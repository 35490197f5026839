"""`faugeras-hebert`: the separate solve of Faugeras & Hebert: rotation first, then translation.

The rotation minimises sum w |n - R n0|^2 over the direction pairs alone when at least two non-parallel
directions are given, and over the centred points otherwise. Faugeras and Hebert write it with quaternions:
n = r * n0 * r^-1 is r * n0 = n * r, i.e. (Q(n) - W(n0)) r = 0, so r is the eigenvector of the smallest
eigenvalue of B = sum w (Q(n) - W(n0))^T (Q(n) - W(n0)). For unit quaternions r that is
r^T B r = const - 2 r^T (sum w Q(n)^T W(n0)) r, so r is the top eigenvector of sum w Q(n)^T W(n0). The
translation is then the linear least-squares solution for that rotation, t = c - R c0. With directions this
is not the minimiser of the joint cost E (Walker et al. 1991, Sec. 1, contrast it with the DQ solve); that
difference is a result of the suite. Whether the directions fix the rotation on their own is decided as the
joint problem's uniqueness is (`conditioning`): rank two to the rounding of their cross-moment, and with a
negative determinant two distinct smaller singular values.
"""

import numpy as np

from . import dualquat
from .conditioning import assess_matrix
from .errors import DegenerateInputError, batch_location
from .geometry import homogeneous
from .linalg import rotation_quaternion
from .moments import Moments
from .registry import register

REFERENCE = (
    "O. D. Faugeras, M. Hebert, The representation, recognition, and locating of 3-D objects, "
    "Int. J. Robotics Research 5(3):27-52, 1986 (first in Proc. IJCAI 1983, 996-1002)"
)


@register(
    "faugeras-hebert",
    summary="Faugeras-Hebert separate solve: rotation from directions (else points), then translation",
    reference=REFERENCE,
    supports_directions=True,
    joint_optimum=False,
    takes="moments",
    compiled=True,
)
def solve(m: Moments) -> np.ndarray:
    """Rotation from the directions (or the centred points), then the least-squares translation."""
    directions = assess_matrix(m.direction_cross, m.features, m.direction_weight)
    from_directions = ~directions.undetermined
    points = assess_matrix(m.centred_cross, m.features, m.cross_magnitude - m.direction_weight)
    undetermined = ~from_directions & points.undetermined
    if undetermined.any():
        raise DegenerateInputError(
            f"{batch_location(undetermined, undetermined.shape)}the separate solve needs either two "
            f"non-parallel directions or three non-collinear points to fix the rotation on their own"
        )
    H = np.where(from_directions[..., None, None], m.direction_cross, m.centred_cross)
    # sum w Q(n)^T W(n0) over the pairs used, from their 3x3 cross-moment (dualquat.product_sum).
    R = dualquat.rotation_matrix(rotation_quaternion(dualquat.product_sum(np.swapaxes(H, -1, -2)), H))
    return homogeneous(R, m.translation(R))
