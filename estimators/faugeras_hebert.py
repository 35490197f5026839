"""`faugeras-hebert`: the separate solve of Faugeras & Hebert: rotation first, then translation.

The rotation minimises sum w |n - R n0|^2 over the direction pairs alone when at least two non-parallel
directions are given, and over the centred points otherwise. Faugeras and Hebert write it with quaternions:
n = r * n0 * r^-1 is r * n0 = n * r, i.e. (Q(n) - W(n0)) r = 0, so r is the eigenvector of the smallest
eigenvalue of B = sum w (Q(n) - W(n0))^T (Q(n) - W(n0)). The translation is then the linear least-squares
solution for that rotation, t = c - R c0. With directions this is not the minimiser of the joint cost E
(Walker et al. 1991, Sec. 1, contrast it with the DQ solve); that difference is a result of the suite.
"""

import numpy as np

from . import dualquat
from .errors import DegenerateInputError, batch_location
from .geometry import homogeneous
from .linalg import extreme_eigenvector
from .problem import Moments, rank_below_two
from .registry import register

REFERENCE = (
    "O. D. Faugeras, M. Hebert, The representation, recognition, and locating of 3-D objects, "
    "Int. J. Robotics Research 5(3):27-52, 1986 (first in Proc. IJCAI 1983, 996-1002)"
)


def _quaternion_residual_matrix(cross: np.ndarray, model_scatter: np.ndarray, measured_scatter: np.ndarray):
    """B = sum w (Q(n) - W(n0))^T (Q(n) - W(n0)) = sum w (|n|^2 + |n0|^2) I - 2 sum w Q(n)^T W(n0)."""
    squares = np.trace(model_scatter, axis1=-2, axis2=-1) + np.trace(measured_scatter, axis1=-2, axis2=-1)
    return squares[..., None, None] * np.eye(4) - 2 * dualquat.product_sum(np.swapaxes(cross, -1, -2))


@register(
    "faugeras-hebert",
    summary="Faugeras-Hebert separate solve: rotation from directions (else points), then translation",
    reference=REFERENCE,
    supports_directions=True,
    joint_optimum=False,
    takes="moments",
)
def solve(m: Moments) -> np.ndarray:
    """Rotation from the directions (or the centred points), then the least-squares translation."""
    from_directions = ~rank_below_two(m.direction_model_scatter) & ~rank_below_two(m.direction_measured_scatter)
    points_determined = ~rank_below_two(m.centred_model_scatter) & ~rank_below_two(m.centred_measured_scatter)
    undetermined = ~from_directions & ~points_determined
    if undetermined.any():
        raise DegenerateInputError(
            f"{batch_location(undetermined, undetermined.shape)}the separate solve needs either two "
            f"non-parallel directions or three non-collinear points to fix the rotation on their own"
        )
    B = np.where(
        from_directions[..., None, None],
        _quaternion_residual_matrix(m.direction_cross, m.direction_model_scatter, m.direction_measured_scatter),
        _quaternion_residual_matrix(m.centred_cross, m.centred_model_scatter, m.centred_measured_scatter),
    )
    R = dualquat.rotation_matrix(extreme_eigenvector(B, largest=False))
    return homogeneous(R, m.translation(R))
