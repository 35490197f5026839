"""The dual-quaternion algebra against its definitions, Table 2 of the paper and scipy's RigidTransform."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from rounding import EPS
from scipy.spatial.transform import RigidTransform, Rotation

from rigidbench.estimators import InvalidInputError, dualquat
from rigidbench.estimators.geometry import homogeneous, random_rotations, rotation_about


def _random_quaternions(rng, n):
    q = rng.standard_normal((n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


def _transforms_with_half_turns(rng, n):
    """Random transforms, a third of them exact 180-degree rotations (r4 = 0)."""
    R = random_rotations(rng, (n,))
    for i in range(0, n, 3):
        R[i] = rotation_about(rng.standard_normal(3), np.pi)
    R[1] = np.diag([1.0, -1, -1])  # half turn about x: r4 = 0 exactly
    return homogeneous(R, rng.uniform(-10, 10, (n, 3)))


def test_K_is_the_cross_product(rng):
    a, b = rng.standard_normal((2, 50, 3))
    # Each component is a difference of two products, rounded differently by the two routes: at most 4 eps |a||b|.
    bound = 4 * EPS * np.linalg.norm(a, axis=-1) * np.linalg.norm(b, axis=-1)
    assert (np.abs((dualquat.K(a) @ b[..., None])[..., 0] - np.cross(a, b)).max(axis=-1) <= bound).all()


def test_Q_and_W_are_left_and_right_products(rng):
    # Q(a) b = a * b and W(a) b = b * a, with the product taken from scipy's rotation composition.
    a, b = _random_quaternions(rng, 40), _random_quaternions(rng, 40)
    ab = (Rotation.from_quat(a) * Rotation.from_quat(b)).as_quat()
    qa_b = (dualquat.Q(a) @ b[..., None])[..., 0]
    wb_a = (dualquat.W(b) @ a[..., None])[..., 0]
    sign = np.sign(np.sum(qa_b * ab, axis=1, keepdims=True))
    # Unit quaternions: each component is a sum of four products of terms at most 1, so each route rounds by at
    # most 4 eps and scipy's by about as much; 1e-14 is 45 eps.
    np.testing.assert_allclose(qa_b, sign * ab, atol=1e-14)
    np.testing.assert_allclose(wb_a, qa_b, atol=1e-14)


def test_table_2_identities(rng):
    # Entries are sums of four products of terms up to |a||b| (at most about 30 here): rounding of at most
    # 8 eps |a||b| = 5e-14 per product of matrices, so 1e-12 leaves a factor of 20 for the second product.
    a, b = rng.standard_normal((2, 30, 4))
    Qa, Wa, Qb, Wb = dualquat.Q(a), dualquat.W(a), dualquat.Q(b), dualquat.W(b)
    aa = np.sum(a * a, axis=1)[:, None, None] * np.eye(4)
    T = lambda m: np.swapaxes(m, -1, -2)  # noqa: E731
    np.testing.assert_allclose(T(Qa) @ Qa, aa, atol=1e-12)
    np.testing.assert_allclose(Qa @ T(Qa), aa, atol=1e-12)
    np.testing.assert_allclose(T(Wa) @ Wa, aa, atol=1e-12)
    np.testing.assert_allclose((Qa @ b[..., None])[..., 0], (Wb @ a[..., None])[..., 0], atol=1e-12)
    e = np.array([0, 0, 0, 1.0])
    np.testing.assert_allclose((T(Qa) @ a[..., None])[..., 0], np.sum(a * a, 1)[:, None] * e, atol=1e-12)
    np.testing.assert_allclose((T(Wa) @ a[..., None])[..., 0], np.sum(a * a, 1)[:, None] * e, atol=1e-12)
    np.testing.assert_allclose(dualquat.Q((Qa @ b[..., None])[..., 0]), Qa @ Qb, atol=1e-12)
    np.testing.assert_allclose(dualquat.W((Wa @ b[..., None])[..., 0]), Wa @ Wb, atol=1e-12)
    np.testing.assert_allclose(Qa @ T(Wb), T(Wb) @ Qa, atol=1e-12)


def test_rotation_matrix_is_eq_18(rng):
    r = _random_quaternions(rng, 25)
    # Unit quaternions: every entry of R is a sum of at most four products of terms <= 1, so 8 eps per route.
    np.testing.assert_allclose(
        dualquat.rotation_matrix(r), (np.swapaxes(dualquat.W(r), -1, -2) @ dualquat.Q(r))[:, :3, :3], atol=1e-14
    )
    np.testing.assert_allclose(dualquat.rotation_matrix(r), Rotation.from_quat(r).as_matrix(), atol=1e-14)


def test_product_sum_is_the_sum_of_products(rng):
    a, b = rng.standard_normal((2, 7, 3))
    w = rng.uniform(0, 2, 7)
    direct = sum(w[i] * dualquat.Q(dualquat.pure(a[i])).T @ dualquat.W(dualquat.pure(b[i])) for i in range(7))
    M = (a * w[:, None]).T @ b
    np.testing.assert_allclose(dualquat.product_sum(M), direct, atol=1e-13)


def test_from_transform_matches_scipy_dual_quaternions(rng):
    # scipy stores [real, dual] scalar-last with dual = (1/2) t * real: the paper's s = W(r) t (eq. 25).
    T = _transforms_with_half_turns(rng, 60)
    r, s = dualquat.from_transform(T)
    expected = RigidTransform.from_matrix(T).as_dual_quat()
    sign = np.where(np.sum(expected[:, :4] * r, axis=1) < 0, -1.0, 1.0)[:, None]
    np.testing.assert_allclose(r, sign * expected[:, :4], atol=1e-12)
    np.testing.assert_allclose(s, sign * expected[:, 4:], atol=1e-11)
    assert (r[:, 3] >= 0).all()
    np.testing.assert_allclose(np.sum(r * s, axis=1), 0, atol=1e-12)  # eq. 14


def test_to_transform_matches_scipy_and_round_trips(rng):
    T = _transforms_with_half_turns(rng, 60)
    dual_quat = RigidTransform.from_matrix(T).as_dual_quat()
    np.testing.assert_allclose(dualquat.to_transform(dual_quat[:, :4], dual_quat[:, 4:]), T, atol=1e-12)
    np.testing.assert_allclose(dualquat.to_transform(*dualquat.from_transform(T)), T, atol=1e-12)


def test_half_turn_about_each_axis_is_eq_23_24():
    for axis in np.eye(3):
        T = homogeneous(rotation_about(axis, np.pi), [1.0, 2.0, 3.0])
        r, _ = dualquat.from_transform(T)
        assert r[3] == pytest.approx(0, abs=1e-15)
        np.testing.assert_allclose(np.abs(r[:3]), axis, atol=1e-15)


def test_screw_reconstructs_the_motion(rng):
    # Translating d along n and rotating theta about the line (n, p) reproduces T (eqs. 61-64).
    T = _transforms_with_half_turns(rng, 40)
    n, theta, d, p = dualquat.screw(*dualquat.from_transform(T))
    for i in range(40):
        R = rotation_about(n[i], theta[i])
        np.testing.assert_allclose(R, T[i, :3, :3], atol=1e-11)
        np.testing.assert_allclose((np.eye(3) - R) @ p[i] + d[i] * n[i], T[i, :3, 3], atol=1e-9)
    np.testing.assert_allclose(d, np.sum(n * T[:, :3, 3], axis=1), atol=1e-10)  # d = n . t
    np.testing.assert_allclose(np.sum(n * p, axis=1), 0, atol=1e-9)  # p perpendicular to n
    assert ((theta >= 0) & (theta <= np.pi + 1e-12)).all()


def test_screw_of_pure_translation_and_identity():
    r = np.array([0, 0, 0, 1.0])
    s = dualquat.from_transform(homogeneous(np.eye(3), [0, 3.0, 4.0]))[1]
    n, theta, d, p = dualquat.screw(r, s)
    np.testing.assert_allclose(n, [0, 0.6, 0.8])
    assert (theta, d) == (0.0, pytest.approx(5.0))
    np.testing.assert_array_equal(p, 0)
    n, theta, d, p = dualquat.screw(r, np.zeros(4))
    np.testing.assert_array_equal(n, [0, 0, 1])
    assert (theta, d) == (0.0, 0.0)


def test_dual_quaternion_functions_are_batched(rng):
    T = _transforms_with_half_turns(rng, 12).reshape(3, 4, 4, 4)
    r, s = dualquat.from_transform(T)
    assert r.shape == s.shape == (3, 4, 4)
    n, theta, d, p = dualquat.screw(r, s)
    assert n.shape == p.shape == (3, 4, 3) and theta.shape == d.shape == (3, 4)
    np.testing.assert_allclose(dualquat.to_transform(r, s), T, atol=1e-12)


def test_rejects_invalid_dual_quaternions_and_transforms():
    with pytest.raises(InvalidInputError, match=r"eq\. 13"):
        dualquat.to_transform([0, 0, 0, 2.0], np.zeros(4))
    with pytest.raises(InvalidInputError, match=r"eq\. 14"):
        dualquat.to_transform([0, 0, 0, 1.0], [0, 0, 0, 1.0])
    with pytest.raises(InvalidInputError, match="proper rotation"):
        dualquat.from_transform(np.diag([1.0, 1, -1, 1]))
    with pytest.raises(InvalidInputError, match=r"\(1,\)"):
        dualquat.from_transform(np.stack([np.eye(4), np.diag([2.0, 1, 1, 1])]))


@given(
    st.lists(st.floats(-1, 1), min_size=4, max_size=4).filter(lambda v: np.linalg.norm(v) > 1e-3),
    st.lists(st.floats(-100, 100), min_size=3, max_size=3),
)
def test_round_trip_property(quaternion, translation):
    r = np.array(quaternion) / np.linalg.norm(quaternion)
    T = homogeneous(dualquat.rotation_matrix(r), np.array(translation))
    np.testing.assert_allclose(dualquat.to_transform(*dualquat.from_transform(T)), T, atol=1e-11)
