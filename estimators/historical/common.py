"""What the historical variants share: their registration and the SVD steps of Arun et al. (1987) on arrays."""

from collections.abc import Callable
from typing import Any, Literal

import numpy as np

from ..arun_svd import REFERENCE as ARUN_UMEYAMA
from ..registry import register

REFERENCE = (
    f"{ARUN_UMEYAMA}; the SVD column of Table 3 in M. W. Walker, L. Shao, R. A. Volz, Estimating 3-D location "
    "parameters using dual number quaternions, CVGIP: Image Understanding 54(3):358-367, 1991"
)


def variant(name: str, defect: str, takes: Literal["arrays", "moments"] = "moments") -> Callable[[Any], Any]:
    """`register` for a historical variant: marked historical and deliberately defective, points only and
    unweighted like Arun's method, and not a minimiser of E, so that no check or experiment credits it with one."""
    return register(
        name,
        summary=f"deliberately defective: {defect}",
        reference=REFERENCE,
        historical=True,
        supports_directions=False,
        supports_weights=False,
        joint_optimum=False,
        takes=takes,
    )


def centroids_and_cross(model: np.ndarray, measured: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Arun's centroids p, p' and H = sum q q'^T of the centred points (eq. 11), unweighted, in the arrays' dtype."""
    c0, c = model.mean(axis=-2), measured.mean(axis=-2)
    H = np.swapaxes(model - c0[..., None, :], -1, -2) @ (measured - c[..., None, :])
    return c0, c, H


def proper_rotation(H: np.ndarray) -> np.ndarray:
    """X = V U^T (Arun, eq. 13) with Umeyama's sign on v3 (eqs. 39-43), as `arun-svd`, in H's dtype."""
    U, _, Vt = np.linalg.svd(H)
    V = np.swapaxes(Vt, -1, -2)
    V[..., 2] *= np.sign(np.linalg.det(V @ np.swapaxes(U, -1, -2)))[..., None]
    return V @ np.swapaxes(U, -1, -2)
