"""Bad input gets a clear error naming what is wrong, never a silent wrong answer."""

import numpy as np
import pytest

from rigidbench import estimators
from rigidbench.estimators import DegenerateInputError, InvalidInputError
from rigidbench.estimators.geometry import apply, homogeneous, random_rotations, rotation_error
from rigidbench.estimators.problem import MAX_BATCH_DIMENSIONS
from rigidbench.estimators.registry import as_estimator, bundled_names

# The compiled path and the numpy reference are held to the same tests (conftest.each_backend).
pytestmark = pytest.mark.usefixtures("each_backend")

dq = estimators.get("dq")


@pytest.fixture
def problem(rng):
    model = rng.uniform(-1, 1, (10, 3))
    T = homogeneous(random_rotations(rng), rng.uniform(-1, 1, 3))
    directions = rng.standard_normal((4, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    return dict(
        model_points=model,
        measured_points=apply(T, model),
        model_directions=directions,
        measured_directions=directions @ T[:3, :3].T,
    ), T


def test_errors_are_value_errors():
    assert issubclass(InvalidInputError, ValueError) and issubclass(DegenerateInputError, ValueError)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (
            lambda p: p.update(measured_points=np.where(np.arange(10)[:, None] == 3, np.nan, p["measured_points"])),
            "measured_points contain NaN or infinite values",
        ),
        (lambda p: p.update(model_directions=np.full((4, 3), np.inf)), "model_directions contain NaN"),
        (lambda p: p.update(measured_points=p["measured_points"][:9]), "10 model points but 9 measured points"),
        (lambda p: p.update(model_points=p["model_points"][:, :2]), r"shape \(..., count, 3\); got \(10, 2\)"),
        (lambda p: p.update(measured_directions=None), "together, or neither"),
        (lambda p: p.update(measured_directions=p["measured_directions"] * 2), "must be unit vectors"),
        (lambda p: p.update(point_weights=-np.ones(10)), "point_weights must not be negative"),
        (lambda p: p.update(point_weights=np.zeros(10)), "point_weights are all zero"),
        (lambda p: p.update(direction_weights=np.zeros(4)), "direction_weights are all zero"),
        (lambda p: p.update(point_weights=np.ones(3)), r"point_weights must have shape \(..., 10\)"),
        (lambda p: p.update(point_weights=np.ones((2, 10)), model_points=np.ones((3, 10, 3))), "do not broadcast"),
        (lambda p: p.update(model_points=p["model_points"] * 1j), "real numbers"),
        (lambda p: p.update(model_points=[[1, 2, 3], [1, 2]]), "could not be read as an array"),
    ],
)
def test_invalid_input(problem, change, message):
    inputs, _ = problem
    inputs = dict(inputs)
    change(inputs)
    inputs = {k: v for k, v in inputs.items() if v is not None}
    with pytest.raises(InvalidInputError, match=message):
        dq.estimate(**inputs)


def test_direction_weights_without_directions(problem):
    inputs, _ = problem
    with pytest.raises(InvalidInputError, match="direction_weights were given without directions"):
        dq.estimate(inputs["model_points"], inputs["measured_points"], direction_weights=np.ones(4))


def test_points_only_estimator_rejects_directions(problem):
    inputs, _ = problem
    points_only = as_estimator(
        lambda model_points, measured_points, **_: np.eye(4), "points-only", origin="test", reference="r", summary="s"
    )
    with pytest.raises(InvalidInputError, match="'points-only' takes points only"):
        points_only.estimate(**inputs)


@pytest.mark.parametrize(
    ("points", "message"),
    [
        (0, "no points"),
        (1, "fewer than three non-collinear points"),
        (2, "collinear"),
    ],
)
def test_too_few_points_without_directions(problem, points, message):
    inputs, _ = problem
    with pytest.raises(DegenerateInputError, match=message):
        dq.estimate(inputs["model_points"][:points], inputs["measured_points"][:points])


def test_directions_rescue_too_few_points(problem):
    # One point and two non-parallel directions determine the transform.
    inputs, T = problem
    one_point = dict(inputs, model_points=inputs["model_points"][:1], measured_points=inputs["measured_points"][:1])
    for name in ("dq", "arun-svd", "horn-quaternion", "horn-orthonormal", "faugeras-hebert"):
        np.testing.assert_allclose(estimators.get(name).estimate(**one_point), T, atol=1e-12)


