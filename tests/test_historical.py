"""The historical SVD variants: each defect is real and as documented, and none is in a default set."""

import subprocess
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from rigidbench import estimators
from rigidbench.estimators.geometry import apply, homogeneous, rotation_about, rotation_error
from rigidbench.estimators.historical import no_reflection
from rigidbench.estimators.registry import builtin_names, bundled_names, historical_names
from rigidbench.experiments.cli import main

VARIANTS = [
    "historical-svd-float32",
    "historical-svd-no-reflection",
    "historical-svd-translation-first-point",
    "historical-svd-transposed",
    "historical-svd-transposed-translation",
    "historical-svd-uncentred",
]
R_TRUE = rotation_about([3.0, 4.0, 6.0], np.radians(36.0))  # Table 3's motion
T_TRUE = homogeneous(R_TRUE, [7.0, 8.0, 13.0])


def _problem(seed: int, noise: float = 0.0, batch: tuple[int, ...] = ()) -> tuple[np.ndarray, np.ndarray]:
    """Points in a box the Feeder's size with a corner at the origin (centroid far off the rotation axis)."""
    rng = np.random.default_rng(seed)
    model = rng.uniform(0.0, 1.0, (*batch, 12, 3)) * [322.0, 84.0, 151.0]
    return model, apply(T_TRUE, model) + noise * rng.standard_normal(model.shape)


def _estimate(name: str, model: np.ndarray, measured: np.ndarray) -> np.ndarray:
    return estimators.get(name).estimate(model, measured)


def _angle(T: np.ndarray) -> np.ndarray:
    return rotation_error(T[..., :3, :3], np.eye(3))


def test_variants_are_registered_marked_and_claim_no_capability():
    assert historical_names() == VARIANTS
    for name in VARIANTS:
        estimator = estimators.get(name)
        assert estimator.historical and estimator.summary.startswith("deliberately defective: ")
        assert not (estimator.supports_directions or estimator.supports_weights or estimator.joint_optimum)
        assert "Walker" in estimator.reference and "Arun" in estimator.reference


def test_no_default_set_contains_them():
    defaults = set(estimators.names()) | set(builtin_names()) | set(bundled_names())
    assert not defaults & set(VARIANTS)
    assert not any(estimators.get(name).historical for name in estimators.names())
    from rigidbench.experiments.runner import estimator_names  # what a config's estimators = "all" runs

    assert not set(estimator_names(SimpleNamespace(estimators="all"))) & set(VARIANTS)


def test_an_unknown_name_lists_the_variants_apart():
    with pytest.raises(KeyError, match=r"available: arun-svd, dq, .*\(historical variants: historical-svd-float32, "):
        estimators.get("nope")


def test_transposed_translation_keeps_the_rotation_and_transposes_it_in_the_translation():
    model, measured = _problem(1)
    T = _estimate("historical-svd-transposed-translation", model, measured)
    assert rotation_error(T[:3, :3], R_TRUE) < 1e-12
    c0, c = model.mean(axis=0), measured.mean(axis=0)
    np.testing.assert_allclose(T[:3, 3], c - R_TRUE.T @ c0, rtol=0, atol=1e-10)
    # Off by (R - R^T) c0 = 2 sin(theta) n x c0 from the true translation, though the data are noise-free.
    n = np.array([3.0, 4.0, 6.0]) / np.sqrt(61.0)
    np.testing.assert_allclose(T[:3, 3] - T_TRUE[:3, 3], 2 * np.sin(np.radians(36.0)) * np.cross(n, c0), atol=1e-10)


def test_transposed_returns_the_transpose_with_its_own_translation():
    model, measured = _problem(2)
    T = _estimate("historical-svd-transposed", model, measured)
    np.testing.assert_allclose(T[:3, :3], R_TRUE.T, rtol=0, atol=1e-13)
    assert abs(_angle(T) - np.radians(36.0)) < 1e-12  # the same angle about the reversed axis: 2 theta off
    assert abs(rotation_error(T[:3, :3], R_TRUE) - np.radians(72.0)) < 1e-12
    translation = _estimate("historical-svd-transposed-translation", model, measured)[:3, 3]
    np.testing.assert_allclose(T[:3, 3], translation, rtol=0, atol=1e-10)


def test_uncentred_differs_with_a_translation_and_agrees_with_both_centroids_at_the_origin():
    model, measured = _problem(3)
    T = _estimate("historical-svd-uncentred", model, measured)
    assert rotation_error(T[:3, :3], R_TRUE) > 1e-3, "noise-free data, c0 and t nonzero: the rotation must be off"
    # Noise-free with zero translation, sum p0 p^T = (sum p0 p0^T) R^T: the true rotation, as documented.
    assert rotation_error(_estimate("historical-svd-uncentred", model, model @ R_TRUE.T)[:3, :3], R_TRUE) < 1e-12
    noisy_model, noisy = _problem(4, noise=5.0)
    noisy_model, noisy = noisy_model - noisy_model.mean(axis=0), noisy - noisy.mean(axis=0)
    reference = _estimate("arun-svd", noisy_model, noisy)
    np.testing.assert_allclose(_estimate("historical-svd-uncentred", noisy_model, noisy), reference, atol=1e-10)


