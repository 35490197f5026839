"""`faugeras-hebert`: the separate solve of Faugeras & Hebert: rotation first, then translation.

The rotation minimises sum w |n - R n0|^2 over the direction pairs alone when at least two non-parallel
directions are given, and over the centred points otherwise. Faugeras and Hebert write it with quaternions:
n = r * n0 * r^-1 is r * n0 = n * r, i.e. (Q(n) - W(n0)) r = 0, so r is the eigenvector of the smallest
eigenvalue of B = sum w (Q(n) - W(n0))^T (Q(n) - W(n0)). For unit quaternions r that is
r^T B r = const - 2 r^T (sum w Q(n)^T W(n0)) r, so r is the top eigenvector of sum w Q(n)^T W(n0). The
translation is then the linear least-squares solution for that rotation, t = c - R c0. With directions this
is not the minimiser of the joint cost E (Walker et al. 1991, Sec. 1, contrast it with the DQ solve); that
difference is a result of the suite.

Whether a feature set fixes the rotation on its own is decided as the joint problem's conditioning is
(`conditioning`, docs/design.md Sec. 7): a unique optimum beyond the rounding of its cross-moment, and a precision
of MAX_IMPRECISION or better. Nearly parallel directions (the normals of a flat patch) have a unique optimum that
rounding moves by eps / spread^2, so they are used only when precise enough; otherwise the points are, if they
are. When neither set is, the data do not fix this method's answer: a DegenerateInputError, or with
`on_degenerate="warn"` the answer from the more precise set and an IllConditionedWarning stating its precision.
"""

import warnings

import numpy as np

from . import dualquat
from .conditioning import MAX_IMPRECISION, OnDegenerate, assess_matrix
from .errors import DegenerateInputError, IllConditionedWarning, batch_location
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
def solve(m: Moments, on_degenerate: OnDegenerate = "raise") -> np.ndarray:
    """Rotation from the directions (or the centred points), then the least-squares translation."""
    directions = assess_matrix(m.direction_cross, m.features, m.direction_weight).precision
    # Without directions the points are the whole problem, whose precision `estimate` has judged already.
    points = assess_matrix(m.centred_cross, m.features, m.cross_magnitude - m.direction_weight).precision
    points = np.where((m.direction_weight > 0) | np.isinf(points), points, 0.0)
    from_directions = (directions <= MAX_IMPRECISION) | ((points > MAX_IMPRECISION) & (directions < points))
    best = np.minimum(directions, points)
    if np.isinf(best).any():
        raise DegenerateInputError(
            f"{batch_location(np.isinf(best), best.shape)}the separate solve needs either two non-parallel "
            f"directions or three non-collinear points to fix the rotation on their own"
        )
    imprecise = best > MAX_IMPRECISION
    if imprecise.any():
        message = (
            f"{batch_location(imprecise, best.shape)}neither the directions nor the points alone fix the rotation "
            f"of the separate solve better than about {float(best[imprecise].max()):.1g} rad (more than "
            f"{MAX_IMPRECISION:g}): the directions are nearly parallel and the points nearly collinear"
        )
        if on_degenerate == "raise":
            raise DegenerateInputError(f"{message}. Pass on_degenerate='warn' to get the estimate anyway")
        count = f"{int(imprecise.sum())} of {imprecise.size} problems: " if imprecise.ndim else ""
        warnings.warn(f"{count}{message}; solved from the more precise set", IllConditionedWarning, stacklevel=4)
    H = np.where(from_directions[..., None, None], m.direction_cross, m.centred_cross)
    # sum w Q(n)^T W(n0) over the pairs used, from their 3x3 cross-moment (dualquat.product_sum).
    R = dualquat.rotation_matrix(rotation_quaternion(dualquat.product_sum(np.swapaxes(H, -1, -2)), H))
    return homogeneous(R, m.translation(R))