def test_collinear_points_with_a_direction_along_the_line_stay_degenerate(rng):
    line = np.linspace(0, 1, 6)[:, None] * np.array([1.0, 0, 0])
    along = np.array([[1.0, 0, 0]])
    with pytest.raises(DegenerateInputError, match="no direction lies off their line"):
        dq.estimate(line, line + 1, model_directions=along, measured_directions=along)


def test_collinear_at_large_offset_is_still_degenerate():
    line = 1e6 + np.linspace(0, 10, 7)[:, None] * np.array([0.6, 0.8, 0.0])
    with pytest.raises(DegenerateInputError):
        dq.estimate(line, line + 3)


def test_separate_solve_needs_its_own_rotation_data(rng):
    # Collinear points plus one direction off the line determine the joint problem, not the separate one.
    line = np.linspace(-1, 1, 6)[:, None] * np.array([1.0, 0, 0])
    off_line = np.array([[0, 1.0, 0]])
    inputs = dict(model_points=line, measured_points=line + 1, model_directions=off_line, measured_directions=off_line)
    np.testing.assert_allclose(dq.estimate(**inputs)[:3, 3], [1, 1, 1], atol=1e-12)
    with pytest.raises(DegenerateInputError, match="separate solve needs"):
        estimators.get("faugeras-hebert").estimate(**inputs)


def test_unequal_weights_rejected_by_an_unweighted_estimator(problem):
    inputs, _ = problem
    unweighted = as_estimator(
        lambda model_points, measured_points, **_: np.eye(4),
        "unweighted",
        origin="t",
        reference="r",
        summary="s",
        supports_weights=False,
    )
    unweighted.estimate(inputs["model_points"], inputs["measured_points"], point_weights=np.full(10, 2.0))
    with pytest.raises(InvalidInputError, match="does not support unequal weights"):
        unweighted.estimate(inputs["model_points"], inputs["measured_points"], point_weights=np.arange(1.0, 11))


def test_batch_error_names_the_problem(rng):
    model = rng.uniform(-1, 1, (5, 2, 10, 3))
    weights = np.ones((5, 2, 10))
    weights[3, 1] = 0
    with pytest.raises(
        InvalidInputError, match=r"problem \(3, 1\) of a batch of shape \(5, 2\): point_weights are all zero"
    ):
        dq.estimate(model, model, point_weights=weights)


# --- masked features and weights (docs/design.md, Sec. 7) ---------------------------------------------------------

UNWEIGHTED = [n for n in bundled_names() if not estimators.get(n).supports_weights]
WEIGHTED = [n for n in bundled_names() if estimators.get(n).supports_weights]


def _outlier_problem(rng):
    """Noise-free pairs but for an outlier at index 3, and unequal weights."""
    model = rng.uniform(-1, 1, (12, 3))
    T = homogeneous(random_rotations(rng), rng.uniform(-1, 1, 3))
    measured = apply(T, model)
    measured[3] += 50.0
    return model, measured, rng.uniform(0.1, 5, 12), T


def _masked_row(array, row: int):
    """`array` with the first entry of one row (a point's coordinate, or a weight) masked."""
    mask = np.zeros(array.shape, bool)
    mask.reshape(len(array), -1)[row, 0] = True
    return np.ma.masked_array(array, mask)


def test_peers_are_unweighted_where_their_libraries_are():
    # open3d's TransformationEstimationPointToPoint and evo's umeyama_alignment take no weights.
    assert {"open3d-umeyama", "evo-umeyama"} <= set(UNWEIGHTED)


@pytest.mark.parametrize("name", UNWEIGHTED)
def test_without_weights_the_features_kept_keep_their_weights_and_unequal_ones_are_refused(rng, name):
    model, measured, weights, _ = _outlier_problem(rng)
    for inputs in (
        {"measured_points": _masked_row(measured, 3), "point_weights": weights},
        {"measured_points": measured, "point_weights": _masked_row(weights, 3)},
    ):
        with pytest.raises(InvalidInputError, match=r"does not support unequal weights.*once the masked features"):
            estimators.get(name).estimate(model, **inputs)
    zero = np.r_[0.0, np.ones(11)]  # an explicit zero weight is a weight, not a mask
    with pytest.raises(InvalidInputError, match="does not support unequal weights"):
        estimators.get(name).estimate(model, _masked_row(measured, 3), point_weights=zero)


