"""The precision the gate states is a bound the answers keep, and not orders of magnitude above it where the sums'
rounding is small: long beams of millions of points, lines thin along an axis (estimators/conditioning.py).

The data are exact: integer coordinates and a rotation with a rational matrix M / N (from an integer quaternion),
so that the measured points R p + t are computed without rounding and the true transform is the exact optimum.
"""

import warnings

import numpy as np
import pytest
from rounding import EPS, rotation_condition

from rigidbench import estimators
from rigidbench.estimators import DegenerateInputError, IllConditionedWarning
from rigidbench.estimators.conditioning import MAX_IMPRECISION, assess_problem, summation_depth
from rigidbench.estimators.geometry import random_rotations, rotation_error
from rigidbench.estimators.moments import CHUNK
from rigidbench.estimators.registry import builtin_names

pytestmark = pytest.mark.usefixtures("each_backend")


def _rational_rotation(q) -> tuple[np.ndarray, int]:
    """(M, N) with R = M / N the rotation of the integer quaternion q = (x, y, z, w), M integer."""
    x, y, z, w = (int(v) for v in q)
    M = np.array(
        [
            [w * w + x * x - y * y - z * z, 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), w * w - x * x + y * y - z * z, 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), w * w - x * x - y * y + z * z],
        ]
    )
    return M, x * x + y * y + z * z + w * w


def _exact_pair(points: np.ndarray, q=(1, 2, 3, 4), t=(7, -8, 13)):
    """(model, measured, R) with measured = R model + t exactly: model = N P, measured = M P + t."""
    M, N = _rational_rotation(q)
    points = np.asarray(points, dtype=np.int64)
    model, measured = N * points, points @ M.T + np.asarray(t)
    assert np.abs(measured).max() < 2**53 and np.abs(model).max() < 2**53  # every value is an exact double
    return model.astype(float), measured.astype(float), M / N


def _box(rng: np.random.Generator, n: int, sides, tilt=None) -> np.ndarray:
    """n integer points in a box of the given integer sides, optionally turned by a rational rotation (exactly)."""
    half = np.asarray(sides) // 2
    points = rng.integers(-half, half + 1, (n, 3))
    if tilt is None:
        return points
    M, _ = _rational_rotation(tilt)
    return points @ M.T


def _error_and_precision(model, measured, R, **options) -> tuple[float, float]:
    T = estimators.get("dq").estimate(model, measured, **options)
    problem = estimators.validate(model, measured, supports_directions=False, supports_weights=True)
    return float(rotation_error(T[:3, :3], R)), float(assess_problem(problem).precision)


def test_a_beam_of_a_million_points_is_accepted(rng):
    # 100:1:1, noise-free: the rounding of H grows with the chunk structure of its sums, not with n.
    model, measured, R = _exact_pair(_box(rng, 10**6, (100_000, 1000, 1000)))
    error, precision = _error_and_precision(model, measured, R)
    assert error <= precision <= MAX_IMPRECISION


def test_a_line_thin_along_an_axis_is_accepted(rng):
    # 1000 points 1e-4 thick: its small singular values come from small coordinates, with small rounding.
    model, measured, R = _exact_pair(_box(rng, 1000, (1_000_000, 100, 100)))
    error, precision = _error_and_precision(model, measured, R)
    assert error <= precision <= MAX_IMPRECISION


@pytest.mark.parametrize("count", [10**3, 10**4, 10**5, 10**6, 10**7])
def test_the_stated_precision_does_not_grow_with_the_number_of_points(rng, count):
    # The same beam at every size. The stated precision is at most (summation depth + 8) eps kappa, kappa = s1 /
    # (s2 + s3), times the constants of the bound (the centring about a reference point, a lower bound on the gap
    # where that settles it: 100 covers them); the depth is at most CHUNK plus the chunks, 6,538 at 1e7 points,
    # where a bound growing with n would be 10,000,008.
    model, measured, R = _exact_pair(_box(rng, count, (100_000, 1000, 1000)))
    error, precision = _error_and_precision(model, measured, R)
    kappa = float(rotation_condition(model, measured))
    assert error <= precision <= MAX_IMPRECISION
    assert precision <= 100 * (summation_depth(count) + 8) * EPS * kappa
    assert summation_depth(count) <= CHUNK + count // CHUNK


def test_the_stated_precision_bounds_every_answer(rng):
    # Thin lines and slabs, along the axes and turned, 10 to 5000 points, 1e-1 to 1e-7 thick: whatever the gate
    # says, accepted or warned, the answer is at least that close to the exact optimum (the true transform).
    checked = warned = 0
    for _ in range(300):
        n = int(rng.integers(10, 5000))
        thickness = 10.0 ** rng.uniform(-7, -1)
        length = 10**6
        slab = min(length, length * thickness * rng.choice([1, 1e3]))  # a line, or a thin slab
        sides = (length, max(2, int(length * thickness)), max(2, int(slab)))
        tilt = None if rng.random() < 0.5 else rng.integers(-5, 6, 4)
        if tilt is not None and not tilt.any():
            tilt = None
        model, measured, R = _exact_pair(_box(rng, n, sides, tilt))
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                error, precision = _error_and_precision(model, measured, R, on_degenerate="warn")
        except DegenerateInputError:
            continue  # no unique optimum to rounding
        warned += any(issubclass(w.category, IllConditionedWarning) for w in caught)
        checked += 1
        assert error <= precision, (
            f"{n} points {thickness:.2g} thick (tilt {tilt}): off by {error:.3g} > {precision:.3g}"
        )
        assert (precision > MAX_IMPRECISION) == any(issubclass(w.category, IllConditionedWarning) for w in caught)
    assert checked >= 200 and 20 <= warned <= checked - 20, (checked, warned)


