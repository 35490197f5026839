"""The fast exact path: Newton-adjugate eigenvectors, the SO(3) polish, the moments, accuracy at the limit."""

import numpy as np
import pytest
from rounding import rotation_bound, rotation_condition

from rigidbench import estimators
from rigidbench.estimators import InvalidInputError, dualquat, linalg
from rigidbench.estimators.geometry import apply, homogeneous, random_rotations, rotation_about, rotation_error
from rigidbench.estimators.problem import Moments
from rigidbench.estimators.registry import builtin_names

# The compiled path and the numpy reference are held to the same tests (conftest.each_backend).
pytestmark = pytest.mark.usefixtures("each_backend")

QUATERNION_METHODS = ["dq", "horn-quaternion", "faugeras-hebert"]
BUILT_INS = builtin_names()


def _eigh_top(A):
    v = np.linalg.eigh(A)[1][..., :, -1]
    return np.where(v[..., 3:] < 0, -v, v)


def test_newton_eigenvector_matches_eigh(rng):
    A = rng.standard_normal((500, 4, 4))
    A = A + np.swapaxes(A, -1, -2)
    np.testing.assert_allclose(linalg._newton_eigenvector(A), _eigh_top(A), atol=1e-9)


def test_ill_separated_top_eigenvalue_falls_back_to_eigh(rng):
    # A double top eigenvalue has no unique eigenvector; a nearly double one is solved by eigh.
    Q, _ = np.linalg.qr(rng.standard_normal((100, 4, 4)))
    gaps = np.array([1.0, 1.0 - 1e-9, 0.3, -0.5])
    A = Q @ (gaps[:, None] * np.swapaxes(Q, -1, -2))
    vector = linalg._newton_eigenvector(A)
    np.testing.assert_allclose(np.abs(np.einsum("bi,bi->b", vector, _eigh_top(A))), 1, atol=1e-6)


def test_determinant_and_adjugate_of_the_entry_arrays(rng):
    A = rng.standard_normal((50, 4, 4))
    A = A + np.swapaxes(A, -1, -2)
    entries = {(i, j): A[:, i, j] for i, j in linalg._UPPER}
    np.testing.assert_allclose(linalg._determinant(entries), np.linalg.det(A), rtol=1e-10)
    adjugate = linalg._cofactor_columns(entries)
    full = np.stack([np.stack([linalg._symmetric(adjugate, i, j) for j in range(4)], -1) for i in range(4)], -2)
    np.testing.assert_allclose(full @ A, np.linalg.det(A)[:, None, None] * np.eye(4), atol=1e-9)


def test_polish_converges_quadratically(rng):
    model = rng.uniform(-1, 1, (64, 20, 3))
    R = random_rotations(rng, (64,))
    measured = model @ np.swapaxes(R, -1, -2)
    H = np.swapaxes(model - model.mean(1, keepdims=True), -1, -2) @ (measured - measured.mean(1, keepdims=True))
    exact = dualquat.rotation_to_quaternion(R)
    off = np.stack([dualquat.rotation_to_quaternion(rotation_about(rng.standard_normal(3), 1e-4)) for _ in range(64)])
    start = dualquat.multiply(exact, off)
    once = linalg.polish_rotation(start, H)
    twice = linalg.polish_rotation(once, H)
    error = lambda q: rotation_error(dualquat.rotation_matrix(q), R).max()  # noqa: E731
    assert error(start) > 5e-5
    assert error(once) < 1e-7  # about the square of 1e-4
    assert error(twice) <= rotation_bound(20, rotation_condition(model, measured)).max()  # rounding only


@pytest.mark.parametrize("name", QUATERNION_METHODS)
def test_newton_path_agrees_with_the_small_batch_path(rng, name):
    # Large batches take the Newton path, single problems eigh: the answers agree to rounding.
    model = rng.uniform(-1, 1, (200, 12, 3))
    measured = apply(homogeneous(random_rotations(rng, (200,)), rng.uniform(-1, 1, (200, 3))), model)
    measured = measured + 0.05 * rng.standard_normal(measured.shape)
    estimator = estimators.get(name)
    batched = estimator.estimate(model, measured)
    for i in range(0, 200, 13):
        np.testing.assert_allclose(batched[i], estimator.estimate(model[i], measured[i]), atol=1e-12)


@pytest.mark.parametrize("batch", [(), (2000,)], ids=["single", "batched"])
@pytest.mark.parametrize("name", BUILT_INS)
def test_accuracy_at_the_limit(rng, name, batch):
    # Noise-free, well-conditioned data with coordinates of order 1: every problem within the rounding bound of an
    # exact estimator (tests/rounding.py), which holds on any CPU, SIMD dispatch and BLAS kernel.
    count = 2000 if batch else 200
    model = rng.uniform(-1, 1, (count, 30, 3))
    R, t = random_rotations(rng, (count,)), rng.uniform(-1, 1, (count, 3))
    measured = apply(homogeneous(R, t), model)
    estimator = estimators.get(name)
    if batch:
        T = estimator.estimate(model, measured)
    else:
        T = np.stack([estimator.estimate(model[i], measured[i]) for i in range(count)])
    bound = rotation_bound(30, rotation_condition(model, measured))
    rotation = rotation_error(T[:, :3, :3], R)
    assert (rotation <= bound).all(), f"{np.max(rotation / bound):.2f} times the rounding bound"
    # t = c - R c0: the rotation's error times |c0|, plus the rounding of the centroids (N eps |c|).
    centroids = np.abs(model.mean(axis=1)).max(axis=1) + np.abs(measured.mean(axis=1)).max(axis=1)
    translation = np.linalg.norm(T[:, :3, 3] - t, axis=-1)
    assert (translation <= bound * (1 + centroids)).all()


def test_moments_are_taken_about_the_heaviest_point_or_the_far_centroid(rng):
    model = rng.uniform(-1, 1, (3, 10, 3))
    measured = model + np.array([[[0.5, 0, 0]], [[1e6, 0, 0]], [[0, 0, 0]]])
    weights = np.ones((3, 10))
    weights[2, 7] = 5.0
    moments = Moments.of(estimators.validate(model, measured, point_weights=weights))
    np.testing.assert_array_equal(moments.measured_origin[0], measured[0, 0])  # equal weights: the first point
    np.testing.assert_array_equal(moments.measured_origin[2], measured[2, 7])  # the heaviest point
    np.testing.assert_array_equal(moments.measured_origin[1], measured[1, 0])  # 1e6 away, but so is the cloud
    far = measured.copy()
    far[:, 0] += 50.0  # the reference point far from a cloud of size ~2: taken again about the centroid
    again = Moments.of(estimators.validate(model, far))
    np.testing.assert_allclose(again.measured_origin, far.mean(axis=1), rtol=1e-12)


@pytest.mark.parametrize("scale", [1e-300, 1e-100, 1e200, 1e300])
def test_coordinates_of_any_size_are_exact(scale):
    # Sums are taken in the problem's own units: nothing overflows or underflows, and the answer scales.
    model = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]]) * scale
    R = rotation_about([1, 2, 3], 1.0)
    T = estimators.get("dq").estimate(model, model @ R.T + scale)
    assert rotation_error(T[:3, :3], R) < 1e-14
    np.testing.assert_allclose(T[:3, 3], scale, rtol=1e-14)


def test_coordinates_whose_differences_overflow_are_rejected():
    model = np.array([[-1, 0, 0], [1, 0, 0], [0, 1, 0.0]]) * 1.5e308
    with pytest.raises(InvalidInputError, match="too large"):
        estimators.get("dq").estimate(model, model)
