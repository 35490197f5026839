"""The built-in estimators agree with each other, with open3d and with scipy, wherever the optimum is unique."""

import numpy as np
import open3d as o3d
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from rigidbench import estimators
from rigidbench.estimators.geometry import apply, random_rotations
from rigidbench.estimators.registry import builtin_names

# The compiled path and the numpy reference are held to the same tests (conftest.each_backend).
pytestmark = pytest.mark.usefixtures("each_backend")

BUILT_INS = builtin_names()
JOINT = ["arun-svd", "dq", "horn-orthonormal", "horn-quaternion"]
AGREE = 1e-12


def _noisy_problem(rng, n=25, n_directions=0, noise=0.2, batch=()):
    R, t = random_rotations(rng, batch), rng.uniform(-3, 3, (*batch, 3))
    model = rng.uniform(-2, 2, (*batch, n, 3))
    measured = model @ np.swapaxes(R, -1, -2) + t[..., None, :] + noise * rng.standard_normal(model.shape)
    inputs = dict(model_points=model, measured_points=measured, point_weights=rng.uniform(0.1, 2, (*batch, n)))
    if n_directions:
        d = rng.standard_normal((*batch, n_directions, 3))
        d /= np.linalg.norm(d, axis=-1, keepdims=True)
        m = d @ np.swapaxes(R, -1, -2) + noise * rng.standard_normal(d.shape)
        inputs |= dict(
            model_directions=d,
            measured_directions=m / np.linalg.norm(m, axis=-1, keepdims=True),
            direction_weights=rng.uniform(0.1, 2, (*batch, n_directions)),
        )
    return inputs


def _scaled_difference(T, reference):
    return np.abs(T - reference).max() / max(1.0, np.abs(reference[..., :3, 3]).max())


def test_all_built_ins_are_registered():
    assert set(BUILT_INS) <= set(estimators.names())


def test_built_ins_agree_on_points_only(rng):
    inputs = _noisy_problem(rng, batch=(200,))
    reference = estimators.get("arun-svd").estimate(**inputs)
    for name in BUILT_INS:
        assert _scaled_difference(estimators.get(name).estimate(**inputs), reference) < AGREE, name


def test_joint_estimators_agree_with_directions_mixed(rng):
    inputs = _noisy_problem(rng, n=6, n_directions=6, noise=0.3, batch=(200,))
    reference = estimators.get("arun-svd").estimate(**inputs)
    for name in JOINT:
        assert _scaled_difference(estimators.get(name).estimate(**inputs), reference) < AGREE, name


def test_separate_solve_differs_once_directions_are_noisy(rng):
    # Faugeras-Hebert is not the joint minimiser: on noisy mixed data it gives another answer.
    inputs = _noisy_problem(rng, n=6, n_directions=6, noise=0.3)
    joint = estimators.get("dq").estimate(**inputs)
    separate = estimators.get("faugeras-hebert").estimate(**inputs)
    assert np.abs(joint - separate).max() > 1e-4


@pytest.mark.parametrize("name", BUILT_INS)
def test_agrees_with_open3d_point_to_point(rng, name):
    # open3d's Umeyama fit, called once per problem with identity correspondences and no weights.
    inputs = _noisy_problem(rng, n=40)
    del inputs["point_weights"]
    source = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(inputs["model_points"]))
    target = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(inputs["measured_points"]))
    pairs = o3d.utility.Vector2iVector(np.repeat(np.arange(40)[:, None], 2, axis=1))
    expected = o3d.pipelines.registration.TransformationEstimationPointToPoint().compute_transformation(
        source, target, pairs
    )
    assert _scaled_difference(estimators.get(name).estimate(**inputs), expected) < 1e-10


@pytest.mark.parametrize("name", BUILT_INS)
def test_agrees_with_scipy_weighted_align_vectors(rng, name):
    inputs = _noisy_problem(rng, n=30)
    w = inputs["point_weights"]
    model_centroid = w @ inputs["model_points"] / w.sum()
    measured_centroid = w @ inputs["measured_points"] / w.sum()
    rotation, _ = Rotation.align_vectors(
        inputs["measured_points"] - measured_centroid, inputs["model_points"] - model_centroid, weights=w
    )
    R = rotation.as_matrix()
    T = estimators.get(name).estimate(**inputs)
    np.testing.assert_allclose(T[:3, :3], R, atol=1e-10)
    np.testing.assert_allclose(T[:3, 3], measured_centroid - R @ model_centroid, atol=1e-10)


coordinates = st.floats(-100, 100, allow_nan=False, width=64)


@given(st.integers(3, 40), st.integers(0, 2**32 - 1), st.floats(0, 1.0))
def test_property_joint_estimators_agree_and_fit_noise_free(n, seed, noise):
    rng = np.random.default_rng(seed)
    inputs = _noisy_problem(rng, n=n, noise=noise)
    reference = estimators.get("arun-svd").estimate(**inputs)
    for name in BUILT_INS:
        T = estimators.get(name).estimate(**inputs)
        assert _scaled_difference(T, reference) < 1e-9, name
        np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-12)
        assert np.linalg.det(T[:3, :3]) > 0


@given(
    st.lists(st.tuples(coordinates, coordinates, coordinates), min_size=3, max_size=30, unique=True),
    st.integers(0, 2**32 - 1),
)
def test_property_arbitrary_point_sets_either_fit_or_are_rejected(points, seed):
    # Any well-formed point set is either fitted exactly (noise-free) or rejected as degenerate, never wrong.
    rng = np.random.default_rng(seed)
    model = np.array(points)
    R, t = random_rotations(rng), rng.uniform(-10, 10, 3)
    measured = apply(np.block([[R, t[:, None]], [np.zeros((1, 3)), np.ones((1, 1))]]), model)
    for name in BUILT_INS:
        try:
            T = estimators.get(name).estimate(model, measured)
        except estimators.DegenerateInputError:
            continue
        np.testing.assert_allclose(apply(T, model), measured, atol=1e-6 * (1 + np.abs(model).max()))


@pytest.mark.parametrize("peer", ["open3d-umeyama", "scipy-kabsch", "evo-umeyama"])
def test_peers_agree_with_the_built_ins(rng, peer):
    inputs = _noisy_problem(rng, n=20, batch=(30,))
    del inputs["point_weights"]
    reference = estimators.get("arun-svd").estimate(**inputs)
    assert _scaled_difference(estimators.get(peer).estimate(**inputs), reference) < 1e-10


def test_scipy_peer_agrees_with_directions_mixed(rng):
    inputs = _noisy_problem(rng, n=6, n_directions=6, noise=0.3, batch=(20,))
    reference = estimators.get("dq").estimate(**inputs)
    assert _scaled_difference(estimators.get("scipy-kabsch").estimate(**inputs), reference) < 1e-10
