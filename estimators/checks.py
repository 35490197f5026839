"""The conformance kit: small named invariants that every registered estimator must satisfy (docs/design.md, Sec. 10).

Each `check_*` takes an `Estimator` and raises AssertionError (with a message saying what broke) when the
invariant fails. Checks that depend on a declared capability run only on estimators that declare it; see
`applicable_checks`. `run_checks` runs them all and reports pass/fail per check (`rigidbench check`). In a test
suite, `parametrize_with_checks` makes one test per (estimator, check), so `pytest -k check_name` selects one
invariant everywhere:

    from rigidbench.estimators.checks import parametrize_with_checks

    @parametrize_with_checks(["dq", MyEstimator()])
    def test_conformance(estimator, check):
        check(estimator)
"""

import warnings
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from .conditioning import MAX_IMPRECISION
from .errors import (
    DegenerateInputError,
    EstimatorShapeError,
    IllConditionedWarning,
    InvalidInputError,
    PluginUnavailableError,
)
from .estimator import Estimator
from .geometry import apply, cost, random_rotations, rotation_error
from .registry import as_estimator, get, unavailable

Check = Callable[[Estimator], None]

EXACT = 1e-10
"""Rotation error (rad) and relative translation error allowed on noise-free, well-conditioned data."""

SAME = 1e-12
"""Relative difference allowed between answers that must agree to rounding (batch vs loop, permutations)."""

CHECKS: list[Check] = []
_REQUIREMENTS: dict[str, tuple[str, ...]] = {}
_CAPABILITIES: dict[str, Callable[[Estimator], bool]] = {
    "directions": lambda e: e.supports_directions,
    "points-only": lambda e: not e.supports_directions,
    "weights": lambda e: e.supports_weights,
    "no-weights": lambda e: not e.supports_weights,
    "joint-optimum": lambda e: e.supports_directions and e.joint_optimum,
}
FRAMEWORK: set[str] = set()
"""Checks of what rigidbench itself guarantees, whatever the estimator's solver answers: validation and the
uniqueness checks refuse before the solver runs, and a mask removes its pair before the solver sees it. An
estimator whose solver returns any valid transform passes them, so a failure is rigidbench's, not the plugin's. A
check that judges the solver's answer (its accuracy, or what it does with the arrays it is handed) is not one."""


def _check(*requires: str, framework: bool = False) -> Callable[[Check], Check]:
    def decorator(check: Check) -> Check:
        CHECKS.append(check)
        _REQUIREMENTS[check.__name__] = requires
        if framework:
            FRAMEWORK.add(check.__name__)
        return check

    return decorator


def applicable_checks(estimator: Estimator) -> list[Check]:
    """The checks whose required capabilities the estimator declares."""
    return [c for c in CHECKS if all(_CAPABILITIES[r](estimator) for r in _REQUIREMENTS[c.__name__])]


@dataclass(frozen=True)
class CheckResult:
    check: str
    passed: bool
    detail: str = ""
    run: bool = True  # False: not run, because an earlier check found the output contract broken

    @property
    def framework(self) -> bool:
        return self.check in FRAMEWORK


def run_checks(estimator: Estimator) -> list[CheckResult]:
    """Run every applicable check; an unexpected exception counts as a failure, with its message. An answer of the
    wrong shape (`EstimatorShapeError`) stops the kit: every later check would fail the same way, and its one
    message is the one to read."""
    results = []
    checks = applicable_checks(estimator)
    for i, check in enumerate(checks):
        try:
            check(estimator)
        except EstimatorShapeError as error:
            results.append(CheckResult(check.__name__, False, f"{type(error).__name__}: {error}"))
            reason = f"not run: {check.__name__} found answers of the wrong shape"
            results += [CheckResult(c.__name__, False, reason, run=False) for c in checks[i + 1 :]]
            break
        except Exception as error:
            results.append(CheckResult(check.__name__, False, f"{type(error).__name__}: {error}"))
        else:
            results.append(CheckResult(check.__name__, True))
    return results


def parametrize_with_checks(estimators: Iterable[Any]):
    """A `pytest.mark.parametrize("estimator, check", ...)` decorator: one test per estimator and applicable check.

    Each item is a registered name (str) or an estimator object: an `Estimator`, or anything the registry accepts
    (a class with `estimate`, an instance, a plain function with `reference` and a summary), wrapped under its
    class or function name. The test receives the `Estimator` and a check; ids read `dq-check_proper_rotation`.
    An item whose optional library is missing (`PluginUnavailableError`, or a name `estimators.unavailable()`
    lists) becomes one skipped test saying why; an unknown name is a KeyError listing the registered ones.
    """
    import pytest  # only test suites need pytest; the estimators import without it

    parameters = []
    for item in estimators:
        name = item if isinstance(item, str) else item.name if isinstance(item, Estimator) else _object_name(item)
        try:
            estimator = _checked_estimator(item, name)
        except PluginUnavailableError as error:
            skip = pytest.mark.skip(reason=f"estimator {name!r} is not available: {error}")
            parameters.append(pytest.param(None, None, id=f"{name}-unavailable", marks=skip))
            continue
        parameters += [
            pytest.param(estimator, check, id=f"{estimator.name}-{check.__name__}")
            for check in applicable_checks(estimator)
        ]
    return pytest.mark.parametrize("estimator, check", parameters)


