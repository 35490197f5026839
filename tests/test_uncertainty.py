"""estimators.covariance and pose_standard_deviations (estimators/uncertainty.py): the first-order covariance of the
one cost's minimiser (docs/design.md, Sec. 3) against Monte Carlo for every registered estimator that minimises it,
against scipy's align_vectors sensitivity and an explicit per-feature Jacobian construction; its exact properties;
and its errors on bad input (Sec. 7)."""

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest
from rounding import EPS, rotation_bound
from scipy import stats
from scipy.spatial.transform import Rotation

from rigidbench import estimators
from rigidbench.estimators import (
    DegenerateInputError,
    InvalidInputError,
    covariance,
    pose_standard_deviations,
    uncertainty,
)
from rigidbench.estimators.dualquat import K, rotation_to_quaternion
from rigidbench.estimators.geometry import apply, homogeneous, random_rotations, rotation_about, rotation_error
from rigidbench.experiments.models import feeder

# Monte Carlo against the prediction.

ALPHA = 1e-3
"""Family-wise false-alarm rate of all the chi-square comparisons of the Monte Carlo tests together (Bonferroni)."""

DRAWS = 6000
"""Noise draws per scene. Chosen for the power of test_a_wrong_noise_level_is_rejected (computed there): a 10% error
in sigma (21% in variance) is rejected by all 16 comparisons with probability 1 - 5e-8 at this file's
per-comparison level. The estimators run on the default backend: the compiled path and the numpy reference agree to
rounding (tests/test_compiled.py), far inside these intervals."""

STATISTICS = (
    *(f"var_delta_{a}" for a in "xyz"),
    *(f"var_t_{a}" for a in "xyz"),
    *(f"var_whitened_{i}" for i in range(6)),  # L^-1 e, L the Cholesky factor: tests the correlations too
    *(f"sd_{p}" for p in ("x", "y", "z", "theta")),  # pose_standard_deviations against the sd of the parameters
)


@dataclass(frozen=True)
class Scene:
    """A fixed model, true motion, weights and noise levels; `measured` draws noisy measurements of it."""

    model_points: np.ndarray
    T: np.ndarray
    point_sigma: float | np.ndarray
    point_weights: np.ndarray | None = None
    model_directions: np.ndarray | None = None
    direction_weights: np.ndarray | None = None
    direction_sigma: float | np.ndarray = 0.0

    def features(self) -> dict:
        """The arguments `covariance` shares with `estimate`."""
        out = {"model_points": self.model_points, "point_weights": self.point_weights}
        if self.model_directions is not None:
            out |= {"model_directions": self.model_directions, "direction_weights": self.direction_weights}
        return {k: v for k, v in out.items() if v is not None}

    def predicted(self, **noise) -> np.ndarray:
        sigmas = {"point_sigma": self.point_sigma, "direction_sigma": self.direction_sigma} | noise
        return covariance(**self.features(), transform=self.T, **sigmas)

    def measured(self, rng: np.random.Generator, draws: int) -> dict:
        """Measured points R p0 + t + noise, and directions normalise(R n0 + noise): sigma per measured-frame axis."""
        points = apply(self.T, self.model_points)
        out = {"measured_points": points + np.asarray(self.point_sigma) * rng.standard_normal((draws, *points.shape))}
        if self.model_directions is not None:
            rotated = self.model_directions @ self.T[:3, :3].T
            noisy = rotated + np.asarray(self.direction_sigma) * rng.standard_normal((draws, *rotated.shape))
            out["measured_directions"] = noisy / np.linalg.norm(noisy, axis=-1, keepdims=True)
        return out


TABLE3_MOTION = homogeneous(rotation_about([3.0, 4.0, 6.0], np.radians(36.0)), np.array([7.0, 8.0, 13.0]))


def _table3() -> Scene:
    # The paper's Table 3 protocol (docs/design.md, Sec. 1): 10 of the Feeder stand-in's 32 vertices, 36 degrees
    # about (3, 4, 6) then (7, 8, 13), sigma 0.5 on every measured coordinate, all weights 1; one fixed point set.
    vertices = feeder().vertices
    chosen = np.random.default_rng(1991).choice(len(vertices), size=10, replace=False)
    return Scene(vertices[chosen], TABLE3_MOTION, point_sigma=0.5)


def _random_weighted() -> Scene:
    # Unequal weights that are not the inverse variances (the sandwich, not H^-1), noise per axis, and a model
    # origin away from the points (the rotation's lever couples into the translation).
    rng = np.random.default_rng(7)
    model = rng.uniform(-1, 1, (12, 3)) * [2.0, 1.0, 0.5] + [3.0, -2.0, 1.0]
    T = homogeneous(random_rotations(rng), rng.uniform(-5, 5, 3))
    return Scene(model, T, point_sigma=np.array([0.004, 0.01, 0.007]), point_weights=rng.uniform(0.2, 3, 12))


