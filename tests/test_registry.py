"""The registry: names, lookup, in-tree registration and entry-point plugins."""

import sys
import textwrap
import warnings
from importlib import metadata

import numpy as np
import pytest

from rigidbench import estimators
from rigidbench.estimators import arun_svd, registry
from rigidbench.estimators.checks import run_checks


def test_names_are_sorted_and_include_the_built_ins():
    names = estimators.names()
    assert names == sorted(names)
    assert {"dq", "arun-svd", "horn-quaternion", "horn-orthonormal", "faugeras-hebert"} <= set(names)


def test_unknown_name_lists_the_available_ones():
    with pytest.raises(KeyError, match="no estimator named 'nope'; available: arun-svd, dq"):
        estimators.get("nope")


def test_every_estimator_has_its_metadata():
    for name in estimators.names():
        estimator = estimators.get(name)
        assert estimator.name == name
        assert estimator.summary and "\n" not in estimator.summary
        assert estimator.reference
        assert isinstance(estimator.supports_directions, bool)


@pytest.fixture
def fresh_registry(monkeypatch):
    """An empty registry whose entry points come from `plugins` (a dict name -> 'module:attr')."""
    fresh = registry._Registry()
    monkeypatch.setattr(registry, "REGISTRY", fresh)
    plugins: dict[str, str] = {}
    monkeypatch.setattr(
        registry.metadata, "entry_points", lambda group: [metadata.EntryPoint(n, v, group) for n, v in plugins.items()]
    )
    return fresh, plugins


def _plain_fit(model_points, measured_points, *, point_weights, **_):
    """Plain function plugin."""
    problem = estimators.validate(model_points, measured_points, point_weights=point_weights)
    return arun_svd.solve(problem.moments)


def test_register_a_function_and_a_class(fresh_registry):
    @estimators.register("fn-estimator", reference="ref")
    def fit(model_points, measured_points, *, point_weights, **_):
        """Summary taken from the docstring."""
        return _plain_fit(model_points, measured_points, point_weights=point_weights)

    @estimators.register("class-estimator")
    class Fit:
        summary, reference, supports_directions = "A class", "ref", False

        def estimate(self, model_points, measured_points, *, point_weights, **_):
            return _plain_fit(model_points, measured_points, point_weights=point_weights)

    assert estimators.names() == ["class-estimator", "fn-estimator"]
    assert estimators.get("fn-estimator").summary == "Summary taken from the docstring."
    for name in estimators.names():
        assert all(r.passed for r in run_checks(estimators.get(name))), name


def test_two_estimators_claiming_one_name_is_an_error_naming_both(fresh_registry):
    estimators.register("twin", reference="r")(_plain_fit)
    with pytest.raises(ValueError, match=r"two estimators claim the name 'twin': .*_plain_fit and .*other"):

        def other(model_points, measured_points, **_):
            """Other."""

        estimators.register("twin", reference="r")(other)


@pytest.fixture
def plugin_module(tmp_path, monkeypatch):
    source = textwrap.dedent('''
        from rigidbench import estimators
        from rigidbench.estimators import arun_svd

        def fit(model_points, measured_points, *, point_weights, **_):
            """A plain function plugin."""
            problem = estimators.validate(model_points, measured_points, point_weights=point_weights)
            return arun_svd.solve(problem.moments)
        fit.reference = "function ref"

        class Fit:
            summary, reference = "A class plugin", "class ref"
            def estimate(self, model_points, measured_points, **kw):
                return fit(model_points, measured_points, **kw)

        def factory():
            return Fit()

        instance = Fit()
    ''')
    (tmp_path / "fake_plugins.py").write_text(source)
    (tmp_path / "broken_plugin.py").write_text("raise ImportError('needs a library that is not installed')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    yield
    sys.modules.pop("fake_plugins", None)
    sys.modules.pop("broken_plugin", None)


def test_entry_points_of_every_kind_load_lazily(fresh_registry, plugin_module):
    _fresh, plugins = fresh_registry
    plugins.update(
        {
            "ep-function": "fake_plugins:fit",
            "ep-class": "fake_plugins:Fit",
            "ep-factory": "fake_plugins:factory",
            "ep-instance": "fake_plugins:instance",
        }
    )
    assert "fake_plugins" not in sys.modules  # nothing is imported before first use
    assert estimators.names() == ["ep-class", "ep-factory", "ep-function", "ep-instance"]
    assert estimators.get("ep-function").reference == "function ref"
    assert estimators.get("ep-factory").summary == "A class plugin"
    rng = np.random.default_rng(0)
    model = rng.standard_normal((10, 3))
    for name in estimators.names():
        np.testing.assert_allclose(
            estimators.get(name).estimate(model, model + 1),
            np.r_[np.c_[np.eye(3), np.ones(3)], [[0, 0, 0, 1]]],
            atol=1e-12,
        )


def test_broken_plugin_warns_once_and_the_others_keep_working(fresh_registry, plugin_module):
    _fresh, plugins = fresh_registry
    plugins.update({"good": "fake_plugins:Fit", "broken": "broken_plugin:Fit"})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert estimators.names() == ["good"]
        estimators.names()
        estimators.get("good")
    messages = [str(w.message) for w in caught]
    assert len(messages) == 1
    assert "'broken'" in messages[0] and "not installed" in messages[0]


def test_plugin_claiming_a_built_in_name_is_skipped_and_the_built_in_kept(fresh_registry, plugin_module):
    _fresh, plugins = fresh_registry
    estimators.register("dq", reference="r")(_plain_fit)
    plugins["dq"] = "fake_plugins:Fit"
    plugins["other"] = "fake_plugins:Fit"
    with pytest.warns(RuntimeWarning, match=r"entry point 'dq' = fake_plugins:Fit.*taken by .*_plain_fit; rename"):
        assert estimators.names() == ["dq", "other"]  # the rest loaded: never a partial registry
    assert estimators.get("dq").solver is _plain_fit


def test_two_in_tree_estimators_claiming_one_name_is_an_error(fresh_registry):
    estimators.register("same", reference="r")(_plain_fit)
    with pytest.raises(ValueError, match=r"two estimators claim the name 'same'"):
        estimators.register("same", reference="r")(_plain_fit)


def test_plugin_whose_library_is_missing_is_skipped_quietly(fresh_registry, tmp_path, monkeypatch):
    _, plugins = fresh_registry
    (tmp_path / "needs_library.py").write_text(
        "from rigidbench.estimators import PluginUnavailableError\n"
        "class Fit:\n"
        "    def __init__(self):\n"
        "        raise PluginUnavailableError('somelib is not installed; pip install somelib')\n"
    )
    monkeypatch.syspath_prepend(str(tmp_path))
    plugins["needs-somelib"] = "needs_library:Fit"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert estimators.names() == []
    assert estimators.unavailable() == {"needs-somelib": "somelib is not installed; pip install somelib"}


def test_a_built_in_is_used_without_loading_the_plugins():
    # Plugins load when first needed (a name that is not registered, or the list of names): using a built-in
    # does not pay for importing open3d and scipy, which the bundled peers need.
    import subprocess

    code = (
        "import sys, numpy as np\nfrom rigidbench import estimators\n"
        "a = np.random.default_rng(0).standard_normal((10, 3))\n"
        "estimators.get('dq').estimate(a, a + 1)\n"
        "assert 'open3d' not in sys.modules, 'open3d imported'\n"
        "assert 'evo-umeyama' in estimators.names() and 'open3d' in sys.modules\n"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