@pytest.mark.parametrize(
    ("what", "sides", "message"),
    [
        ("exactly collinear", (1_000_000, 0, 0), "collinear or coincident"),
        ("a line 1e-9 thick", (1_000_000_000, 2, 2), "collinear or coincident"),
        ("a line 1e-5 thick, which the solve's own rounding leaves imprecise", (20_000_000, 200, 200), "barely"),
    ],
)
def test_genuinely_degenerate_beams_are_still_refused(rng, what, sides, message):
    model, measured, _ = _exact_pair(_box(rng, 10**5, sides))
    with pytest.raises(DegenerateInputError, match=message):
        estimators.get("dq").estimate(model, measured)


def _mixed_fuzz(seed: int, count: int):
    """Noise-free points and directions: points in a box or nearly collinear (1e-8..1 off a line, which may be
    along an axis), directions nearly parallel (1e-9..1 apart, about a random axis or the points' line), weights
    equal or spread over six decades. The rounding of the data moves the exact optimum by at most about eps over
    the closeness (2e-8 here), so the true transform stands in for it."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        n, m = int(rng.integers(2, 30)), int(rng.integers(0, 8))
        axis = np.eye(3)[rng.integers(3)] if rng.random() < 0.3 else _unit(rng.standard_normal(3))
        model = rng.uniform(-1, 1, (n, 3))
        if rng.random() < 0.7:
            closeness = 10.0 ** rng.uniform(-8, 0)
            model = rng.uniform(-1, 1, (n, 1)) * axis + closeness * (model - (model @ axis)[:, None] * axis)
        around = axis if rng.random() < 0.5 else _unit(rng.standard_normal(3))
        directions = _unit(around + 10.0 ** rng.uniform(-9, 0) * rng.standard_normal((m, 3)))
        R, t = random_rotations(rng), rng.uniform(-2, 2, 3)
        inputs = {
            "model_points": model,
            "measured_points": model @ R.T + t,
            "model_directions": directions,
            "measured_directions": _unit(directions @ R.T),
        }
        if rng.random() < 0.3:
            inputs["point_weights"] = 10.0 ** rng.uniform(-3, 3, n)
            inputs["direction_weights"] = 10.0 ** rng.uniform(-3, 3, m)
        yield inputs, R


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


@pytest.mark.parametrize("name", builtin_names())
def test_mixed_features_are_answered_within_the_precision_or_refused(name):
    # 10,000 problems: an answer without a warning is within MAX_IMPRECISION of the exact optimum, in either mode.
    estimator = estimators.get(name)
    answered = 0
    for index, (inputs, R) in enumerate(_mixed_fuzz(20261217, 10_000)):
        mode = "warn" if index % 10 == 0 else "raise"
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                T = estimator.estimate(**inputs, on_degenerate=mode)
            except DegenerateInputError:
                continue
        if any(issubclass(w.category, IllConditionedWarning) for w in caught):
            assert mode == "warn", f"problem {index}: a warning in raise mode"
            continue
        answered += 1
        error = float(rotation_error(T[:3, :3], R))
        assert error <= MAX_IMPRECISION, f"problem {index} ({mode}): off by {error:.3g} rad without a warning"
    assert answered >= 5000, f"only {answered} of 10,000 answered"


def test_the_separate_solve_refuses_or_warns_when_neither_feature_set_is_precise(rng):
    # Points 3e-5 off a line along x fix the rotation to ~4e-6 rad, directions 1e-7 apart along y to ~1e-2: the
    # joint problem is well conditioned, the separate solve's two sets are not.
    model = rng.uniform(-1, 1, (10, 3)) * [1, 3e-5, 3e-5]
    directions = _unit([0.0, 1.0, 0.0] + 1e-7 * rng.standard_normal((3, 3)))
    R = random_rotations(rng)
    inputs = {
        "model_points": model,
        "measured_points": model @ R.T,
        "model_directions": directions,
        "measured_directions": _unit(directions @ R.T),
    }
    separate = estimators.get("faugeras-hebert")
    with pytest.raises(DegenerateInputError, match="neither the directions nor the points alone"):
        separate.estimate(**inputs)
    with pytest.warns(IllConditionedWarning, match="solved from the more precise set"):
        T = separate.estimate(**inputs, on_degenerate="warn")
    assert rotation_error(T[:3, :3], R) <= 1e-4  # the points' answer, good to their precision
    assert rotation_error(estimators.get("dq").estimate(**inputs)[:3, :3], R) <= MAX_IMPRECISION
