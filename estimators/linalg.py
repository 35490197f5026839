"""Small batched linear-algebra steps shared by the quaternion estimators."""

import numpy as np


def extreme_eigenvector(A: np.ndarray, largest: bool = True) -> np.ndarray:
    """Eigenvector of the largest (or smallest) eigenvalue of symmetric matrices A (..., n, n)."""
    _, vectors = np.linalg.eigh(A)
    return vectors[..., :, -1 if largest else 0]
