"""`horn-quaternion`: Horn's (1987) closed form with unit quaternions.

Horn writes quaternions scalar first, q = (q0, qx, qy, qz); the code keeps his order until the conversion
to the paper's scalar-last r.
"""

import numpy as np

from . import dualquat
from .dualquat import _N_BASIS
from .geometry import homogeneous
from .linalg import rotation_quaternion
from .moments import Moments
from .registry import register

REFERENCE = (
    "B. K. P. Horn, Closed-form solution of absolute orientation using unit quaternions, "
    "J. Opt. Soc. Am. A 4(4):629-642, 1987"
)


@register(
    "horn-quaternion",
    summary="Horn's unit quaternion: eigenvector of the 4x4 symmetric matrix N built from the centred data",
    reference=REFERENCE,
    supports_directions=True,
    takes="moments",
    compiled=True,
)
def solve(m: Moments) -> np.ndarray:
    """Horn 1987, Sec. 4: M = sum r'_l r'_r^T, N from its entries S_ab, q = top eigenvector of N.

    The translation is the measured centroid minus the rotated model centroid (Sec. 2.C, scale fixed at 1).
    Direction pairs add to M as centred point pairs do.
    """
    S = m.cross_covariance
    N = np.tensordot(S, _N_BASIS, axes=([-2, -1], [0, 1]))  # N is linear in S: one product for any batch
    R = dualquat.rotation_matrix(rotation_quaternion(N, S, scalar_first=True))
    return homogeneous(R, m.translation(R))