def _object_name(item: Any) -> str:
    """The class or function name of an estimator object (the class's for an instance)."""
    return getattr(item, "__name__", None) or type(item).__name__


def _checked_estimator(item: Any, name: str) -> Estimator:
    """The `Estimator` an item of `parametrize_with_checks` stands for."""
    if isinstance(item, Estimator):
        return item
    if isinstance(item, str):
        reason = unavailable().get(item)
        if reason is not None:
            raise PluginUnavailableError(reason)
        return get(item)
    return as_estimator(item, name, origin="parametrize_with_checks")


# --- scenes ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Scene:
    inputs: dict
    T: np.ndarray  # the true transform

    @property
    def scale(self) -> float:
        return float(np.ptp(self.inputs["model_points"], axis=-2).max())


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _scene(
    seed: int,
    n_points: int = 12,
    n_directions: int = 0,
    noise: float = 0.0,
    batch: tuple[int, ...] = (),
    extent: float = 2.0,
    weights: bool = False,
) -> _Scene:
    """A random problem: points in a box of size `extent`, a random rotation and translation, Gaussian noise."""
    rng = np.random.default_rng(seed)
    model = rng.uniform(-extent / 2, extent / 2, (*batch, n_points, 3))
    T = np.zeros((*batch, 4, 4))
    T[..., :3, :3] = random_rotations(rng, batch)
    T[..., :3, 3] = rng.uniform(-extent, extent, (*batch, 3))
    T[..., 3, 3] = 1
    inputs = {"model_points": model, "measured_points": apply(T, model) + noise * rng.standard_normal(model.shape)}
    if weights:
        inputs["point_weights"] = rng.uniform(0.2, 3.0, (*batch, n_points))
    if n_directions:
        directions = _unit(rng.standard_normal((*batch, n_directions, 3)))
        rotated = directions @ np.swapaxes(T[..., :3, :3], -1, -2)
        inputs["model_directions"] = directions
        inputs["measured_directions"] = _unit(rotated + noise * rng.standard_normal(rotated.shape))
        if weights:
            inputs["direction_weights"] = rng.uniform(0.2, 3.0, (*batch, n_directions))
    return _Scene(inputs, T)


def _collinear_scene(seed: int, n_directions: int = 0) -> _Scene:
    """Noise-free points on one line, plus optional directions (none of them along the line)."""
    rng = np.random.default_rng(seed)
    line = rng.uniform(-1, 1, (8, 1)) * np.array([1.0, 2.0, -0.5]) + np.array([0.3, -0.2, 0.1])
    T = _scene(seed).T
    inputs = {"model_points": line, "measured_points": apply(T, line)}
    if n_directions:
        directions = _unit(rng.standard_normal((n_directions, 3)))
        inputs["model_directions"] = directions
        inputs["measured_directions"] = directions @ T[:3, :3].T
    return _Scene(inputs, T)


# --- assertions -----------------------------------------------------------------------------------------


def _assert_transform_close(T: np.ndarray, expected: np.ndarray, scale: float, tolerance: float, what: str):
    rotation = float(np.max(rotation_error(T[..., :3, :3], expected[..., :3, :3])))
    translation = float(np.max(np.abs(T[..., :3, 3] - expected[..., :3, 3]))) / max(scale, 1.0)
    assert rotation <= tolerance and translation <= tolerance, (
        f"{what}: rotation differs by {rotation:.3g} rad and translation by {translation:.3g} "
        f"(relative to the data's extent); allowed {tolerance:g}"
    )


def _assert_raises(error: type[Exception], mentions: str, estimator: Estimator, **inputs) -> None:
    try:
        estimator.estimate(**inputs)
    except error as raised:
        assert mentions in str(raised), (
            f"{error.__name__} was raised but its message {str(raised)!r} does not mention {mentions!r}"
        )
        return
    except Exception as raised:
        raise AssertionError(f"expected {error.__name__}, got {type(raised).__name__}: {raised}") from None
    raise AssertionError(f"expected {error.__name__} (mentioning {mentions!r}); a transform was returned instead")


