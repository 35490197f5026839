"""The plugin's test suite: rigidbench's conformance kit on each estimator, and what is particular to this plugin.

Run it after installing the plugin (its entry points are what rigidbench finds):

    pip install ./examples/rigidbench-example-plugin
    python -m pytest examples/rigidbench-example-plugin/tests
"""

from importlib import metadata

import numpy as np
import pytest
from rigidbench_example_plugin import WeightedKabsch, horn_quaternion, moments_kernel

from rigidbench import estimators
from rigidbench.estimators.checks import parametrize_with_checks
from rigidbench.estimators.geometry import random_rotations, rotation_error

NAMES = ["kabsch-example", "horn-example", "kabsch-numba-example"]


# Through the entry points, as rigidbench's experiments see the plugin (kabsch-numba-example is skipped, with the
# reason, where numba is not installed).
@parametrize_with_checks(NAMES)
def test_conformance(estimator, check):
    check(estimator)


# The same kit straight on the objects, as an author checks a class before giving it an entry point.
@parametrize_with_checks([WeightedKabsch(), horn_quaternion])
def test_conformance_of_the_objects(estimator, check):
    check(estimator)


def test_the_entry_points_are_declared():
    entry_points = metadata.entry_points(group=estimators.ENTRY_POINT_GROUP)
    assert {e.name for e in entry_points if e.module == "rigidbench_example_plugin"} == set(NAMES)
    kabsch = estimators.get("kabsch-example")
    assert (kabsch.supports_directions, kabsch.supports_weights) == (False, True)
    horn = estimators.get("horn-example")
    assert horn.summary.startswith("Horn's unit-quaternion closed form") and horn.reference.startswith("B. K. P. Horn")


def _problem(seed: int, n: int = 20, noise: float = 0.0, batch: tuple[int, ...] = ()):
    rng = np.random.default_rng(seed)
    model = rng.uniform(-5, 5, (*batch, n, 3))
    R, t = random_rotations(rng, batch), rng.uniform(-10, 10, (*batch, 3))
    measured = model @ np.swapaxes(R, -1, -2) + t[..., None, :] + noise * rng.standard_normal(model.shape)
    return model, measured, R, t


@pytest.mark.parametrize("name", ["kabsch-example", "horn-example"])
def test_exact_on_noise_free_data(name):
    model, measured, R, t = _problem(1, batch=(3,))
    T = estimators.get(name).estimate(model, measured)
    assert rotation_error(T[..., :3, :3], R).max() < 1e-12
    assert np.abs(T[..., :3, 3] - t).max() < 1e-11


def test_weights_are_honoured():
    model, measured, _, _ = _problem(2, noise=0.3)
    weights = np.random.default_rng(2).uniform(0.1, 5.0, 20)
    kabsch, horn = estimators.get("kabsch-example"), estimators.get("horn-example")
    weighted = kabsch.estimate(model, measured, point_weights=weights)
    # Both estimators minimise the same weighted cost, so they agree to rounding, and the weights move the answer.
    assert rotation_error(weighted[:3, :3], horn.estimate(model, measured, point_weights=weights)[:3, :3]) < 1e-12
    assert rotation_error(weighted[:3, :3], kabsch.estimate(model, measured)[:3, :3]) > 1e-4
    # Weight 3 on a pair is three copies of it.
    counts = np.ones(20, int)
    counts[[4, 9]] = 3
    repeated = kabsch.estimate(np.repeat(model, counts, 0), np.repeat(measured, counts, 0))
    assert np.abs(kabsch.estimate(model, measured, point_weights=counts) - repeated).max() < 1e-12


def test_the_compiled_kernel_computes_the_moments():
    # moments_kernel is checked as plain Python, so what numba compiles is tested with or without numba.
    model, measured, _, _ = _problem(3, n=7, noise=0.1)
    weights = np.linspace(0.5, 2.0, 7)
    c0, c, H = moments_kernel(model, measured, weights)
    expected_c0, expected_c = weights @ model / weights.sum(), weights @ measured / weights.sum()
    np.testing.assert_allclose(c0, expected_c0, rtol=1e-13)
    np.testing.assert_allclose(c, expected_c, rtol=1e-13)
    np.testing.assert_allclose(H, ((model - expected_c0).T * weights) @ (measured - expected_c), rtol=1e-12)


def test_without_numba_the_compiled_variant_is_skipped_quietly():
    try:
        import numba  # noqa: F401
    except ImportError:
        assert "kabsch-numba-example" not in estimators.names()
        assert "numba" in estimators.unavailable()["kabsch-numba-example"]
    else:
        assert "kabsch-numba-example" in estimators.names()
