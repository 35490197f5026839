"""`historical-svd-float32`: `arun-svd` computed in single precision (float32) throughout.

The defect: reduced-precision arithmetic. Walker, Shao & Volz (1991) ran their programs in Turbo Pascal, whose
types include the 4-byte single and 6-byte real beside the 80387's double and extended, with the Mathpak 87
library for the SVD (Sec. 4); float32 stands in for any such loss of digits in the SVD column's program.

What it changes: the answer is exact to about 1e-7 relative to the problem's extent instead of 1e-16, far below
the unit-sized differences of Table 3. Through the registry the solver receives the points about a reference point
of each cloud, scaled to unit extent (docs/design.md, Sec. 8), so the rounding is relative to the extent, not to
the coordinates' distance from the origin: single precision's most favourable frame, and for Table 3's data
(coordinates of the order of the part's size) close to the given one. Called directly, it rounds the given arrays.
"""

import numpy as np

from ..geometry import homogeneous
from .common import centroids_and_cross, proper_rotation, variant


@variant("historical-svd-float32", "arun-svd in single precision (float32) throughout", takes="arrays")
def solve(model_points: np.ndarray, measured_points: np.ndarray, **_: np.ndarray) -> np.ndarray:
    """Arun's eqs. 10, 11 and 13 with Umeyama's correction, every step in float32 (the weights are all 1)."""
    model, measured = model_points.astype(np.float32), measured_points.astype(np.float32)
    c0, c, H = centroids_and_cross(model, measured)
    R = proper_rotation(H)
    return homogeneous(R, c - (R @ c0[..., None])[..., 0])