def _warned_estimate(estimator: Estimator, inputs: dict) -> tuple[np.ndarray | None, bool]:
    """The estimate under on_degenerate="warn" and whether an IllConditionedWarning came with it; (None, False)
    when the estimator refused."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            T = estimator.estimate(**inputs, on_degenerate="warn")
        except DegenerateInputError:
            return None, False
    return T, any(issubclass(w.category, IllConditionedWarning) for w in caught)


# --- the checks -----------------------------------------------------------------------------------------


@_check()
def check_returns_homogeneous_transform(estimator: Estimator) -> None:
    # The result is one finite 4x4 matrix with bottom row [0, 0, 0, 1].
    T = estimator.estimate(**_scene(1, noise=0.05).inputs)
    assert T.shape == (4, 4), f"expected shape (4, 4), got {T.shape}"
    assert np.isfinite(T).all(), "the transform has non-finite entries"
    assert np.array_equal(T[3], [0, 0, 0, 1]), f"bottom row is {T[3]}, not [0, 0, 0, 1]"


@_check()
def check_proper_rotation(estimator: Estimator) -> None:
    # R is orthonormal with det +1, also under heavy noise and for a mirrored point set.
    scenes = [_scene(seed, n_points=n, noise=noise).inputs for seed, noise, n in ((2, 0.05, 12), (3, 2.0, 4))]
    mirrored = _scene(4, noise=0.01).inputs
    scenes.append(dict(mirrored, measured_points=mirrored["model_points"] * [1.0, 1.0, -1.0]))
    for i, inputs in enumerate(scenes):
        R = estimator.estimate(**inputs)[:3, :3]
        orthonormality = np.abs(R.T @ R - np.eye(3)).max()
        assert orthonormality <= 1e-12, f"scene {i}: R^T R differs from I by {orthonormality:.3g}"
        assert np.linalg.det(R) > 0, f"scene {i}: det R = {np.linalg.det(R):.6f}, a reflection, not a rotation"


@_check()
def check_exact_on_noise_free_points(estimator: Estimator) -> None:
    # Noise-free point pairs give back the true transform.
    for seed, n in ((5, 3), (6, 12), (7, 200)):
        scene = _scene(seed, n_points=n)
        _assert_transform_close(estimator.estimate(**scene.inputs), scene.T, scene.scale, EXACT, f"N = {n}")


@_check("weights")
def check_exact_on_noise_free_weighted_points(estimator: Estimator) -> None:
    # Weights do not move the answer when the data fit exactly.
    scene = _scene(8, weights=True)
    _assert_transform_close(estimator.estimate(**scene.inputs), scene.T, scene.scale, EXACT, "weighted points")


def _assert_no_better_transform(estimator: Estimator, scene: _Scene, what: str) -> None:
    T = estimator.estimate(**scene.inputs)
    best = cost(T, **scene.inputs)
    rng = np.random.default_rng(9)
    for step in (1e-6, 1e-4, 1e-2, 1.0):
        for _ in range(25):
            delta = random_rotations(rng) if step == 1.0 else _small_rotation(rng, step)
            other = T.copy()
            other[:3, :3] = delta @ T[:3, :3]
            other[:3, 3] = T[:3, 3] + step * scene.scale * rng.standard_normal(3)
            assert cost(other, **scene.inputs) >= best * (1 - 1e-12), (
                f"{what}: a transform perturbed by {step:g} has cost {cost(other, **scene.inputs):.12g} "
                f"< {best:.12g} at the returned one"
            )
    true_cost = cost(scene.T, **scene.inputs)
    assert best <= true_cost * (1 + 1e-12), f"{what}: the true transform has lower cost than the returned one"


def _small_rotation(rng: np.random.Generator, angle: float) -> np.ndarray:
    from .geometry import rotation_about

    return rotation_about(rng.standard_normal(3), angle * rng.uniform(0.5, 1.0))


@_check()
def check_minimises_point_cost(estimator: Estimator) -> None:
    # No nearby or random transform has a lower point cost E than the one returned.
    _assert_no_better_transform(estimator, _scene(10, n_points=15, noise=0.1), "points only")


@_check("weights")
def check_minimises_weighted_point_cost(estimator: Estimator) -> None:
    # With weights, the returned transform still minimises the weighted E.
    _assert_no_better_transform(estimator, _scene(11, noise=0.1, weights=True), "weighted points")


@_check("joint-optimum")
def check_minimises_joint_cost(estimator: Estimator) -> None:
    # With points and directions mixed, the returned transform minimises the joint E.
    scene = _scene(12, n_points=6, n_directions=5, noise=0.1, weights=True)
    _assert_no_better_transform(estimator, scene, "points and directions")


@_check("directions")
def check_exact_on_noise_free_mixed_features(estimator: Estimator) -> None:
    # Noise-free points and directions together give back the true transform.
    scene = _scene(13, n_points=5, n_directions=4)
    _assert_transform_close(estimator.estimate(**scene.inputs), scene.T, scene.scale, EXACT, "mixed features")


@_check("directions")
def check_uses_directions(estimator: Estimator) -> None:
    # Directions fix the rotation about a line of collinear points, and change the answer on noisy data.
    scene = _collinear_scene(14, n_directions=2)
    _assert_transform_close(estimator.estimate(**scene.inputs), scene.T, scene.scale, EXACT, "collinear + directions")
    noisy = _scene(15, n_points=6, n_directions=4, noise=0.2).inputs
    points_only = {k: v for k, v in noisy.items() if "direction" not in k}
    change = rotation_error(estimator.estimate(**noisy)[:3, :3], estimator.estimate(**points_only)[:3, :3])
    assert change > 1e-6, "adding noisy directions did not change the estimate: are they ignored?"


@_check("directions")
def check_does_not_trust_nearly_parallel_directions(estimator: Estimator) -> None:
    # Nearly parallel directions (a flat patch's normals) beside well-spread points: exact, or refused or warned.
    # Rounding moves a rotation solved from such directions by up to eps / spread^2: over these twelve draws a solve
    # that trusts them is off by more than MAX_IMPRECISION in about two of three.
    rng = np.random.default_rng(26)
    for draw in range(12):
        spread, noise = (1e-7, 1.35e-7, 3e-7)[draw % 3], (0.0, 1e-12)[draw // 6]
        scene = _scene(26 + draw, n_points=40)
        directions = _unit([0.0, 0.0, 1.0] + spread * rng.standard_normal((3, 3)))
        measured = _unit(directions @ scene.T[:3, :3].T + noise * rng.standard_normal((3, 3)))
        inputs = dict(scene.inputs, model_directions=directions, measured_directions=measured)
        T, warned = _warned_estimate(estimator, inputs)
        if T is None or warned:
            continue
        what = f"draw {draw}: three directions {spread:g} apart (noise {noise:g}) beside 40 points"
        _assert_transform_close(T, scene.T, scene.scale, MAX_IMPRECISION, what)


@_check()
def check_invariant_to_order(estimator: Estimator) -> None:
    # Permuting the correspondences (and their weights) does not change the answer.
    scene = _scene(
        16,
        n_points=20,
        n_directions=4 if estimator.supports_directions else 0,
        noise=0.1,
        weights=estimator.supports_weights,
    )
    rng = np.random.default_rng(16)
    points, directions = rng.permutation(20), rng.permutation(4)
    permuted = {k: v[directions] if "direction" in k else v[points] for k, v in scene.inputs.items()}
    _assert_transform_close(
        estimator.estimate(**permuted),
        estimator.estimate(**scene.inputs),
        scene.scale,
        SAME,
        "permuted correspondences",
    )


@_check()
def check_batch_equals_loop(estimator: Estimator) -> None:
    # A batch of shape (2, 3) gives what six separate calls give, and a shared model broadcasts.
    scene = _scene(17, batch=(2, 3), noise=0.1, n_directions=3 if estimator.supports_directions else 0)
    batched = estimator.estimate(**scene.inputs)
    assert batched.shape == (2, 3, 4, 4), f"expected shape (2, 3, 4, 4), got {batched.shape}"
    for index in np.ndindex(2, 3):
        single = estimator.estimate(**{k: v[index] for k, v in scene.inputs.items()})
        _assert_transform_close(batched[index], single, scene.scale, SAME, f"problem {index}")
    shared = _scene(18, noise=0.0)
    measured = apply(_scene(19, batch=(4,)).T, shared.inputs["model_points"])
    broadcast = estimator.estimate(shared.inputs["model_points"], measured)
    for i in range(4):
        single = estimator.estimate(shared.inputs["model_points"], measured[i])
        _assert_transform_close(broadcast[i], single, shared.scale, SAME, f"broadcast model, problem {i}")


@_check("weights")
def check_zero_weight_drops_pair(estimator: Estimator) -> None:
    # A pair with weight zero has no influence: the answer equals that without the pair.
    scene = _scene(20, noise=0.1, weights=True)
    inputs = dict(scene.inputs)
    inputs["point_weights"] = inputs["point_weights"].copy()
    inputs["point_weights"][3] = 0.0
    inputs["measured_points"] = inputs["measured_points"].copy()
    inputs["measured_points"][3] += 100.0  # an outlier that must be ignored
    kept = np.arange(12) != 3
    dropped = {k: v[kept] for k, v in inputs.items()}
    _assert_transform_close(
        estimator.estimate(**inputs), estimator.estimate(**dropped), scene.scale, SAME, "zero weight vs dropped pair"
    )


@_check("weights")
def check_integer_weight_duplicates_pair(estimator: Estimator) -> None:
    # Weight k on a pair equals k copies of it with weight one.
    scene = _scene(21, noise=0.1)
    counts = np.array([1, 3, 1, 2, 1, 1, 4, 1, 1, 1, 2, 1])
    weighted = dict(scene.inputs, point_weights=counts.astype(float))
    repeated = {k: np.repeat(v, counts, axis=0) for k, v in scene.inputs.items()}
    _assert_transform_close(
        estimator.estimate(**weighted),
        estimator.estimate(**repeated),
        scene.scale,
        SAME,
        "integer weights vs duplicated pairs",
    )


@_check()
def check_far_from_origin(estimator: Estimator) -> None:
    # Shifting both clouds by 1e6 (georeferenced data, mm noise over 10 m) keeps the centred problem's accuracy.
    scene = _scene(22, n_points=50, noise=1e-3, extent=10.0)
    model, measured = scene.inputs["model_points"], scene.inputs["measured_points"]
    near = estimator.estimate(model, measured)
    model_offset, measured_offset = np.array([4.2e6, -1.3e6, 2.5e5]), np.array([4.2e6 + 12.0, -1.3e6 - 7.0, 2.5e5])
    far = estimator.estimate(model + model_offset, measured + measured_offset)
    # Compare the maps where the data are: t depends on the origin, the images of the model points do not.
    rotation = float(rotation_error(far[:3, :3], near[:3, :3]))
    moved = np.abs(apply(far, model + model_offset) - measured_offset - apply(near, model)).max() / scene.scale
    assert rotation <= 1e-9 and moved <= 1e-9, (
        f"offset by 1e6: rotation differs by {rotation:.3g} rad and the mapped model points by {moved:.3g} "
        f"of the extent; allowed 1e-9"
    )


@_check()
def check_does_not_modify_inputs(estimator: Estimator) -> None:
    # The caller's arrays are left untouched. Points and weights reach a solver as new arrays, but directions as
    # the caller's own: a solver that normalises them in place would change the caller's data.
    scene = _scene(
        23, noise=0.1, weights=estimator.supports_weights, n_directions=3 if estimator.supports_directions else 0
    )
    copies = {k: v.copy() for k, v in scene.inputs.items()}
    estimator.estimate(**scene.inputs)
    for key, original in copies.items():
        assert np.array_equal(original, scene.inputs[key]), f"estimate() modified {key}"


@_check()
def check_accepts_array_likes(estimator: Estimator) -> None:
    # Nested lists and float32 arrays work like float64 arrays. Validation converts them; the answers compared are
    # the solver's, equal for the lists only if it is deterministic, and within 1e-5 for float32 data (rounded by
    # 6e-8 relative) only if rounding the inputs moves its answer no more than the problem's conditioning does.
    scene = _scene(24, noise=0.1)
    expected = estimator.estimate(**scene.inputs)
    as_lists = estimator.estimate(scene.inputs["model_points"].tolist(), scene.inputs["measured_points"].tolist())
    _assert_transform_close(as_lists, expected, scene.scale, SAME, "nested lists")
    as_float32 = estimator.estimate(*(scene.inputs[k].astype(np.float32) for k in ("model_points", "measured_points")))
    _assert_transform_close(as_float32, expected, scene.scale, 1e-5, "float32 input")


@_check(framework=True)
def check_rejects_nan(estimator: Estimator) -> None:
    # A NaN coordinate is an InvalidInputError naming the array, not a NaN transform.
    inputs = dict(_scene(25).inputs)
    inputs["measured_points"] = inputs["measured_points"].copy()
    inputs["measured_points"][4, 1] = np.nan
    _assert_raises(InvalidInputError, "measured_points", estimator, **inputs)


@_check(framework=True)
def check_rejects_infinite(estimator: Estimator) -> None:
    # An infinite coordinate is an InvalidInputError naming the array.
    inputs = dict(_scene(26).inputs)
    inputs["model_points"] = inputs["model_points"].copy()
    inputs["model_points"][0, 2] = np.inf
    _assert_raises(InvalidInputError, "model_points", estimator, **inputs)


@_check(framework=True)
def check_rejects_mismatched_counts(estimator: Estimator) -> None:
    # Model and measured point counts must match.
    inputs = _scene(27).inputs
    _assert_raises(
        InvalidInputError,
        "pair up",
        estimator,
        model_points=inputs["model_points"],
        measured_points=inputs["measured_points"][:-1],
    )


@_check(framework=True)
def check_rejects_wrong_shape(estimator: Estimator) -> None:
    # Points must be (..., N, 3): 2-D points and flat arrays are rejected.
    inputs = _scene(28).inputs
    _assert_raises(
        InvalidInputError,
        "shape",
        estimator,
        model_points=inputs["model_points"][:, :2],
        measured_points=inputs["measured_points"][:, :2],
    )
    _assert_raises(
        InvalidInputError,
        "shape",
        estimator,
        model_points=inputs["model_points"].ravel(),
        measured_points=inputs["measured_points"].ravel(),
    )


@_check(framework=True)
def check_rejects_unbroadcastable_batch(estimator: Estimator) -> None:
    # Batch dimensions that do not broadcast are an error, not a silent reshape.
    a, b = _scene(29, batch=(2,)).inputs, _scene(30, batch=(3,)).inputs
    _assert_raises(
        InvalidInputError, "broadcast", estimator, model_points=a["model_points"], measured_points=b["measured_points"]
    )


@_check("weights", framework=True)
def check_rejects_negative_weight(estimator: Estimator) -> None:
    # A negative weight is an InvalidInputError.
    inputs = dict(_scene(31).inputs, point_weights=np.r_[np.ones(11), -1.0])
    _assert_raises(InvalidInputError, "negative", estimator, **inputs)


@_check(framework=True)
def check_rejects_all_zero_weights(estimator: Estimator) -> None:
    # All-zero weights leave nothing to fit: InvalidInputError.
    inputs = dict(_scene(32).inputs, point_weights=np.zeros(12))
    _assert_raises(InvalidInputError, "all zero", estimator, **inputs)


@_check(framework=True)
def check_rejects_wrong_weight_shape(estimator: Estimator) -> None:
    # One weight per pair: a weight vector of the wrong length is rejected.
    inputs = dict(_scene(33).inputs, point_weights=np.ones(11))
    _assert_raises(InvalidInputError, "point_weights", estimator, **inputs)


@_check("no-weights", framework=True)
def check_rejects_unequal_weights(estimator: Estimator) -> None:
    # An estimator that cannot weight pairs refuses unequal weights instead of ignoring them.
    inputs = dict(_scene(34).inputs, point_weights=np.linspace(1, 2, 12))
    _assert_raises(InvalidInputError, "weights", estimator, **inputs)


@_check("points-only", framework=True)
def check_rejects_directions(estimator: Estimator) -> None:
    # A points-only estimator refuses direction features instead of ignoring them.
    inputs = _scene(35, n_directions=3).inputs
    _assert_raises(InvalidInputError, "direction", estimator, **inputs)


@_check("directions", framework=True)
def check_rejects_non_unit_direction(estimator: Estimator) -> None:
    # Directions must be unit vectors; a scaled one is rejected rather than renormalised silently.
    inputs = dict(_scene(36, n_directions=3).inputs)
    inputs["measured_directions"] = inputs["measured_directions"] * np.array([[1.0], [1.1], [1.0]])
    _assert_raises(InvalidInputError, "unit", estimator, **inputs)


@_check("directions", framework=True)
def check_rejects_unpaired_directions(estimator: Estimator) -> None:
    # Model directions without measured ones (or counts that differ) are rejected.
    inputs = _scene(37, n_directions=3).inputs
    _assert_raises(
        InvalidInputError,
        "together",
        estimator,
        model_points=inputs["model_points"],
        measured_points=inputs["measured_points"],
        model_directions=inputs["model_directions"],
    )
    _assert_raises(
        InvalidInputError, "pair up", estimator, **dict(inputs, measured_directions=inputs["measured_directions"][:2])
    )


@_check(framework=True)
def check_rejects_collinear_points(estimator: Estimator) -> None:
    # Collinear points leave the rotation about their line free: DegenerateInputError.
    _assert_raises(DegenerateInputError, "collinear", estimator, **_collinear_scene(38).inputs)


@_check(framework=True)
def check_rejects_too_few_points(estimator: Estimator) -> None:
    # One or two points cannot fix a rotation: DegenerateInputError.
    inputs = _scene(39).inputs
    for n in (1, 2):
        _assert_raises(
            DegenerateInputError,
            "rotation",
            estimator,
            model_points=inputs["model_points"][:n],
            measured_points=inputs["measured_points"][:n],
        )


@_check(framework=True)
def check_rejects_coincident_points(estimator: Estimator) -> None:
    # Measured points that all coincide carry no rotation: DegenerateInputError.
    inputs = _scene(40).inputs
    _assert_raises(
        DegenerateInputError,
        "measured",
        estimator,
        model_points=inputs["model_points"],
        measured_points=np.broadcast_to(inputs["measured_points"][0], (12, 3)),
    )


@_check(framework=True)
def check_reports_failing_batch_index(estimator: Estimator) -> None:
    # In a batch, the error names the index of the bad problem.
    inputs = dict(_scene(41, batch=(3, 4)).inputs)
    inputs["measured_points"] = inputs["measured_points"].copy()
    inputs["measured_points"][2, 1, 5, 0] = np.nan
    _assert_raises(InvalidInputError, "(2, 1)", estimator, **inputs)
    collinear = _collinear_scene(42).inputs
    model = np.stack([_scene(43).inputs["model_points"][:8]] * 3)
    measured = np.stack([_scene(43).inputs["measured_points"][:8]] * 3)
    model[1], measured[1] = collinear["model_points"], collinear["measured_points"]
    _assert_raises(DegenerateInputError, "(1,)", estimator, model_points=model, measured_points=measured)


# --- extremes: scale, weights, non-unique optima, masks -------------------------------------------------------


@_check("weights")
def check_invariant_to_scaling_the_weights(estimator: Estimator) -> None:
    # The cost is invariant to scaling all weights: uniform weights of 1e-200 or 1e200 give the unweighted answer.
    scene = _scene(44, noise=0.1)
    expected = estimator.estimate(**scene.inputs)
    for weight in (1e-200, 1e200):
        T = estimator.estimate(**scene.inputs, point_weights=np.full(12, weight))
        _assert_transform_close(T, expected, scene.scale, SAME, f"uniform weights {weight:g}")


@_check("weights")
def check_exact_with_one_extreme_weight(estimator: Estimator) -> None:
    # Noise-free data fit exactly under any weights, also when one pair outweighs the rest by 1e100.
    scene = _scene(45, n_points=10)
    for weight in (1e45, 1e100, 1e200):
        weights = np.ones(10)
        weights[3] = weight
        T = estimator.estimate(**scene.inputs, point_weights=weights)
        _assert_transform_close(T, scene.T, scene.scale, EXACT, f"one weight of {weight:g}")


@_check()
def check_invariant_to_scaling_the_coordinates(estimator: Estimator) -> None:
    # A well-shaped set is well posed at any size: coordinates scaled by 1e-100 .. 1e100 give the same rotation.
    # Array solvers see the set scaled to unit extent, but the answer held to 1e-10 of the truth is their own.
    scene = _scene(46, noise=0.0)
    for factor in (1e-100, 1e-30, 1e30, 1e100):
        inputs = {k: v * factor for k, v in scene.inputs.items()}
        T = estimator.estimate(**inputs)
        _assert_transform_close(
            T, scene.T * [1, 1, 1, factor], scene.scale * factor, EXACT, f"coordinates x {factor:g}"
        )


@_check(framework=True)
def check_rejects_rank_one_cross_covariance(estimator: Estimator) -> None:
    # Model and measured sets that each span a plane but whose cross-covariance has rank one leave a family of
    # rotations equally good, in any frame: DegenerateInputError, never one of them picked by rounding.
    model = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0.0]])
    measured = np.array([[1, 0, 0], [-1, 0, 0], [0, 0, 1], [0, 0, 1.0]])
    rng = np.random.default_rng(47)
    for _ in range(10):
        F, G = random_rotations(rng, (2,))
        _assert_raises(
            DegenerateInputError, "rank below two", estimator, model_points=model @ F.T, measured_points=measured @ G.T
        )


@_check(framework=True)
def check_rejects_a_mirror_with_tied_singular_values(estimator: Estimator) -> None:
    # A reflected set whose cross-covariance has two equal smaller singular values has a circle of best proper
    # rotations (Umeyama 1991): DegenerateInputError, in any frame.
    model = np.vstack([np.eye(3), -np.eye(3)])
    rng = np.random.default_rng(48)
    for _ in range(10):
        F, G = random_rotations(rng, (2,))
        _assert_raises(
            DegenerateInputError,
            "reflection",
            estimator,
            model_points=model @ F.T,
            measured_points=(model * [1, 1, -1]) @ G.T,
        )


@_check(framework=True)
def check_masked_features_are_left_out(estimator: Estimator) -> None:
    # A masked coordinate (numpy.ma) removes its pair before the solver sees it: a solver with weights gets the pair
    # at weight zero (that weight zero then has no influence is the solver's own, check_zero_weight_drops_pair),
    # one without gets the other pairs alone. Either way the answer is that of the call made so by hand.
    scene = _scene(49, noise=0.0)
    model, measured = scene.inputs["model_points"], scene.inputs["measured_points"].copy()
    measured[4] += 100.0
    mask = np.zeros(measured.shape, bool)
    mask[4, 1] = True
    T = estimator.estimate(model, np.ma.array(measured, mask=mask))
    if estimator.supports_weights:
        by_hand = measured.copy()
        by_hand[4, 1] = 0.0  # what validation reads a masked value as
        expected = estimator.estimate(model, by_hand, point_weights=(np.arange(12) != 4).astype(float))
    else:
        kept = np.arange(12) != 4
        expected = estimator.estimate(model[kept], measured[kept])
    _assert_transform_close(T, expected, scene.scale, SAME, "a masked outlier against its pair left out by hand")


@_check()
def check_single_call_as_exact_as_a_batch(estimator: Estimator) -> None:
    # On nearly collinear noise-free points and a near half-turn, one problem per call is as exact as a batch.
    rng = np.random.default_rng(50)
    model = np.concatenate([rng.uniform(-1, 1, (30, 10, 1)), 1e-3 * rng.standard_normal((30, 10, 2))], axis=-1)
    R = np.stack([_rotation_about(rng.standard_normal(3), np.radians(172)) for _ in range(30)])
    measured = model @ np.swapaxes(R, -1, -2)
    # An estimator may refuse such data as beyond its own method (DegenerateInputError); what it returns counts.
    answers = {"batch": _or_refused(lambda: estimator.estimate(model, measured))}
    answers |= {
        f"problem {i} alone": _or_refused(lambda i=i: estimator.estimate(model[i], measured[i])[None])
        for i in range(30)
    }
    for what, T in answers.items():
        if T is None:
            continue
        expected = R if what == "batch" else R[int(what.split()[1])][None]
        error = float(rotation_error(T[:, :3, :3], expected).max())
        assert error <= NEAR_DEGENERATE, f"{what}: rotation off by {error:.3g} rad; allowed {NEAR_DEGENERATE:g}"


def _or_refused(call: Callable[[], np.ndarray]) -> np.ndarray | None:
    try:
        return call()
    except DegenerateInputError:
        return None


@_check("weights")
def check_lopsided_weights(estimator: Estimator) -> None:
    # One pair weighted 1e10 beside one of weight 1 (scipy's stand-in for an exact constraint): refused by default
    # as ill-conditioned, naming the weights; with on_degenerate="warn" an IllConditionedWarning and the rotation
    # within 1e-4 per entry of the exactly constrained one (or the estimator's own DegenerateInputError).
    # The bar is scipy's own: its test_align_vectors_near_inf builds its sets the same way (pairs of lengths 1, 2
    # and 3, 4, weights 1e10 and 1) and holds the answer to 1e-4 of the one with an infinite weight. The light pair
    # alone fixes the rotation about the heavy pair's direction, and in sums dominated by the heavy pair it keeps
    # only about 1e10 * 2.2e-16 = 2e-6 of its relative precision; 1e-4 is that rounding with room for the lengths.
    rng = np.random.default_rng(51)
    for _ in range(5):
        directions = random_rotations(rng, (4,))[:, 0]
        model = np.vstack([3 * directions[0], 4 * directions[1], np.zeros(3)])
        R = _constrained_rotation(directions[2], directions[3], model[0], model[1])
        measured = np.vstack([directions[2], 2 * directions[3], np.zeros(3)])
        inputs = {"model_points": model, "measured_points": measured, "point_weights": [1e10, 1, 1e10]}
        _assert_raises(DegenerateInputError, "weights concentrate", estimator, **inputs)
        T, warned = _warned_estimate(estimator, inputs)
        if T is None:
            continue
        assert warned, "no IllConditionedWarning"
        off = float(np.abs(T[:3, :3] - R).max())
        assert off <= 1e-4, (
            f"with on_degenerate='warn' the rotation is off by {off:.3g} per entry from the exactly constrained one; "
            "allowed 1e-4, the bar scipy's own test sets for such sets (a weight of 1e10 leaves the light pair "
            "about 2e-6 of relative precision)"
        )


NEAR_DEGENERATE = 1e-9
"""Rad: noise-free points 1e-3 off a line fix the rotation to about 18 eps / 1e-6 = 4e-9 at worst
(conditioning.MAX_IMPRECISION's estimate); typical errors are far smaller."""


def _rotation_about(axis: np.ndarray, angle: float) -> np.ndarray:
    from .geometry import rotation_about

    return rotation_about(axis, angle)


def _constrained_rotation(a1: np.ndarray, a2: np.ndarray, b1: np.ndarray, b2: np.ndarray) -> np.ndarray:
    """The rotation taking b1's direction exactly onto a1's and b2's as close to a2's as that allows (the limit of
    an infinite weight on the first pair, TRIAD)."""

    def frame(u: np.ndarray, v: np.ndarray) -> np.ndarray:
        x = u / np.linalg.norm(u)
        z = np.cross(x, v)
        z /= np.linalg.norm(z)
        return np.column_stack([x, np.cross(z, x), z])

    return frame(a1, a2) @ frame(b1, b2).T


# --- rotations where closed forms break -----------------------------------------------------------------------


@_check()
def check_exact_at_half_turns_and_tiny_rotations(estimator: Estimator) -> None:
    # Exactly and nearly half a turn (the quaternion's scalar part 0, Gibbs vectors infinite), about random axes and
    # about axes at and near the coordinate axes, and rotations of 1e-9 rad and none: noise-free data give back the
    # truth, one problem at a time as in a batch.
    from .geometry import homogeneous, rotation_about

    rng = np.random.default_rng(52)
    axes = [*rng.standard_normal((3, 3)), *np.eye(3), [1.0, 1e-9, 0.0], [1e-9, 1.0, 1e-9], [0.0, 1e-6, 1.0]]
    angles = [np.pi, np.pi - 1e-9, np.pi - 1e-6, np.pi - 1e-3, 1e-9, 1e-6, 0.0]
    T = np.stack([homogeneous(rotation_about(a, t), rng.uniform(-1, 1, 3)) for a in axes for t in angles])
    model = rng.uniform(-1, 1, (len(T), 12, 3))
    measured = apply(T, model)
    batch = estimator.estimate(model, measured)
    for i, (axis, angle) in enumerate((a, t) for a in axes for t in angles):
        what = f"{np.degrees(angle):.9g} deg about {np.round(axis, 9).tolist()}"
        _assert_transform_close(batch[i], T[i], 2.0, EXACT, f"{what}, in a batch")
        if angle > 3:  # the half turns one at a time too: single calls may take another path
            _assert_transform_close(estimator.estimate(model[i], measured[i]), T[i], 2.0, EXACT, what)