def test_no_reflection_returns_the_mirror_the_correction_removes():
    model, measured = _problem(5, noise=0.5)
    np.testing.assert_allclose(
        _estimate("historical-svd-no-reflection", model, measured),
        _estimate("arun-svd", model, measured),
        rtol=0,
        atol=1e-10,
    )
    mirrored = apply(T_TRUE, model * [1.0, 1.0, -1.0])
    R = no_reflection.solve(estimators.validate(model, mirrored).moments)[:3, :3]
    assert np.isclose(np.linalg.det(R), -1.0) and np.allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.isclose(np.linalg.det(_estimate("arun-svd", model, mirrored)[:3, :3]), 1.0)
    with pytest.raises(estimators.EstimatorContractError, match=r"historical-svd-no-reflection.*reflection"):
        _estimate("historical-svd-no-reflection", model, mirrored)


def test_float32_is_exact_to_single_precision_only():
    model, measured = _problem(6)
    T = _estimate("historical-svd-float32", model, measured)
    error = max(rotation_error(T[:3, :3], R_TRUE), np.abs(T[:3, 3] - T_TRUE[:3, 3]).max() / 322.0)
    assert 1e-9 < error < 1e-5, f"relative error {error:.3g}: float32 rounding is about 1e-7"
    exact = _estimate("arun-svd", model, measured)
    assert rotation_error(exact[:3, :3], R_TRUE) < 1e-14


def test_first_point_keeps_the_rotation_and_takes_the_translation_from_the_first_pair():
    model, measured = _problem(7)
    np.testing.assert_allclose(_estimate("historical-svd-translation-first-point", model, measured), T_TRUE, atol=1e-10)
    model, measured = _problem(8, noise=0.5)
    T = _estimate("historical-svd-translation-first-point", model, measured)
    R = _estimate("arun-svd", model, measured)[:3, :3]
    assert rotation_error(T[:3, :3], R) < 1e-12
    np.testing.assert_allclose(T[:3, 3], measured[0] - R @ model[0], rtol=0, atol=1e-10)


@pytest.mark.parametrize("name", VARIANTS)
def test_a_batch_equals_the_loop(name):
    model, measured = _problem(9, noise=0.5, batch=(3, 2))
    batch = _estimate(name, model, measured)
    loop = np.array([[_estimate(name, model[i, j], measured[i, j]) for j in range(2)] for i in range(3)])
    np.testing.assert_allclose(batch, loop, rtol=0, atol=1e-4 if name == "historical-svd-float32" else 1e-10)


def test_the_variants_that_keep_the_rotation_angle_by_construction():
    # Table 3 reports only theta for the rotation: these keep it exactly, the transposed one by reversing the axis.
    model, measured = _problem(10, noise=0.5, batch=(20,))
    theta = _angle(_estimate("arun-svd", model, measured))
    for name in (
        "historical-svd-transposed",
        "historical-svd-transposed-translation",
        "historical-svd-translation-first-point",
        "historical-svd-no-reflection",
    ):
        np.testing.assert_allclose(_angle(_estimate(name, model, measured)), theta, rtol=0, atol=1e-12, err_msg=name)
    assert np.abs(_angle(_estimate("historical-svd-uncentred", model, measured)) - theta).max() > 1e-6


def test_rigidbench_list_shows_them_only_when_asked(capsys):
    assert main(["list"]) == 0
    assert not any(name in capsys.readouterr().out for name in VARIANTS)
    assert main(["list", "--historical"]) == 0
    out = capsys.readouterr().out
    for name in VARIANTS:
        assert f"\n{name} " in "\n" + out
    assert out.count("[historical, deliberately defective; points only;") == len(VARIANTS)
    assert "\narun-svd " not in "\n" + out


def test_rigidbench_check_leaves_them_out_by_default(capsys, monkeypatch):
    checked = []
    monkeypatch.setattr("rigidbench.experiments.cli.run_checks", lambda estimator: checked.append(estimator.name) or [])
    assert main(["check"]) == 0
    assert checked == estimators.names()
    assert main(["check", "historical-svd-transposed"]) == 0  # by name, as any estimator
    assert checked[-1] == "historical-svd-transposed"


def test_a_variant_is_used_without_loading_the_plugins():
    code = (
        "import sys, numpy as np\nfrom rigidbench import estimators\n"
        "a = np.random.default_rng(0).standard_normal((10, 3))\n"
        "estimators.get('historical-svd-transposed').estimate(a, a + 1)\n"
        "estimators.get('dq').estimate(a, a + 1)\n"
        "assert not estimators.registry.REGISTRY._entry_points_loaded, 'the plugins were loaded'\n"
        "assert 'open3d' not in sys.modules, 'open3d imported'\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
