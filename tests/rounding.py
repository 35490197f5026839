"""Test tolerances from the rounding a computation can carry, never from what one machine happened to measure.

The next machine has another CPU, another SIMD dispatch and another BLAS kernel, each rounding differently; a limit
is safe there only if it bounds the rounding of the computation itself (Higham, Accuracy and Stability of Numerical
Algorithms, 2002: gamma_n = n eps for a sum of n terms, Sec. 3.1).
"""

import numpy as np

EPS = float(np.finfo(float).eps)


def rotation_condition(model_points: np.ndarray, measured_points: np.ndarray) -> np.ndarray:
    """kappa = s1 / (s2 + s3) of the centred cross-covariance, per problem (..., N, 3) -> (...).

    The rotation maximising tr(R^T H) moves by at most |dH| / (s2 + s3) when H moves by dH: the smallest sum of
    two singular values bounds the inverse of the derivative of that maximiser (it is where the half-turn and the
    line-rotation degeneracies live). A relative perturbation of H therefore moves the rotation by kappa times it.
    """
    model = model_points - model_points.mean(axis=-2, keepdims=True)
    measured = measured_points - measured_points.mean(axis=-2, keepdims=True)
    s = np.linalg.svd(np.swapaxes(model, -1, -2) @ measured, compute_uv=False)
    return s[..., 0] / (s[..., 1] + s[..., 2])


def rotation_bound(n_points: int, kappa: np.ndarray) -> np.ndarray:
    """The largest rotation error (radians) rounding can cause in an exact estimator on noise-free data.

    Forming H from N products per entry errs by at most about N eps relative (gamma_N); the solvers (SVD, the
    symmetric eigenproblem, the Newton-refined quaternion) are backward stable, adding a few eps relative, and
    forming R from a quaternion and measuring the angle add about 4 eps. So the error is at most (N + 8) eps kappa;
    a factor of 4 covers the constants of each step's bound.
    """
    return 4 * (n_points + 8) * EPS * np.asarray(kappa)
