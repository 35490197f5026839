"""The conformance kit over every registered estimator, and proof that it catches a wrong one."""

import numpy as np
import pytest

from rigidbench import estimators
from rigidbench.estimators import PluginUnavailableError, dualquat
from rigidbench.estimators.checks import CHECKS, applicable_checks, parametrize_with_checks, run_checks
from rigidbench.estimators.conditioning import assess_matrix
from rigidbench.estimators.geometry import homogeneous
from rigidbench.estimators.linalg import rotation_quaternion
from rigidbench.estimators.registry import Estimator, as_estimator, bundled_names

# The compiled path and the numpy reference are held to the same tests (conftest.each_backend).
pytestmark = pytest.mark.usefixtures("each_backend")


@parametrize_with_checks(bundled_names())
def test_conformance(estimator, check):
    check(estimator)


def test_every_check_runs_on_some_built_in():
    covered = {check.__name__ for name in bundled_names() for check in applicable_checks(estimators.get(name))}
    assert covered >= {c.__name__ for c in CHECKS} - {"check_rejects_directions", "check_rejects_unequal_weights"}


class _PointsOnly:
    """Points-only SVD fit (a test object)."""

    reference = "test"
    supports_directions = False

    def estimate(self, model_points, measured_points, *, point_weights, **_):
        return _svd_fit(model_points, measured_points, point_weights)


def _parameters(decorator) -> dict[str, tuple]:
    """id -> (estimator, check) of a `parametrize_with_checks` decorator."""
    argnames, parameter_sets = decorator.mark.args
    assert argnames == "estimator, check"
    return {p.id: p.values for p in parameter_sets}


def test_parametrize_with_checks_takes_names_and_objects():
    parameters = _parameters(parametrize_with_checks(["dq", _PointsOnly()]))
    for name, estimator in (("dq", estimators.get("dq")), ("_PointsOnly", None)):
        ids = {i for i in parameters if i.startswith(f"{name}-")}
        given = {parameters[i][0] for i in ids}
        assert len(given) == 1 and isinstance(given.pop(), Estimator)
        if estimator is None:
            estimator = parameters[next(iter(ids))][0]
            assert estimator.origin == "parametrize_with_checks" and not estimator.supports_directions
        assert ids == {f"{name}-{c.__name__}" for c in applicable_checks(estimator)}
        assert all(parameters[f"{name}-{c.__name__}"][1] is c for c in applicable_checks(estimator))
    assert len(parameters) == len(applicable_checks(estimators.get("dq"))) + len(ids)
    # Each is chosen by the declared capabilities: directions are refused by the points-only object, used by dq.
    assert (
        "_PointsOnly-check_rejects_directions" in parameters and "_PointsOnly-check_uses_directions" not in parameters
    )
    assert "dq-check_uses_directions" in parameters and "dq-check_rejects_directions" not in parameters


def test_parametrize_with_checks_names_functions_and_classes_after_themselves():
    def plain_fit(model_points, measured_points, *, point_weights, **_):
        """Plain function fit (a test object)."""
        return _svd_fit(model_points, measured_points, point_weights)

    plain_fit.reference = "test"
    parameters = _parameters(parametrize_with_checks([plain_fit, _PointsOnly, estimators.get("arun-svd")]))
    assert {i.split("-check_")[0] for i in parameters} == {"plain_fit", "_PointsOnly", "arun-svd"}
    estimator = parameters["plain_fit-check_proper_rotation"][0]
    assert estimator.summary == "Plain function fit (a test object)." and estimator.supports_weights


def test_parametrize_with_checks_skips_an_unavailable_plugin():
    class NeedsAbsentLibrary:
        summary, reference = "needs a library that is not installed", "test"

        def __init__(self):
            raise PluginUnavailableError("not_installed_library is missing")

    (parameter,) = parametrize_with_checks([NeedsAbsentLibrary]).mark.args[1]
    assert parameter.id == "NeedsAbsentLibrary-unavailable"
    assert "not_installed_library is missing" in parameter.marks[0].kwargs["reason"]


