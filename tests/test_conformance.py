"""The conformance kit over every registered estimator, and proof that it catches a wrong one."""

import numpy as np
import pytest

import estimators
from estimators.checks import CHECKS, applicable_checks, run_checks
from estimators.registry import as_estimator

PAIRS = [(name, check) for name in estimators.names() for check in applicable_checks(estimators.get(name))]


@pytest.mark.parametrize(("name", "check"), PAIRS, ids=[f"{n}-{c.__name__}" for n, c in PAIRS])
def test_conformance(name, check):
    check(estimators.get(name))


def test_every_check_runs_on_some_built_in():
    covered = {check.__name__ for _, check in PAIRS}
    assert covered >= {c.__name__ for c in CHECKS} - {"check_rejects_directions", "check_rejects_unequal_weights"}


def _svd_fit(model_points, measured_points, point_weights):
    w = point_weights[..., None]
    c0 = (w * model_points).sum(-2) / w.sum(-2)
    c = (w * measured_points).sum(-2) / w.sum(-2)
    U, _, Vt = np.linalg.svd(
        np.swapaxes((model_points - c0[..., None, :]) * w, -1, -2) @ (measured_points - c[..., None, :])
    )
    R = np.swapaxes(Vt, -1, -2) @ np.swapaxes(U, -1, -2)
    T = np.zeros((*R.shape[:-2], 4, 4))
    T[..., :3, :3], T[..., :3, 3], T[..., 3, 3] = R, c - (R @ c0[..., None])[..., 0], 1
    return T


def _transposed_rotation(model_points, measured_points, point_weights):
    T = _svd_fit(model_points, measured_points, point_weights)
    T[..., :3, :3] = np.swapaxes(T[..., :3, :3], -1, -2)
    return T


def _ignores_weights(model_points, measured_points, point_weights):
    return _svd_fit(model_points, measured_points, np.ones_like(point_weights))


def test_kit_passes_a_correct_points_only_plugin():
    estimator = as_estimator(_svd_fit, "plain-svd", origin="test", reference="test", summary="test")
    failures = [r for r in run_checks(estimator) if not r.passed]
    # A plain SVD without the reflection fix is the one known flaw it has; the lopsided (planar) sets show it too.
    assert [r.check for r in failures] == ["check_proper_rotation", "check_lopsided_weights"]
    assert "det R = -1" in failures[0].detail


@pytest.mark.parametrize(
    ("solver", "expected_failures"),
    [
        (_transposed_rotation, {"check_exact_on_noise_free_points", "check_minimises_point_cost"}),
        (
            _ignores_weights,
            {
                "check_zero_weight_drops_pair",
                "check_integer_weight_duplicates_pair",
                "check_minimises_weighted_point_cost",
            },
        ),
    ],
)
def test_kit_catches_wrong_answers(solver, expected_failures):
    estimator = as_estimator(solver, "wrong", origin="test", reference="test", summary="test")
    failed = {r.check for r in run_checks(estimator) if not r.passed}
    assert expected_failures <= failed
