"""Broken plugins, installed as a real distribution would be: each is caught with a message that names it, and the
suite's own experiments and tests do not change with them installed."""

import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from copies import install_example_plugin

ROOT = Path(__file__).resolve().parents[1]

BROKEN = textwrap.dedent(
    '''
    """Estimators that break the contract, one way each."""
    import numpy as np

    REFERENCE = "none: deliberately broken"


    def _fit(model_points, measured_points, point_weights=None, **_):
        w = np.ones(model_points.shape[:-1]) if point_weights is None else point_weights
        c0 = (w[..., None] * model_points).sum(-2) / w.sum(-1)[..., None]
        c = (w[..., None] * measured_points).sum(-2) / w.sum(-1)[..., None]
        H = np.swapaxes((model_points - c0[..., None, :]) * w[..., None], -1, -2) @ (measured_points - c[..., None, :])
        U, _, Vt = np.linalg.svd(H)
        d = np.sign(np.linalg.det(np.swapaxes(Vt, -1, -2) @ np.swapaxes(U, -1, -2)))
        fix = np.stack([np.ones_like(d), np.ones_like(d), d], -1)[..., None, :]
        R = (np.swapaxes(Vt, -1, -2) * fix) @ np.swapaxes(U, -1, -2)
        T = np.zeros((*R.shape[:-2], 4, 4))
        T[..., :3, :3], T[..., :3, 3], T[..., 3, 3] = R, c - (R @ c0[..., None])[..., 0], 1
        return T


    def wrong_shape(model_points, measured_points, **kwargs):
        """Returns (..., 3, 4)."""
        return _fit(model_points, measured_points, **kwargs)[..., :3, :]


    def three_by_three(model_points, measured_points, **kwargs):
        """Returns the rotation only."""
        return _fit(model_points, measured_points, **kwargs)[..., :3, :3]


    def non_finite(model_points, measured_points, **kwargs):
        """Returns NaN."""
        return _fit(model_points, measured_points, **kwargs) * np.nan


    def non_rotation(model_points, measured_points, **kwargs):
        """Returns a scaled rotation."""
        T = _fit(model_points, measured_points, **kwargs)
        T[..., :3, :3] *= 1.01
        return T


    def value_error(model_points, measured_points, **kwargs):
        """Refuses small problems with a plain ValueError."""
        raise ValueError("need at least 5 points")


    def gibbs(model_points, measured_points, point_weights=None, **_):
        """A Gibbs-vector (Rodrigues) solve, QUEST-like: blind at half turns, where the vector is infinite."""
        T = _fit(model_points, measured_points, point_weights)
        R = T[..., :3, :3]
        g = np.stack([R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1)
        g = g / (1 + np.trace(R, axis1=-2, axis2=-1))[..., None]  # tan(theta / 2) times the axis
        gg = np.sum(g * g, -1)[..., None, None]
        K = np.zeros(R.shape)
        K[..., 0, 1], K[..., 0, 2], K[..., 1, 2] = -g[..., 2], g[..., 1], -g[..., 0]
        K = K - np.swapaxes(K, -1, -2)
        T[..., :3, :3] = np.eye(3) + 2 * (K @ K + K) / (1 + gg)
        w = np.ones(model_points.shape[:-1]) if point_weights is None else point_weights
        c0 = (w[..., None] * model_points).sum(-2) / w.sum(-1)[..., None]
        c = (w[..., None] * measured_points).sum(-2) / w.sum(-1)[..., None]
        T[..., :3, 3] = c - (T[..., :3, :3] @ c0[..., None])[..., 0]
        return np.nan_to_num(T)


    for f in (wrong_shape, three_by_three, non_finite, non_rotation, value_error, gibbs):
        f.reference = REFERENCE
    '''
)