@pytest.mark.parametrize("name", UNWEIGHTED)
def test_without_weights_a_masked_coordinate_or_weight_drops_its_feature(rng, name):
    model, measured, _, T = _outlier_problem(rng)
    equal = np.where(np.arange(12) == 3, 7.0, 2.0)  # equal once the outlier is left out
    for inputs in (
        {"measured_points": _masked_row(measured, 3)},
        {"measured_points": _masked_row(measured, 3), "point_weights": equal},
        {"measured_points": measured, "point_weights": _masked_row(equal, 3)},
        {"measured_points": measured, "point_weights": _masked_row(np.ones(12), 3)},
    ):
        assert rotation_error(estimators.get(name).estimate(model, **inputs)[:3, :3], T[:3, :3]) < 1e-12


@pytest.mark.parametrize("name", UNWEIGHTED)
def test_without_weights_a_batch_with_a_mask_but_nothing_masked_is_solved(rng, name):
    model, measured, _, T = _outlier_problem(rng)
    measured[3] = apply(T, model[3])
    batch = np.stack([model, model]), np.stack([measured, measured])
    answer = estimators.get(name).estimate(batch[0], np.ma.masked_array(batch[1], False))
    assert rotation_error(answer[:, :3, :3], T[:3, :3]).max() < 1e-12
    with pytest.raises(InvalidInputError, match="cannot leave out masked features within a batch"):
        estimators.get(name).estimate(batch[0], _masked_row(batch[1], 1))


@pytest.mark.parametrize("name", WEIGHTED)
def test_with_weights_a_masked_feature_gets_weight_zero_and_the_others_keep_theirs(rng, name):
    estimator = estimators.get(name)
    model, measured, weights, _ = _outlier_problem(rng)
    measured = measured + 0.05 * rng.standard_normal(measured.shape)  # so that the weights matter
    kept = np.arange(12) != 3
    reference = estimator.estimate(model[kept], measured[kept], point_weights=weights[kept])
    for inputs in (
        {"measured_points": _masked_row(measured, 3), "point_weights": weights},
        {"measured_points": measured, "point_weights": _masked_row(weights, 3)},
    ):
        T = estimator.estimate(model, **inputs)
        assert rotation_error(T[:3, :3], reference[:3, :3]) < 1e-12
        extent = np.abs(model).max() + np.abs(measured[kept]).max()  # the rotation's error moves t by as much
        np.testing.assert_allclose(T[:3, 3], reference[:3, 3], rtol=0, atol=1e-12 * extent)


def test_batches_of_up_to_31_dimensions_and_a_clear_error_beyond(rng):
    limit = MAX_BATCH_DIMENSIONS
    model = rng.uniform(-1, 1, (2, 10, 3))
    measured = model @ np.swapaxes(random_rotations(rng, (2,)), -1, -2) + 0.01 * rng.standard_normal(model.shape)
    weights = rng.uniform(0.5, 2, (2, 10))
    mask = np.zeros(model.shape, bool)
    mask[1, 4, 2] = True  # masks and weights are broadcast with one dimension more than the batch
    flat = dq.estimate(model, np.ma.masked_array(measured, mask), point_weights=weights)
    deep = (1,) * (limit - 1) + (2,)
    at_limit = dq.estimate(
        model.reshape(*deep, 10, 3),
        np.ma.masked_array(measured, mask).reshape(*deep, 10, 3),
        point_weights=weights.reshape(*deep, 10),
    )
    np.testing.assert_array_equal(at_limit.reshape(2, 4, 4), flat)
    for dimensions in (limit + 1, limit + 2, 60):  # numpy's own limit is 32, arrays' 64
        shape = (*(1,) * (dimensions - 1), 2, 10, 3)
        message = rf"model_points has {dimensions} batch dimensions; at most {limit} are supported"
        with pytest.raises(InvalidInputError, match=message):
            dq.estimate(model.reshape(shape), measured.reshape(shape))
    with pytest.raises(InvalidInputError, match=rf"point_weights has {limit + 1} batch dimensions"):
        dq.estimate(model[0], measured[0], point_weights=np.ones((*(1,) * (limit + 1), 10)))
