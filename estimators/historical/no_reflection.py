"""`historical-svd-no-reflection`: R = V U^T with no reflection correction.

The defect: Arun's X = V U^T (eq. 13) returned as it is. Arun et al. check det X afterwards: for coplanar points
(one singular value zero) they flip the sign of v3, otherwise they declare that a determinant of -1 means the
algorithm fails; Umeyama's correction, which `arun-svd` applies, appeared in 1991, the year of Walker, Shao & Volz. A
program that codes eq. 13 alone returns a reflection whenever det(V U^T) = -1.

What it changes: nothing while det(V U^T) = +1. It returns det R = -1 on a mirror image, on noise-dominated data,
and on coplanar model points, where the third singular value of H is zero and the sign of v3 is the SVD routine's
choice: Arun's coplanar case, which noise on the measured points alone does not remove. Table 3 draws its points
from the vertices of a polyhedron, so a small set can lie on one face (with the stand-in of
experiments/models/feeder.py, 5 vertices from one of its two 16-vertex caps, about 4% of 5-point sets). A
reflection is a breach of the output contract, which `Estimator.estimate` refuses (`EstimatorContractError`,
docs/design.md, Sec. 7): call `solve` on a problem's `Moments` to see the reflection itself.
"""

import numpy as np

from ..geometry import homogeneous
from ..moments import Moments
from .common import variant


@variant("historical-svd-no-reflection", "R = V U^T without the reflection correction (a mirror gives det R = -1)")
def solve(m: Moments) -> np.ndarray:
    """Arun's X = V U^T (eq. 13), without Umeyama's S (eqs. 39-43); t = c - X c0 (eq. 10)."""
    U, _, Vt = np.linalg.svd(m.cross_covariance)
    R = np.swapaxes(Vt, -1, -2) @ np.swapaxes(U, -1, -2)
    return homogeneous(R, m.translation(R))
