"""`dq` against the literal transcription of the paper's Steps 1-4 (tests/paper_oracle.py)."""

import numpy as np
import pytest
from paper_oracle import dq_paper

from rigidbench import estimators
from rigidbench.estimators.geometry import apply, cost, random_rotations

# The compiled path and the numpy reference are held to the same tests (conftest.each_backend).
pytestmark = pytest.mark.usefixtures("each_backend")


def _problem(rng, n_points, n_directions, noise):
    R, t = random_rotations(rng), rng.uniform(-5, 5, 3)
    model = rng.uniform(-3, 3, (n_points, 3))
    measured = model @ R.T + t + noise * rng.standard_normal((n_points, 3))
    directions = rng.standard_normal((n_directions, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    measured_dirs = directions @ R.T + noise * rng.standard_normal((n_directions, 3))
    measured_dirs /= np.linalg.norm(measured_dirs, axis=1, keepdims=True)
    return dict(
        model_points=model,
        measured_points=measured,
        model_directions=directions,
        measured_directions=measured_dirs,
        point_weights=rng.uniform(0.5, 2, n_points),
        direction_weights=rng.uniform(0.5, 2, n_directions),
    )


@pytest.mark.parametrize(
    ("n_points", "n_directions", "noise"),
    [(3, 0, 0.0), (5, 0, 0.3), (30, 0, 0.5), (4, 4, 0.1), (10, 10, 0.2), (1, 3, 0.05)],
)
def test_dq_matches_literal_paper_algorithm(rng, n_points, n_directions, noise):
    inputs = _problem(rng, n_points, n_directions, noise)
    if n_directions == 0:
        inputs = {k: v for k, v in inputs.items() if "direction" not in k}
    expected, *_ = dq_paper(**inputs)
    np.testing.assert_allclose(estimators.get("dq").estimate(**inputs), expected, atol=1e-11)


def test_residual_is_constant_minus_largest_eigenvalue(rng):
    # Eq. 50: E = constant - lambda_1, where the paper's E is the suite's one cost (beta = 4 b).
    inputs = _problem(rng, 8, 5, 0.3)
    T, _, largest, constant = dq_paper(**inputs)
    assert cost(T, **inputs) == pytest.approx(constant - largest, rel=1e-9)


def test_half_scaled_positions_need_beta_four_b_when_directions_are_mixed(rng):
    # With beta = b instead of 4 b the paper's cost weighs points a quarter as much: a different answer.
    inputs = _problem(rng, 6, 6, 0.3)
    unscaled = dict(inputs, point_weights=inputs["point_weights"] / 4)
    T_dq = estimators.get("dq").estimate(**inputs)
    T_unscaled, *_ = dq_paper(**unscaled)
    assert np.abs(T_dq - T_unscaled).max() > 1e-4
    assert cost(T_dq, **inputs) < cost(T_unscaled, **inputs)


def test_oracle_recovers_noise_free_motion(rng):
    # The oracle itself is right: noise-free data give back the motion.
    inputs = _problem(rng, 6, 2, 0.0)
    T, *_ = dq_paper(**inputs)
    np.testing.assert_allclose(apply(T, inputs["model_points"]), inputs["measured_points"], atol=1e-12)
