"""An external estimator plugin for rigidbench, written from scratch: the three forms an entry point can take.

- `WeightedKabsch`, a class whose capability flags are class attributes (entry point `kabsch-example`);
- `horn_quaternion`, a plain function with a `reference` attribute, its docstring's first line the summary
  (entry point `horn-example`);
- `NumbaKabsch`, which needs an optional library (numba, the `fast` extra): without it, its `__init__` raises
  `estimators.PluginUnavailableError` and rigidbench skips it quietly, listing why (entry point
  `kabsch-numba-example`).

rigidbench validates the inputs before calling a solver (shapes, finiteness, weights, degeneracy) and hands it
the problem in a well-scaled frame, so the plugin only does the maths: the arrays arrive as float64 with one
batch shape (..., N, 3) and weights (..., N) filled in, and the solver returns transforms (..., 4, 4) with
measured = R model + t.
"""

import numpy as np

KABSCH = "W. Kabsch, A solution for the best rotation to relate two sets of vectors, Acta Cryst. A32:922-923, 1976"
HORN = (
    "B. K. P. Horn, Closed-form solution of absolute orientation using unit quaternions, "
    "J. Opt. Soc. Am. A 4(4):629-642, 1987"
)


def _transposed(a: np.ndarray) -> np.ndarray:
    return np.swapaxes(a, -1, -2)


def _weighted_moments(model_points, measured_points, point_weights):
    """Weighted centroids and the centred cross-covariance H = sum w (p0 - c0)(p - c)^T."""
    w = point_weights[..., None]
    model_centroid = (w * model_points).sum(-2) / w.sum(-2)
    measured_centroid = (w * measured_points).sum(-2) / w.sum(-2)
    H = _transposed(w * (model_points - model_centroid[..., None, :])) @ (
        measured_points - measured_centroid[..., None, :]
    )
    return model_centroid, measured_centroid, H


def _kabsch_rotation(H: np.ndarray) -> np.ndarray:
    """The proper rotation R maximising tr(R H) = sum w (p - c)^T R (p0 - c0): for H = U S V^T it is
    V diag(1, 1, d) U^T, with d = det(V U^T) keeping det R = +1 (Kabsch)."""
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(_transposed(Vt) @ _transposed(U)))
    fix = np.stack([np.ones_like(d), np.ones_like(d), d], -1)
    return (_transposed(Vt) * fix[..., None, :]) @ _transposed(U)


def _transform(R: np.ndarray, model_centroid: np.ndarray, measured_centroid: np.ndarray) -> np.ndarray:
    """The 4x4 transform with rotation R and the least-squares translation t = c - R c0."""
    T = np.zeros((*R.shape[:-2], 4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = measured_centroid - (R @ model_centroid[..., None])[..., 0]
    T[..., 3, 3] = 1
    return T


class WeightedKabsch:
    summary = "Weighted Kabsch SVD fit (example plugin)"
    reference = KABSCH
    supports_directions = False  # direction pairs are refused by rigidbench before `estimate` is called
    supports_weights = True  # point weights honoured (False would make rigidbench refuse unequal weights)

    def estimate(self, model_points, measured_points, *, point_weights, **_):
        model_centroid, measured_centroid, H = _weighted_moments(model_points, measured_points, point_weights)
        return _transform(_kabsch_rotation(H), model_centroid, measured_centroid)


def horn_quaternion(model_points, measured_points, *, point_weights, **_):
    """Horn's unit-quaternion closed form, as a plain function (example plugin)."""
    model_centroid, measured_centroid, H = _weighted_moments(model_points, measured_points, point_weights)
    # Horn's symmetric 4x4 N (scalar first, Sec. 4 of the paper); its top eigenvector is the rotation.
    (Sxx, Sxy, Sxz), (Syx, Syy, Syz), (Szx, Szy, Szz) = (np.moveaxis(H[..., i, :], -1, 0) for i in range(3))
    N = np.stack(
        [
            np.stack([Sxx + Syy + Szz, Syz - Szy, Szx - Sxz, Sxy - Syx], -1),
            np.stack([Syz - Szy, Sxx - Syy - Szz, Sxy + Syx, Szx + Sxz], -1),
            np.stack([Szx - Sxz, Sxy + Syx, -Sxx + Syy - Szz, Syz + Szy], -1),
            np.stack([Sxy - Syx, Szx + Sxz, Syz + Szy, -Sxx - Syy + Szz], -1),
        ],
        -2,
    )
    q0, qx, qy, qz = np.moveaxis(np.linalg.eigh(N)[1][..., -1], -1, 0)
    R = np.stack(
        [
            np.stack([q0**2 + qx**2 - qy**2 - qz**2, 2 * (qx * qy - q0 * qz), 2 * (qx * qz + q0 * qy)], -1),
            np.stack([2 * (qy * qx + q0 * qz), q0**2 - qx**2 + qy**2 - qz**2, 2 * (qy * qz - q0 * qx)], -1),
            np.stack([2 * (qz * qx - q0 * qy), 2 * (qz * qy + q0 * qx), q0**2 - qx**2 - qy**2 + qz**2], -1),
        ],
        -2,
    )
    return _transform(R, model_centroid, measured_centroid)


horn_quaternion.reference = HORN  # the one attribute a plain function needs beside its docstring


def moments_kernel(model_points, measured_points, point_weights):
    """`_weighted_moments` of one problem as explicit loops: the kernel numba compiles (also plain Python)."""
    n = model_points.shape[0]
    total = 0.0
    model_centroid = np.zeros(3)
    measured_centroid = np.zeros(3)
    for k in range(n):
        total += point_weights[k]
        for i in range(3):
            model_centroid[i] += point_weights[k] * model_points[k, i]
            measured_centroid[i] += point_weights[k] * measured_points[k, i]
    model_centroid /= total
    measured_centroid /= total
    H = np.zeros((3, 3))
    for k in range(n):
        for i in range(3):
            for j in range(3):
                H[i, j] += (
                    point_weights[k]
                    * (model_points[k, i] - model_centroid[i])
                    * (measured_points[k, j] - measured_centroid[j])
                )
    return model_centroid, measured_centroid, H


class NumbaKabsch:
    summary = "Weighted Kabsch with a numba-compiled moments kernel (example plugin, optional dependency)"
    reference = KABSCH
    supports_directions = False
    supports_weights = True

    def __init__(self) -> None:
        try:
            import numba
        except ImportError as error:
            from rigidbench.estimators import (
                PluginUnavailableError,  # rigidbench is there whenever it loads its plugins
            )

            raise PluginUnavailableError(
                f"numba does not import ({error}); pip install 'rigidbench-example-plugin[fast]'"
            ) from error
        self._kernel = numba.njit(moments_kernel)

    def estimate(self, model_points, measured_points, *, point_weights, **_):
        batch_shape = model_points.shape[:-2]
        model_centroid, measured_centroid = np.empty((*batch_shape, 3)), np.empty((*batch_shape, 3))
        H = np.empty((*batch_shape, 3, 3))
        for index in np.ndindex(batch_shape):
            model_centroid[index], measured_centroid[index], H[index] = self._kernel(
                model_points[index], measured_points[index], point_weights[index]
            )
        return _transform(_kabsch_rotation(H), model_centroid, measured_centroid)