def _points_and_directions() -> Scene:
    # Few points and several directions, weighted, so that both kinds of feature carry the rotation (checked in the
    # test); direction noise differs per axis, which the tangent-plane projection must leave out exactly.
    rng = np.random.default_rng(11)
    directions = rng.standard_normal((6, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    return Scene(
        rng.uniform(-1, 1, (4, 3)) + np.array([2.0, 0.0, -1.0]),
        homogeneous(random_rotations(rng), rng.uniform(-3, 3, 3)),
        point_sigma=0.005,
        point_weights=rng.uniform(1, 3, 4),
        model_directions=directions,
        direction_weights=rng.uniform(0.2, 1, 6),
        direction_sigma=np.array([0.004, 0.008, 0.006]),
    )


# Which estimators a scene holds to the prediction, by their declared capabilities (docs/design.md, Sec. 9). With
# points alone every estimator minimises E (Sec. 3; `joint_optimum = False` only concerns directions, and the
# Table 3 config runs them all); weights need `supports_weights`; mixed features the joint minimiser.
SCENES: dict[str, tuple[Callable[[], Scene], Callable[[estimators.Estimator], bool]]] = {
    "table3": (_table3, lambda e: True),
    "random-weighted": (_random_weighted, lambda e: e.supports_weights),
    "points-directions": (_points_and_directions, lambda e: e.supports_directions and e.joint_optimum),
}


def _applicable(scene: str) -> list[str]:
    return [n for n in estimators.names() if SCENES[scene][1](estimators.get(n))]


def _parameters() -> list:
    """(scene, estimator) for every applicable registered estimator; one skipped test per unavailable plugin."""
    out = [pytest.param(s, n, id=f"{s}-{n}") for s in SCENES for n in _applicable(s)]
    for name, reason in estimators.unavailable().items():
        skip = pytest.mark.skip(reason=f"estimator {name!r} is not available: {reason}")
        out += [pytest.param(s, name, id=f"{s}-{name}", marks=skip) for s in SCENES]
    return out


COMPARISONS = len(STATISTICS) * sum(len(_applicable(s)) for s in SCENES)
LEVEL = ALPHA / COMPARISONS
"""Per-comparison two-sided level (Bonferroni)."""


def _interval(draws: int, level: float = LEVEL) -> tuple[float, float]:
    """Acceptance interval of s^2 / sigma^2 over `draws` samples: (n - 1) s^2 / sigma^2 ~ chi2(n - 1)."""
    dof = draws - 1
    return stats.chi2.ppf(level / 2, dof) / dof, stats.chi2.ppf(1 - level / 2, dof) / dof


@functools.cache
def _scene(name: str) -> tuple[Scene, dict]:
    scene = SCENES[name][0]()
    return scene, scene.measured(np.random.default_rng([2026, list(SCENES).index(name)]), DRAWS)


def _theta(R: np.ndarray) -> np.ndarray:
    """The rotation angle in radians, from the quaternion as experiments/kinds/montecarlo/run.py computes it."""
    r = rotation_to_quaternion(R)
    return 2 * np.arctan2(np.linalg.norm(r[..., :3], axis=-1), r[..., 3])


def _ratios(estimated: np.ndarray, T: np.ndarray, cov: np.ndarray) -> dict[str, float]:
    """s^2 / sigma_predicted^2 for each of STATISTICS, from estimates (draws, 4, 4) of the true transform T."""
    delta = Rotation.from_matrix(estimated[:, :3, :3] @ T[:3, :3].T).as_rotvec()  # estimated R = exp([delta]x) R
    error = np.concatenate([delta, estimated[:, :3, 3] - T[:3, 3]], axis=1)
    whitened = np.linalg.solve(np.linalg.cholesky(cov), error.T).T
    parameters = np.column_stack([estimated[:, :3, 3], _theta(estimated[:, :3, :3])])
    variances = [
        *(error.var(axis=0, ddof=1) / np.diag(cov)),
        *whitened.var(axis=0, ddof=1),
        *(parameters.var(axis=0, ddof=1) / pose_standard_deviations(cov, T) ** 2),
    ]
    return dict(zip(STATISTICS, variances, strict=True))


def _outside(ratios: dict[str, float], interval: tuple[float, float]) -> dict[str, float]:
    return {k: v for k, v in ratios.items() if not interval[0] <= v <= interval[1]}


@pytest.mark.parametrize(("scene_name", "name"), _parameters())
def test_monte_carlo_variances_match_the_prediction(scene_name, name):
    scene, measured = _scene(scene_name)
    cov = scene.predicted()
    interval = _interval(DRAWS)
    # First order only: the estimate is a smooth function of the noise whose linear part is exactly Gaussian with
    # the predicted covariance; the neglected terms are quadratic forms of the noise, whose covariance with the
    # linear part vanishes (odd Gaussian moments), so they change a variance by a relative O(epsilon^2). epsilon is
    # the rotation's sd in radians (SO(3) curves on the scale of 1 rad; a lever |R p0| turns a rotation error into
    # its own second-order term epsilon times the first) or the direction noise (normalisation). Table 3: sigma
    # 0.5 on a 322-unit part gives epsilon ~ 3e-3, epsilon^2 ~ 7e-6, against an interval half-width of ~0.085;
    # the other scenes reach epsilon ~ 8e-3 (the direction noise), epsilon^2 ~ 6e-5. The sample mean is
    # subtracted (ddof 1), so the O(sigma^2) bias of the mean does not enter.
    epsilon = max(np.sqrt(np.linalg.eigvalsh(cov[:3, :3])[-1]), np.max(scene.direction_sigma))
    assert epsilon**2 < 1e-2 * (interval[1] - interval[0]) / 2, f"not in the first-order regime: {epsilon=:.2g}"
    if scene.model_directions is not None:  # both noises matter, or this scene would not test the directions'
        from_points = np.trace(scene.predicted(direction_sigma=0.0)[:3, :3]) / np.trace(cov[:3, :3])
        assert 0.2 < from_points < 0.8, f"share of the rotation's variance from the point noise: {from_points:.2f}"
    estimated = estimators.get(name).estimate(**scene.features(), **measured)
    outside = _outside(_ratios(estimated, scene.T, cov), interval)
    assert not outside, f"{name}: s^2 / predicted variance outside [{interval[0]:.4f}, {interval[1]:.4f}]: {outside}"


def test_a_wrong_noise_level_is_rejected():
    # Predicting with sigma 0.55 instead of the true 0.5 scales every predicted variance by 1.21, so each ratio is
    # chi2(n - 1) / (n - 1) / 1.21: it is missed only if chi2(n - 1) / (n - 1) lands in 1.21 x the interval. With
    # n = 6000 that is P(Z > ~5.8) = 3e-9 per comparison, 5e-8 for all 16 together: the power is essentially 1.
    scene, measured = _scene("table3")
    interval = _interval(DRAWS)
    scale, dof = (0.55 / 0.5) ** 2, DRAWS - 1
    miss = stats.chi2.cdf(scale * interval[1] * dof, dof) - stats.chi2.cdf(scale * interval[0] * dof, dof)
    assert len(STATISTICS) * miss < 1e-6, f"too few draws for the power claimed: miss {miss:.2g} per comparison"
    estimated = estimators.get("dq").estimate(**scene.features(), **measured)
    ratios = _ratios(estimated, scene.T, scene.predicted(point_sigma=0.55))
    assert _outside(ratios, interval) == ratios, f"accepted despite a 10% wrong sigma: {ratios}"


# Rounding-level comparisons.


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def _explicit(
    model_points,
    T,
    point_weights=None,
    point_sigma=1.0,
    model_directions=None,
    direction_weights=None,
    direction_sigma=0.0,
):
    """The sandwich from explicit Jacobians J_j = [-[R p0_j]x, I], K_i = [-[R n0_i]x, 0], the direction noise
    projected onto the tangent plane P_i = I - n_i n_i^T: returns (covariance, H, noise)."""
    R = T[:3, :3]
    b = np.ones(len(model_points)) if point_weights is None else point_weights
    S_p = np.diag(np.broadcast_to(np.square(point_sigma), 3))
    H, noise = np.zeros((6, 6)), np.zeros((6, 6))
    for p0, weight in zip(model_points, b, strict=True):
        J = np.hstack([-K(R @ p0), np.eye(3)])
        H += weight * J.T @ J
        noise += weight**2 * J.T @ S_p @ J
    if model_directions is not None:
        a = np.ones(len(model_directions)) if direction_weights is None else direction_weights
        S_n = np.diag(np.broadcast_to(np.square(direction_sigma), 3))
        for n0, weight in zip(model_directions, a, strict=True):
            n = R @ n0
            J, P = np.hstack([-K(n), np.zeros((3, 3))]), np.eye(3) - np.outer(n, n)
            H += weight * J.T @ J
            noise += weight**2 * J.T @ P @ S_n @ P @ J
    inverse = np.linalg.inv(H)
    return inverse @ noise @ inverse, H, noise


def _rounding(H: np.ndarray, noise: np.ndarray, n_features: int) -> float:
    """How far rounding can move H^-1 N H^-1, normwise: a sum of n terms errs by gamma_n, an inverse by cond(H) eps
    relative, so (n + 8) eps cond(H) |H^-1|^2 |N| with tests/rounding.py's constant."""
    inverse = np.linalg.inv(H)
    return float(
        rotation_bound(n_features, np.linalg.cond(H)) * np.linalg.norm(inverse, 2) ** 2 * np.linalg.norm(noise, 2)
    )


def _assert_close(actual: np.ndarray, expected: np.ndarray, bound: float) -> None:
    difference = np.abs(np.asarray(actual) - expected).max()
    assert difference <= bound, f"differ by {difference:.3g}, {difference / bound:.3g} times the rounding bound"


def _random_scene(rng, n=9, n_directions=0, offset=2.0) -> dict:
    """Points of order one about `offset` from the model origin, a random pose, weights, per-axis sigmas."""
    inputs = {
        "model_points": rng.uniform(-1, 1, (n, 3)) + offset * _unit(rng.standard_normal(3)),
        "transform": homogeneous(random_rotations(rng), rng.uniform(-3, 3, 3)),
        "point_weights": rng.uniform(0.2, 3, n),
        "point_sigma": rng.uniform(0.5, 2, 3),
    }
    if n_directions:
        inputs |= {
            "model_directions": _unit(rng.standard_normal((n_directions, 3))),
            "direction_weights": rng.uniform(0.2, 3, n_directions),
            "direction_sigma": rng.uniform(0.5, 2, 3),
        }
    return inputs


def _explicit_of(inputs: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    args = dict(inputs)
    return _explicit(args.pop("model_points"), args.pop("transform"), **args)


def _n_features(inputs: dict) -> int:
    return len(inputs["model_points"]) + len(inputs.get("model_directions", ()))


def _scipy_case(rng, case: str):
    """(our inputs, scipy's align_vectors arguments a, b, weights, and the factor c with cov = c S)."""
    T = homogeneous(random_rotations(rng), rng.uniform(-3, 3, 3))
    R, sigma = T[:3, :3], 0.3
    if case == "points":
        # Points alone, equal weights: the rotation block is sigma^2 (sum [R (p0 - c0)]x^T [R (p0 - c0)]x)^-1, the
        # information with the translation eliminated, so scipy is given the centred points.
        model = rng.uniform(-1, 1, (9, 3)) + np.array([1.5, -1.0, 0.5])
        centred = model - model.mean(axis=0)
        return dict(model_points=model, transform=T, point_sigma=sigma), centred @ R.T, centred, None, sigma**2
    directions = _unit(rng.standard_normal((7, 3)))
    # One point at the model origin fixes the translation and adds nothing to the rotation: its lever R 0 is zero,
    # so the rotation block is the directions' alone.
    ours = dict(model_points=np.zeros((1, 3)), transform=T, model_directions=directions, direction_sigma=sigma)
    if case == "directions":
        return ours, directions @ R.T, directions, None, sigma**2
    # scipy's weights are inverse variances (the covariance is S times the harmonic mean of the variances); ours
    # weight the cost, with the noise given apart. A weight k as an inverse variance is k independent unit-weight
    # observations: our directions repeated k times against scipy's weight k, variances sigma^2 / k.
    k = rng.integers(1, 4, len(directions))
    ours["model_directions"] = np.repeat(directions, k, axis=0)
    return ours, directions @ R.T, directions, k.astype(float), sigma**2 / k.mean()


@pytest.mark.parametrize("case", ["directions", "points", "inverse-variance-weights"])
def test_rotation_block_matches_scipy_align_vectors_sensitivity(rng, case):
    ours, a, b, weights, factor = _scipy_case(rng, case)
    rotation, _, sensitivity = Rotation.align_vectors(a, b, weights, return_sensitivity=True)
    R = ours["transform"][:3, :3]
    # align_vectors finds C with a ~ C b: a is our measured frame (its "frame A"), b the model frame, and its
    # rotation error is "a small rotation vector of frame A", our delta (estimated R = exp([delta]x) R).
    s = np.linalg.svd((a.T * (1.0 if weights is None else weights)) @ b, compute_uv=False)
    assert rotation_error(rotation.as_matrix(), R) <= rotation_bound(len(a), s[0] / (s[1] + s[2]))
    expected = factor * sensitivity
    # A model-frame convention would read R^T S R instead; the rotation is generic, so the test tells them apart.
    assert np.abs(R.T @ expected @ R - expected).max() > 1e-3 * np.abs(expected).max()
    cov = covariance(**ours)
    _, H, noise = _explicit_of(ours)
    _assert_close(cov[:3, :3], expected, 2 * _rounding(H, noise, _n_features(ours)))
    if case == "inverse-variance-weights":  # k as our weight scales the cost, not the noise: the sandwich differs
        single = dict(ours, model_directions=b, direction_weights=weights)
        assert np.abs(covariance(**single)[:3, :3] - expected).max() > 1e-3 * np.abs(expected).max()


# Exact properties.


@pytest.mark.parametrize("n_directions", [0, 5])
def test_equals_the_explicit_jacobian_sandwich(rng, n_directions):
    inputs = _random_scene(rng, n_directions=n_directions)
    expected, H, noise = _explicit_of(inputs)
    _assert_close(covariance(**inputs), expected, 2 * _rounding(H, noise, _n_features(inputs)))


@pytest.mark.parametrize("n_directions", [0, 5])
def test_inverse_variance_weights_give_the_inverse_information(rng, n_directions):
    # The Cramer-Rao case: weights 1 / sigma^2 make the sandwich H^-1, H = sum J^T J / sigma^2 built explicitly.
    point_sigma, direction_sigma = 0.7, 0.05
    inputs = _random_scene(rng, n_directions=n_directions)
    inputs |= {"point_sigma": point_sigma, "point_weights": np.full(len(inputs["model_points"]), point_sigma**-2)}
    if n_directions:
        inputs |= {"direction_sigma": direction_sigma, "direction_weights": np.full(n_directions, direction_sigma**-2)}
    _, H, noise = _explicit_of(inputs)
    _assert_close(covariance(**inputs), np.linalg.inv(H), 2 * _rounding(H, noise, _n_features(inputs)))


@pytest.mark.parametrize("k", [1e-3, 7.0, 1e5])
def test_scaling_all_weights_leaves_the_covariance(rng, k):
    inputs = _random_scene(rng, n_directions=3)
    scaled = dict(inputs, point_weights=k * inputs["point_weights"], direction_weights=k * inputs["direction_weights"])
    _, H, noise = _explicit_of(inputs)
    _assert_close(covariance(**scaled), covariance(**inputs), 2 * _rounding(H, noise, _n_features(inputs)))


@pytest.mark.parametrize("batched", ["everything", "transform-only", "features-only"])
def test_a_batch_equals_single_calls(rng, batched):
    # A model shared by a batch is passed once (docs/design.md, Sec. 2): the features, the transform or both
    # carry the batch dimension.
    batch, n = 5, 8
    features = {
        "model_points": rng.uniform(-1, 1, (batch, n, 3)),
        "point_weights": rng.uniform(0.2, 3, (batch, n)),
        "model_directions": _unit(rng.standard_normal((batch, 2, 3))),
        "direction_weights": rng.uniform(0.2, 3, (batch, 2)),
    }
    T = homogeneous(random_rotations(rng, (batch,)), rng.uniform(-3, 3, (batch, 3)))
    if batched == "transform-only":
        features = {k: v[0] for k, v in features.items()}
    if batched == "features-only":
        T = T[0]
    sigmas = {"point_sigma": [0.1, 0.2, 0.3], "direction_sigma": 0.01}
    result = covariance(**features, transform=T, **sigmas)
    assert result.shape == (batch, 6, 6)
    for i in range(batch):
        single = features if batched == "transform-only" else {k: v[i] for k, v in features.items()}
        single = {**single, "transform": T if batched == "features-only" else T[i], **sigmas}
        _, H, noise = _explicit_of(single)
        _assert_close(result[i], covariance(**single), 2 * _rounding(H, noise, n + 2))


@pytest.mark.parametrize("weighted", [False, True])
def test_model_origin_at_the_centroid_gives_the_translation_covariance_of_a_mean(rng, weighted):
    # About the weighted centroid the translation decouples: dt is the weighted mean of the noise,
    # covariance sum b^2 S / (sum b)^2, sigma^2 / N I with equal weights.
    inputs = _random_scene(rng, n=11)
    b = inputs["point_weights"] if weighted else np.ones(11)
    model = inputs["model_points"]
    inputs |= {"model_points": model - b @ model / b.sum(), "point_weights": b if weighted else None}
    expected = (b**2).sum() / b.sum() ** 2 * np.diag(np.square(inputs["point_sigma"]))
    _, H, noise = _explicit_of(inputs)
    _assert_close(covariance(**inputs)[3:, 3:], expected, 2 * _rounding(H, noise, 11))
    if not weighted:  # one sigma: the noise is sigma^2 H, so the covariance sigma^2 H^-1 is block-diagonal too
        scalar = dict(inputs, point_sigma=0.4)
        cov = covariance(**scalar)
        _, H, noise = _explicit_of(scalar)
        _assert_close(cov[3:, 3:], 0.4**2 / 11 * np.eye(3), 2 * _rounding(H, noise, 11))
        _assert_close(cov[:3, 3:], np.zeros((3, 3)), 2 * _rounding(H, noise, 11))


def test_is_symmetric_positive_semidefinite(rng):
    for _ in range(20):
        inputs = _random_scene(rng, n=int(rng.integers(3, 20)), n_directions=int(rng.integers(0, 4)))
        cov = covariance(**inputs)
        _, H, noise = _explicit_of(inputs)
        bound = _rounding(H, noise, _n_features(inputs))
        _assert_close(cov, cov.T, bound)
        assert np.linalg.eigvalsh(cov)[0] >= -bound


def test_per_axis_sigma_repeating_a_scalar_is_the_scalar(rng):
    inputs = _random_scene(rng, n_directions=3)
    scalar = covariance(**dict(inputs, point_sigma=0.3, direction_sigma=0.02))
    np.testing.assert_array_equal(covariance(**dict(inputs, point_sigma=[0.3] * 3, direction_sigma=[0.02] * 3)), scalar)


def test_far_from_the_origin_the_rotation_block_keeps_its_accuracy(rng):
    # The rotation block does not depend on the model origin. Raw moments about the origin cancel to a relative
    # eps (offset / spread)^2 times cond(H) (an earlier version: 8e-4 at an offset of 1e6, and collinear points
    # there went undetected); about the weighted centroid only the centring's eps offset / spread is lost.
    offset = 1e6
    inputs = _random_scene(rng, n=20, offset=0.0)
    _, H, noise = _explicit_of(inputs)
    centred = inputs["model_points"] - inputs["point_weights"] @ inputs["model_points"] / inputs["point_weights"].sum()
    spread = np.sqrt(np.linalg.eigvalsh(centred.T @ centred / 20)[0])  # the smallest radius of gyration
    near = covariance(**inputs)
    far = covariance(**dict(inputs, model_points=inputs["model_points"] + offset * _unit(rng.standard_normal(3))))
    _assert_close(far[:3, :3], near[:3, :3], (1 + offset / spread) * 2 * _rounding(H, noise, 20))


def test_pose_standard_deviations_read_the_covariance():
    # x, y, z: the translation block's diagonal; theta moves by u . delta, u the rotation axis (3, 4, 6) / |.|.
    scene = _table3()
    cov = scene.predicted()
    u = _unit(np.array([3.0, 4.0, 6.0]))
    expected = np.concatenate([np.sqrt(np.diag(cov)[3:]), [np.sqrt(u @ cov[:3, :3] @ u)]])
    # The axis comes from the quaternion, a few eps relative over sin(theta / 2); the quadratic form adds a few eps.
    np.testing.assert_allclose(pose_standard_deviations(cov, scene.T), expected, rtol=16 * EPS / np.sin(np.pi / 10))


@pytest.mark.parametrize(
    "angle", [0.0, uncertainty.ANGLE_UNDEFINED / 2, np.pi, np.pi - uncertainty.ANGLE_UNDEFINED / 2]
)
def test_theta_has_no_standard_deviation_at_zero_or_a_half_turn(rng, angle):
    T = homogeneous(rotation_about(rng.standard_normal(3), angle), rng.uniform(-1, 1, 3))
    sd = pose_standard_deviations(covariance(rng.uniform(-1, 1, (6, 3)), T), T)
    assert np.isfinite(sd[:3]).all() and np.isnan(sd[3])


def test_theta_has_a_standard_deviation_just_off_zero(rng):
    T = homogeneous(rotation_about(rng.standard_normal(3), 2 * uncertainty.ANGLE_UNDEFINED), np.zeros(3))
    assert np.isfinite(pose_standard_deviations(covariance(rng.uniform(-1, 1, (6, 3)), T), T)).all()


# Bad input.


@pytest.fixture
def good(rng) -> dict:
    return dict(
        model_points=rng.uniform(-1, 1, (10, 3)),
        transform=homogeneous(random_rotations(rng), rng.uniform(-1, 1, 3)),
        model_directions=_unit(rng.standard_normal((4, 3))),
    )


def _with_nan(points: np.ndarray) -> np.ndarray:
    out = np.array(points, dtype=float)
    out[..., 3, 1] = np.nan
    return out


COLLINEAR = np.outer(np.linspace(-1, 2, 6), [1.0, 2.0, -0.5])


BAD_INPUT = {  # id: (change to a good input, error, what the message must say)
    "nan": (
        lambda p: p.update(model_points=_with_nan(p["model_points"])),
        InvalidInputError,
        "model_points contain NaN or infinite values",
    ),
    "nan-in-batch": (
        lambda p: p.update(model_points=np.stack([p["model_points"]] * 2 + [_with_nan(p["model_points"])])),
        InvalidInputError,
        r"problem \(2,\) of a batch of shape \(3,\): model_points contain NaN",
    ),
    "points-shape": (lambda p: p.update(model_points=p["model_points"][:, :2]), InvalidInputError, r"got \(10, 2\)"),
    "transform-shape": (
        lambda p: p.update(transform=p["transform"][:3, :3]),
        InvalidInputError,
        r"transform must have shape \(\.\.\., 4, 4\); got \(3, 3\)",
    ),
    "transform-nan": (
        lambda p: p.update(transform=np.full((4, 4), np.nan)),
        InvalidInputError,
        "transform contains NaN or infinite values",
    ),
    "negative-sigma": (
        lambda p: p.update(point_sigma=-0.1),
        InvalidInputError,
        "point_sigma must be finite and non-negative; got -0.1",
    ),
    "sigma-shape": (
        lambda p: p.update(point_sigma=[0.1, 0.2]),
        InvalidInputError,
        r"point_sigma must be a number or one per axis, shape \(3,\); got shape \(2,\)",
    ),
    "negative-direction-sigma": (
        lambda p: p.update(direction_sigma=[0.1, -1, 0]),
        InvalidInputError,
        "direction_sigma must be finite and non-negative",
    ),
    "infinite-direction-sigma": (
        lambda p: p.update(direction_sigma=np.inf),
        InvalidInputError,
        "direction_sigma must be finite",
    ),
    "reflection": (
        lambda p: p.update(transform=np.diag([-1.0, 1, 1, 1]) @ p["transform"]),
        InvalidInputError,
        r"upper-left 3x3 must be a rotation \(orthonormal, det \+1\)",
    ),
    "scaled-rotation": (
        lambda p: p.update(transform=np.diag([2.0, 2, 2, 1]) @ p["transform"]),
        InvalidInputError,
        "must be a rotation",
    ),
    "transposed-transform": (
        lambda p: p.update(transform=p["transform"].T),
        InvalidInputError,
        r"transform's bottom row must be \(0, 0, 0, 1\); got .* \(it looks transposed",
    ),
    "bottom-row-in-batch": (
        lambda p: p.update(
            transform=np.stack([p["transform"], p["transform"] @ np.diag([1.0, 1, 1, 2]), p["transform"]])
        ),
        InvalidInputError,
        r"problem \(1,\) of a batch of shape \(3,\): transform's bottom row must be \(0, 0, 0, 1\); got "
        r"\(0\.0, 0\.0, 0\.0, 2\.0\)$",
    ),
    "rotation-in-batch": (
        lambda p: p.update(
            transform=np.stack([p["transform"]] * 2 + [np.diag([1.0, 1, 1 + 2e-6, 1]) @ p["transform"]])
        ),
        InvalidInputError,
        r"problem \(2,\) of a batch of shape \(3,\): transform's upper-left 3x3 must be a rotation",
    ),
    "nan-transform-in-batch": (
        lambda p: p.update(transform=np.stack([p["transform"], np.full((4, 4), np.nan)])),
        InvalidInputError,
        r"problem \(1,\) of a batch of shape \(2,\): transform contains NaN",
    ),
    "complex-transform": (
        lambda p: p.update(transform=p["transform"].astype(complex)),
        InvalidInputError,
        "transform must hold real numbers; got dtype complex128",
    ),
    "masked-transform": (
        lambda p: p.update(transform=np.ma.masked_equal(p["transform"], 1.0)),
        InvalidInputError,
        "transform must not have masked entries",
    ),
    "ragged-transform": (
        lambda p: p.update(transform=[[1.0, 0, 0, 0], [0, 1, 0], [0, 0, 1, 0], [0, 0, 0, 1]]),
        InvalidInputError,
        "transform could not be read as an array",
    ),
    "complex-sigma": (
        lambda p: p.update(point_sigma=0.5 + 0j),
        InvalidInputError,
        "point_sigma must hold real numbers; got dtype complex128",
    ),
    "complex-sigma-per-axis": (
        lambda p: p.update(direction_sigma=np.array([0.1, 0.2, 0.3]) + 1e-3j),
        InvalidInputError,
        "direction_sigma must hold real numbers",
    ),
    "text-sigma": (lambda p: p.update(point_sigma="0.5"), InvalidInputError, "point_sigma must hold real numbers"),
    "complex-weights": (
        lambda p: p.update(point_weights=np.ones(10, dtype=complex)),
        InvalidInputError,
        "point_weights must hold real numbers",
    ),
    "weights-batch-does-not-broadcast": (
        lambda p: p.update(model_points=np.stack([p["model_points"]] * 3), point_weights=np.ones((2, 10))),
        InvalidInputError,
        r"point_weights of shape \(2, 10\) do not broadcast to the batch shape \(3,\)",
    ),
    "zero-weights": (lambda p: p.update(point_weights=np.zeros(10)), InvalidInputError, "point_weights are all zero"),
    "negative-weight": (
        lambda p: p.update(point_weights=-np.ones(10)),
        InvalidInputError,
        "point_weights must not be negative",
    ),
    "weights-shape": (lambda p: p.update(point_weights=np.ones(9)), InvalidInputError, "point_weights must have shape"),
    "non-unit-direction": (
        lambda p: p.update(model_directions=2 * p["model_directions"]),
        InvalidInputError,
        "model_directions must be unit vectors",
    ),
    "batches-do-not-broadcast": (
        lambda p: p.update(model_points=np.stack([p["model_points"]] * 3), transform=np.stack([p["transform"]] * 2)),
        InvalidInputError,
        r"do not broadcast: features \(3,\), transform \(2, 4, 4\)",
    ),
    "collinear": (
        lambda p: p.update(model_points=COLLINEAR, model_directions=None),
        DegenerateInputError,
        r"the features leave a rotation unconstrained \(points on one line",
    ),
    "collinear-far-from-origin": (
        lambda p: p.update(model_points=COLLINEAR + 1e6, model_directions=None),
        DegenerateInputError,
        "points on one line",
    ),
    "collinear-direction-along-the-line": (
        lambda p: p.update(model_points=COLLINEAR, model_directions=_unit(COLLINEAR[-1:])),
        DegenerateInputError,
        "points on one line",
    ),
    "no-points": (
        lambda p: p.update(model_points=np.zeros((0, 3))),
        DegenerateInputError,
        "no point has a positive weight, so nothing fixes the translation",
    ),
    "coincident": (
        lambda p: p.update(model_points=np.ones((5, 3)), model_directions=None),
        DegenerateInputError,
        "leave a rotation unconstrained",
    ),
}


@pytest.mark.parametrize(("change", "error", "message"), list(BAD_INPUT.values()), ids=list(BAD_INPUT))
def test_bad_input_gets_a_clear_error(good, change, error, message):
    inputs = dict(good)
    change(inputs)
    with pytest.raises(error, match=message):
        covariance(**{k: v for k, v in inputs.items() if v is not None})


def test_collinear_points_with_a_direction_off_their_line_are_determined(good):
    inputs = dict(good, model_points=COLLINEAR, model_directions=_unit(np.array([[0.0, 1.0, 1.0]])))
    inputs["direction_sigma"] = 0.01
    expected, H, noise = _explicit_of(inputs)
    cov = covariance(**inputs)
    assert np.isfinite(cov).all()
    _assert_close(cov, expected, 2 * _rounding(H, noise, _n_features(inputs)))


POSE_BAD_INPUT = {  # id: (covariance, transform) from a good pair, what the message must say
    "covariance-shape": (lambda c, T: (c[:3, :3], T), r"covariance must have shape \(\.\.\., 6, 6\); got \(3, 3\)"),
    "batches-do-not-broadcast": (
        lambda c, T: (np.stack([c] * 3), np.stack([T] * 2)),
        r"do not broadcast: covariance \(3, 6, 6\), transform \(2, 4, 4\)",
    ),
    "complex-covariance": (lambda c, T: (c.astype(complex), T), "covariance must hold real numbers"),
    "nan-covariance-in-batch": (
        lambda c, T: (np.stack([c, np.full((6, 6), np.nan)]), T),
        r"problem \(1,\) of a batch of shape \(2,\): covariance contains NaN",
    ),
    "negative-variance": (lambda c, T: (c - 2 * np.diag(np.diag(c)), T), "covariance has a negative variance"),
    "transposed-transform": (lambda c, T: (c, T.T), "transform's bottom row must be"),
    "complex-transform": (lambda c, T: (c, T.astype(complex)), "transform must hold real numbers"),
}


@pytest.mark.parametrize(("change", "message"), list(POSE_BAD_INPUT.values()), ids=list(POSE_BAD_INPUT))
def test_pose_standard_deviations_reject_bad_input(good, change, message):
    T = good["transform"]
    with pytest.raises(InvalidInputError, match=message):
        pose_standard_deviations(*change(covariance(good["model_points"], T), T))


@pytest.mark.parametrize("batched", ["covariance", "transform"])
def test_pose_standard_deviations_broadcast_a_shared_covariance_or_transform(rng, batched):
    # A covariance shared by several transforms, or the reverse: each row is that pair's single call.
    T = homogeneous(random_rotations(rng, (3,)), rng.uniform(-1, 1, (3, 3)))
    cov = covariance(rng.uniform(-1, 1, (3, 8, 3)), T)
    pairs = [(cov[i], T[0]) for i in range(3)] if batched == "covariance" else [(cov[0], T[i]) for i in range(3)]
    shared = pose_standard_deviations(cov, T[0]) if batched == "covariance" else pose_standard_deviations(cov[0], T)
    single = np.array([pose_standard_deviations(c, t) for c, t in pairs])
    np.testing.assert_array_equal(shared[:, :3], single[:, :3])  # square roots of the diagonal: exact operations
    # theta's variance u^T C u sums nine products in an order the batched and single einsum calls may choose
    # differently: gamma_9 relative to sum |u_i C_ij u_j|, halved by the square root, plus its rounding.
    u = np.array([_unit(rotation_to_quaternion(t[:3, :3])[:3]) for _, t in pairs])
    blocks = np.array([c[:3, :3] for c, _ in pairs])
    spread = np.einsum("ki,kij,kj->k", np.abs(u), np.abs(blocks), np.abs(u)) / np.einsum("ki,kij,kj->k", u, blocks, u)
    np.testing.assert_allclose(shared[:, 3], single[:, 3], rtol=(9 * spread.max() / 2 + 1) * EPS, atol=0)
