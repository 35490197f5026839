"""The `rigidbench` command line, including plugins installed as separate packages."""

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from estimators.registry import builtin_names
from experiments.cli import main

ROOT = Path(__file__).resolve().parents[1]
BUILT_INS = builtin_names()


def _rigidbench(*args, pythonpath=None):
    env = dict(os.environ)
    if pythonpath:
        env["PYTHONPATH"] = os.pathsep.join([str(pythonpath), env.get("PYTHONPATH", "")])
    return subprocess.run(
        [sys.executable, "-m", "experiments.cli", *args], capture_output=True, text=True, env=env, cwd=ROOT
    )


def test_list_shows_the_five_built_ins(capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in BUILT_INS:
        assert f"\n{name} " in "\n" + out
    assert "Walker" in out and "Umeyama" in out


@pytest.mark.parametrize("name", BUILT_INS)
def test_check_passes_for_each_built_in(capsys, name):
    assert main(["check", name]) == 0
    out = capsys.readouterr().out
    assert "FAIL" not in out and f"PASS {name} check_exact_on_noise_free_points" in out


def test_check_unknown_name_says_what_exists(capsys):
    assert main(["check", "nope"]) == 2
    assert "available: arun-svd" in capsys.readouterr().err


def _fake_distribution(site: Path, name: str, module_source: str, entry_points: str) -> None:
    """Write an installed distribution (dist-info with entry points) and its module into `site`."""
    dist_info = site / f"{name}-0.1.dist-info"
    dist_info.mkdir(parents=True)
    (dist_info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: 0.1\n")
    (dist_info / "entry_points.txt").write_text(f"[rigidbench.estimators]\n{entry_points}\n")
    (site / f"{name}.py").write_text(textwrap.dedent(module_source))


def test_check_fails_for_a_wrong_plugin(tmp_path):
    _fake_distribution(
        tmp_path,
        "wrong_plugin",
        '''
        import numpy as np

        def identity(model_points, measured_points, **_):
            """Always returns the identity."""
            return np.broadcast_to(np.eye(4), model_points.shape[:-2] + (4, 4)).copy()
        identity.reference = "none"
    ''',
        "always-identity = wrong_plugin:identity",
    )
    result = _rigidbench("check", "always-identity", pythonpath=tmp_path)
    assert result.returncode == 1
    assert "FAIL always-identity check_exact_on_noise_free_points" in result.stdout
    assert "check(s) failed" in result.stderr and "check_minimises_point_cost" in result.stderr


def test_broken_plugin_gives_one_warning(tmp_path):
    _fake_distribution(tmp_path, "broken_plugin", "import not_a_module_anywhere\n", "broken = broken_plugin:fit")
    result = _rigidbench("list", pythonpath=tmp_path)
    assert result.returncode == 0
    assert result.stderr.count("skipping estimator plugin") == 1 and "'broken'" in result.stderr
    assert "dq " in result.stdout


def test_separately_installed_package_is_listed_and_checked(tmp_path):
    # Install the example plugin with pip into its own folder: nothing in this repository changes.
    site = tmp_path / "site"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "install",
            "--quiet",
            "--no-deps",
            "--no-build-isolation",
            "--no-index",
            "--target",
            str(site),
            str(ROOT / "examples" / "rigidbench-example-plugin"),
        ],
        check=True,
    )
    listed = _rigidbench("list", pythonpath=site)
    assert listed.returncode == 0, listed.stderr
    assert "kabsch-example" in listed.stdout and "Kabsch" in listed.stdout
    assert "package rigidbench-example-plugin" in listed.stdout
    checked = _rigidbench("check", "kabsch-example", pythonpath=site)
    assert checked.returncode == 0, checked.stdout + checked.stderr
    assert "PASS kabsch-example check_rejects_directions" in checked.stdout


def test_list_shows_the_peer_plugins(capsys):
    # open3d, scipy and evo are installed in the test environment, so all three peers are registered.
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    for name in ("open3d-umeyama", "scipy-kabsch", "evo-umeyama"):
        assert f"\n{name} " in "\n" + out
    assert "entry point 'open3d-umeyama' = estimators.peers:Open3DUmeyama (package rigidbench)" in out


@pytest.mark.parametrize("name", ["open3d-umeyama", "scipy-kabsch", "evo-umeyama"])
def test_check_passes_for_each_peer(capsys, name):
    assert main(["check", name]) == 0
    assert "FAIL" not in capsys.readouterr().out
