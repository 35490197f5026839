"""No silent wrong answer at any scale: extreme weights and coordinates, non-unique optima, masks, the opt-in."""

import warnings

import numpy as np
import pytest

from rigidbench import estimators
from rigidbench.estimators import DegenerateInputError, IllConditionedWarning, InvalidInputError, dualquat
from rigidbench.estimators.conditioning import MAX_IMPRECISION
from rigidbench.estimators.geometry import apply, homogeneous, random_rotations, rotation_about, rotation_error
from rigidbench.estimators.registry import bundled_names

# The compiled path and the numpy reference are held to the same tests (conftest.each_backend).
pytestmark = pytest.mark.usefixtures("each_backend")

NAMES = bundled_names()


def _sweep(seed: int, count: int):
    """Noise-free problems with log-uniform scales of coordinates (1e-100..1e100) and weights (1e-200..1e200),
    half of them with one pair outweighing the rest by up to 1e200, and a quarter nearly collinear."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        n = int(rng.integers(3, 12))
        model = rng.uniform(-1, 1, (n, 3))
        if rng.random() < 0.25:
            model[:, 1:] *= 10.0 ** rng.uniform(-8, -1)
        scale = 10.0 ** rng.uniform(-100, 100)
        R, t = random_rotations(rng), rng.uniform(-1, 1, 3)
        weights = np.full(n, 10.0 ** rng.uniform(-200, 200)) * rng.uniform(0.5, 2, n)
        if rng.random() < 0.5:
            heavy = np.log10(weights.max()) + rng.uniform(0, 200)
            weights[rng.integers(n)] = 10.0 ** min(heavy, 307.0)
        yield model * scale, apply(homogeneous(R, t), model) * scale, weights, R


@pytest.mark.parametrize("name", NAMES)
def test_a_sweep_of_extreme_scales_never_returns_a_wrong_rotation(name):
    estimator = estimators.get(name)
    returned = 0
    for model, measured, weights, R in _sweep(20261214, 1000):
        inputs = {"point_weights": weights} if estimator.supports_weights else {}
        try:
            T = estimator.estimate(model, measured, **inputs)
        except (InvalidInputError, DegenerateInputError):
            continue  # anything else escaping fails the test
        returned += 1
        error = float(rotation_error(T[:3, :3], R))
        assert np.isfinite(T).all() and error <= MAX_IMPRECISION, f"rotation off by {error:.3g} rad"
    assert returned >= 500, f"only {returned} of 1000 solved: refusing everything is not an answer"


def test_masked_arrays_in_a_batch_exclude_each_problems_own_features(rng):
    model = rng.uniform(-1, 1, (4, 10, 3))
    R = random_rotations(rng, (4,))
    measured = model @ np.swapaxes(R, -1, -2)
    measured[np.arange(4), np.arange(4)] += 50.0  # one outlier per problem, each at another index
    mask = np.zeros(measured.shape, bool)
    mask[np.arange(4), np.arange(4), 0] = True
    T = estimators.get("dq").estimate(model, np.ma.array(measured, mask=mask))
    assert rotation_error(T[:, :3, :3], R).max() < 1e-12


def test_masked_weights_and_directions(rng):
    model = rng.uniform(-1, 1, (8, 3))
    R = random_rotations(rng)
    weights = np.ma.array(np.ones(8), mask=np.eye(8, dtype=bool)[2])
    measured = model @ R.T
    measured[2] += 10.0
    T = estimators.get("arun-svd").estimate(model, measured, point_weights=weights)
    assert rotation_error(T[:3, :3], R) < 1e-12
    directions = np.eye(3)
    measured_directions = np.ma.array(np.vstack([directions[:2] @ R.T, [0.0, 0, 5]]), mask=[[0] * 3, [0] * 3, [1] * 3])
    T = estimators.get("dq").estimate(
        model, model @ R.T, model_directions=directions, measured_directions=measured_directions
    )
    assert rotation_error(T[:3, :3], R) < 1e-12  # the masked direction is not even checked for unit length


def test_every_feature_masked_is_an_error(rng):
    model = rng.uniform(-1, 1, (5, 3))
    with pytest.raises(InvalidInputError, match="all zero or masked"):
        estimators.get("dq").estimate(model, np.ma.array(model, mask=True))


def test_an_estimator_without_weights_drops_masked_features_or_says_it_cannot(rng):
    model = rng.uniform(-1, 1, (8, 3))
    R = random_rotations(rng)
    measured = model @ R.T
    measured[0] += 100.0
    mask = np.zeros((8, 3), bool)
    mask[0] = True
    T = estimators.get("open3d-umeyama").estimate(model, np.ma.array(measured, mask=mask))
    assert rotation_error(T[:3, :3], R) < 1e-12
    with pytest.raises(InvalidInputError, match="cannot leave out masked features within a batch"):
        estimators.get("open3d-umeyama").estimate(model[None], np.ma.array(measured, mask=mask)[None])


def _lopsided(rng):
    a = random_rotations(rng, (2,))[:, 0]
    model = np.vstack([3 * a[0], 4 * a[1], np.zeros(3)])
    return {"model_points": model, "measured_points": model @ random_rotations(rng).T, "point_weights": [1e10, 1, 1e10]}


def test_ill_conditioned_problems_need_the_opt_in(rng):
    inputs = _lopsided(rng)
    with pytest.raises(
        DegenerateInputError, match=r"weights concentrate on nearly collinear points.*on_degenerate='warn'"
    ):
        estimators.get("dq").estimate(**inputs)
    with pytest.warns(IllConditionedWarning, match=r"the data fix the rotation only to about \d"):
        T = estimators.get("dq").estimate(**inputs, on_degenerate="warn")
    assert np.isfinite(T).all()
    with pytest.raises(InvalidInputError, match="on_degenerate must be 'raise' or 'warn'"):
        estimators.get("dq").estimate(**inputs, on_degenerate="ignore")


def test_the_opt_in_does_not_accept_a_non_unique_optimum():
    model = np.vstack([np.eye(3), -np.eye(3)])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(DegenerateInputError, match="not unique"):
            estimators.get("dq").estimate(model, model * [1, 1, -1], on_degenerate="warn")


def test_the_opt_in_warns_once_for_a_batch_and_counts(rng):
    good = {k: np.asarray(v) for k, v in _lopsided(rng).items()}
    batch = {k: np.stack([v, v]) for k, v in good.items()}
    batch["point_weights"][0] = 1.0  # the first problem is well conditioned
    with pytest.warns(IllConditionedWarning, match="1 of 2 problems") as record:
        estimators.get("horn-quaternion").estimate(**batch, on_degenerate="warn")
    assert len(record) == 1


@pytest.mark.parametrize("name", ["dq", "arun-svd", "horn-orthonormal"])
def test_planar_two_vector_case_is_exact(rng, name):
    # scipy's well-conditioned planar case: two orthogonal vectors and the origin.
    R = random_rotations(rng)
    model = np.array([[1.0, 0, 0], [0, 1, 0], [0, 0, 0]])
    T = estimators.get(name).estimate(model, model @ R.T)
    assert rotation_error(T[:3, :3], R) < 1e-14


def test_horn_orthonormal_is_as_exact_as_svd_near_a_line(rng):
    worst = {"arun-svd": 0.0, "horn-orthonormal": 0.0}
    for _ in range(100):
        line = rng.standard_normal(3)
        line /= np.linalg.norm(line)
        off = rng.uniform(-1, 1, (10, 3))
        model = rng.uniform(-1, 1, (10, 1)) * line + 0.01 * (off - (off @ line)[:, None] * line)
        R = random_rotations(rng)
        for name in worst:
            T = estimators.get(name).estimate(model, model @ R.T)
            worst[name] = max(worst[name], float(rotation_error(T[:3, :3], R)))
    assert worst["horn-orthonormal"] <= 10 * worst["arun-svd"] + 1e-14, worst


def test_a_dual_quaternion_printed_to_eight_decimals():
    r, s = np.array([0.70710678, 0, 0, 0.70710678]), np.array([0, 0.35355339, 0.35355339, 0])
    with pytest.raises(InvalidInputError, match=r"\|r\| = 1"):
        dualquat.to_transform(r, s)
    T = dualquat.to_transform(r, s, normalize=True)
    np.testing.assert_allclose(T, homogeneous(rotation_about([1, 0, 0], np.pi / 2), [0, 0, 1]), atol=1e-7)
    R = np.round(rotation_about([1, 2, 3], 0.7), 6)
    with pytest.raises(InvalidInputError, match="proper rotation"):
        dualquat.from_transform(homogeneous(R, [1, 2, 3]) + np.diag([0.01, 0, 0, 0]))
    r, _ = dualquat.from_transform(homogeneous(R, [1, 2, 3]), normalize=True)
    assert abs(np.linalg.norm(r) - 1) < 1e-15
    with pytest.raises(InvalidInputError, match="non-zero"):
        dualquat.normalized(np.zeros(4), np.zeros(4))


def test_a_weightless_far_point_neither_sets_the_scale_nor_overflows(rng):
    model = rng.uniform(-1, 1, (8, 3))
    R = random_rotations(rng)
    measured = model @ R.T
    model[3] = measured[3] = 1e300  # weight zero: it must not make the others' squares underflow
    weights = np.ones(8)
    weights[3] = 0.0
    T = estimators.get("dq").estimate(model, measured, point_weights=weights)
    assert rotation_error(T[:3, :3], R) < 1e-14
    model[3, 0] = np.nan  # but a NaN is an error even without weight: mask it instead
    with pytest.raises(InvalidInputError, match="NaN"):
        estimators.get("dq").estimate(model, measured, point_weights=weights)