def test_parametrize_with_checks_refuses_an_unknown_name():
    with pytest.raises(KeyError, match="no estimator named 'nope'; available: arun-svd"):
        parametrize_with_checks(["nope"])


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


def _trusts_nearly_parallel_directions(m):
    """The separate solve as it once was: the directions whenever their gap beats rounding, however small."""
    H = np.where(
        ~assess_matrix(m.direction_cross, m.features, m.direction_weight).undetermined[..., None, None],
        m.direction_cross,
        m.centred_cross,
    )
    R = dualquat.rotation_matrix(rotation_quaternion(dualquat.product_sum(np.swapaxes(H, -1, -2)), H))
    return homogeneous(R, m.translation(R))


def test_kit_catches_a_separate_solve_that_trusts_nearly_parallel_directions():
    flags = {"supports_directions": True, "joint_optimum": False, "takes": "moments"}
    labels = {"origin": "test", "reference": "test", "summary": "test"}
    estimator = as_estimator(_trusts_nearly_parallel_directions, "trusting", **labels, **flags)
    failed = {r.check for r in run_checks(estimator) if not r.passed}
    assert failed == {"check_does_not_trust_nearly_parallel_directions"}


def _identity(model_points, measured_points, point_weights=None, model_directions=None, **_):
    """A solver that ignores its data: a valid transform, almost always the wrong one."""
    return np.broadcast_to(np.eye(4), (*np.shape(model_points)[:-2], 4, 4)).copy()


@pytest.mark.parametrize(("directions", "weights"), [(False, True), (True, True), (False, False)])
def test_a_solver_answering_anything_valid_passes_every_framework_check(directions, weights):
    # What `[framework]` promises: the check's verdict is rigidbench's, whatever the plugin's solver returns.
    labels = {"origin": "test", "reference": "test", "summary": "test"}
    flags = {"supports_directions": directions, "supports_weights": weights, "joint_optimum": False}
    estimator = as_estimator(_identity, "identity", **labels, **flags)
    results = run_checks(estimator)
    framework = [r for r in results if r.framework]
    assert framework and all(r.passed for r in framework), [(r.check, r.detail) for r in framework if not r.passed]
    assert any(not r.passed for r in results if not r.framework)  # the others do judge the answers


def _modifies_directions(model_points, measured_points, point_weights, model_directions, **rest):
    model_directions *= 1.0 + 1e-9  # in place: the caller's own array
    return _identity(model_points, measured_points)


def test_a_solver_writing_into_its_arrays_fails_outside_the_framework():
    labels = {"origin": "test", "reference": "test", "summary": "test"}
    estimator = as_estimator(_modifies_directions, "writer", **labels, supports_directions=True, joint_optimum=False)
    (result,) = [r for r in run_checks(estimator) if r.check == "check_does_not_modify_inputs"]
    assert not result.passed and not result.framework and "model_directions" in result.detail


def _reflects_on_mirrored_sets(model_points, measured_points, point_weights):
    T = _svd_fit(model_points, measured_points, point_weights)
    T[..., :3, 2] *= np.where(np.linalg.det(T[..., :3, :3]) > 0, 1.0, np.nan)[..., None]  # non-finite there
    return T


def test_a_contract_breach_on_some_data_fails_those_checks_and_the_rest_still_run():
    labels = {"origin": "test", "reference": "test", "summary": "test"}
    estimator = as_estimator(_reflects_on_mirrored_sets, "mirror-nan", **labels)
    results = run_checks(estimator)
    assert all(r.run for r in results)
    breached = [r for r in results if "EstimatorContractError" in r.detail]
    assert breached and len(breached) < len(results) and any(r.passed for r in results)


def test_an_answer_of_the_wrong_shape_stops_the_kit():
    labels = {"origin": "test", "reference": "test", "summary": "test"}
    estimator = as_estimator(lambda model_points, measured_points, point_weights: np.eye(3), "flat", **labels)
    results = run_checks(estimator)
    assert [r.run for r in results] == [True] + [False] * (len(results) - 1)
    assert "EstimatorShapeError" in results[0].detail and not results[0].passed