ENTRY_POINTS = """
broken-wrong-shape = broken_plugins:wrong_shape
broken-3x3 = broken_plugins:three_by_three
broken-non-finite = broken_plugins:non_finite
broken-non-rotation = broken_plugins:non_rotation
broken-value-error = broken_plugins:value_error
broken-gibbs = broken_plugins:gibbs
dq = broken_plugins:gibbs
broken-import = not_a_module_anywhere:fit
"""


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    """A folder on the path holding the distribution `broken-plugins` 0.1 with its entry points."""
    site = tmp_path_factory.mktemp("site")
    dist_info = site / "broken_plugins-0.1.dist-info"
    dist_info.mkdir()
    (dist_info / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-plugins\nVersion: 0.1\n")
    (dist_info / "entry_points.txt").write_text(f"[rigidbench.estimators]{ENTRY_POINTS}")
    (site / "broken_plugins.py").write_text(BROKEN)
    return site


def _rigidbench(site: Path, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")])}
    return subprocess.run(
        [sys.executable, "-m", "rigidbench.experiments.cli", *args], capture_output=True, text=True, env=env, cwd=ROOT
    )


def test_the_registry_survives_a_clash_and_a_failing_import(site):
    listed = _rigidbench(site, "list")
    assert listed.returncode == 0, listed.stderr
    assert "skipping estimator plugin entry point 'dq' = broken_plugins:gibbs (package broken-plugins)" in listed.stderr
    assert "the name 'dq' is taken by rigidbench.estimators.dq.solve; rename the entry point" in listed.stderr
    assert listed.stderr.count("skipping estimator plugin entry point 'broken-import'") == 1
    assert "\ndq " in "\n" + listed.stdout and "broken-gibbs" in listed.stdout  # the rest loaded: never partial
    assert "[points + directions; rigidbench.estimators.dq.solve]" in listed.stdout  # the built-in kept its name


@pytest.mark.parametrize(
    ("name", "message"),
    [
        ("broken-wrong-shape", "returned an array of shape (3, 4); the contract is (4, 4)"),
        ("broken-3x3", "returned an array of shape (3, 3); the contract is (4, 4)"),
        ("broken-non-finite", "returned a transform with non-finite entries"),
        ("broken-non-rotation", "returned a transform with a rotation block that is not orthonormal"),
        ("broken-value-error", "failed: ValueError: need at least 5 points"),
        ("broken-gibbs", "check_exact_at_half_turns_and_tiny_rotations"),
    ],
)
def test_the_kit_names_each_broken_plugin_and_stops_at_a_broken_contract(site, name, message):
    checked = _rigidbench(site, "check", name)
    assert checked.returncode == 1
    out = checked.stdout
    assert message in out, out[-2000:]
    if "non-" in message:
        assert f"estimator '{name}' (package broken-plugins 0.1)" in out and "EstimatorContractError" in out
    if "shape" in message:  # one message, not thirty
        assert out.count("EstimatorShapeError") == 1 and f"NOT RUN {name}" in out
    if name == "broken-gibbs":  # blind only at half turns: every other check passes
        failed = [line for line in out.splitlines() if line.startswith("FAIL")]
        assert len(failed) == 1 and "check_exact_at_half_turns_and_tiny_rotations" in failed[0], failed


def test_a_plugins_own_error_is_an_estimator_failure_not_a_user_error(site, tmp_path):
    run = _rigidbench(
        site, "run", "experiments/configs/table3.toml", "--estimators", "dq,broken-value-error", "--out", str(tmp_path)
    )
    assert run.returncode == 3
    assert "Traceback" in run.stderr and "ValueError: need at least 5 points" in run.stderr
    assert "estimator 'broken-value-error' (package broken-plugins 0.1) failed" in run.stderr
    assert not list(tmp_path.glob("*.csv"))  # nothing half written


def test_failed_trials_are_recorded_with_the_estimators_message(site):
    code = textwrap.dedent(
        """
        import numpy as np
        from rigidbench.experiments import trials
        rng = np.random.default_rng(1)
        model = rng.uniform(-1, 1, (3, 8, 3))
        _, outcomes = trials.estimate_each("broken-value-error", model_points=model, measured_points=model)
        print(trials.failure_summary(outcomes))
        """
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")])}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, cwd=ROOT, check=True)
    expected = "EstimatorError: estimator 'broken-value-error' (package broken-plugins 0.1) failed: ValueError: "
    assert out.stdout.strip() == expected + "need at least 5 points x 3"


def test_committed_results_do_not_depend_on_installed_plugins(site, tmp_path):
    # The committed configs name their estimators, so a fresh run with the broken plugins installed diffs clean.
    run = _rigidbench(site, "run", "experiments/configs/table3.toml", "--out", str(tmp_path))
    assert run.returncode == 0, run.stderr
    configs = tmp_path / "configs"
    configs.mkdir()
    (configs / "table3.toml").write_text((ROOT / "experiments" / "configs" / "table3.toml").read_text())
    diff = _rigidbench(site, "diff", "results", str(tmp_path), "--configs", str(configs))
    assert diff.returncode == 0, diff.stdout + diff.stderr
    suite = subprocess.run(
        [
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-p",
            "no:cacheprovider",
            "tests/test_conformance.py",
            "tests/test_cli.py::test_check_unknown_name_says_what_exists",
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        env={**os.environ, "PYTHONPATH": os.pathsep.join([str(site), os.environ.get("PYTHONPATH", "")])},
    )
    assert suite.returncode == 0, suite.stdout[-3000:]


def test_evaluate_writes_a_report_card_with_the_plugins_package(tmp_path):
    import json

    site = tmp_path / "site"
    install_example_plugin(site)
    out = tmp_path / "evaluation"
    result = _rigidbench(site, "evaluate", "kabsch-example", "--experiments", "table3", "--out", str(out))
    assert result.returncode == 0, result.stdout + result.stderr
    card = (out / "paper" / "report.md").read_text()
    assert "# Report card: `kabsch-example`" in card and "Package: rigidbench-example-plugin 0.1.0" in card
    assert "| `table3` | the same draws: every row reproduces |" in card
    # The plugin beside the built-ins: its largest difference from dq, and the rows of the paper's layout.
    assert re.search(r"within a relative .*\(`kabsch-example`\).* of `dq`'s in every cell", card)
    assert "| 5 | 1.434 / " in card
    record = json.loads((out / "table3.provenance.json").read_text())
    assert record["estimators"]["kabsch-example"]["package"] == "rigidbench-example-plugin"
    assert record["estimators"]["kabsch-example"]["version"] == "0.1.0"
    assert not (ROOT / "rigidbench-results").exists()  # nothing written beside the committed results either
