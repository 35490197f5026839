"""The shape of the suite: one `rigidbench` namespace; the report reads files and runs nothing; the core needs no
extra."""

import os
import subprocess
import sys
from importlib import metadata
from pathlib import Path

import rigidbench
from rigidbench.experiments.kinds import KINDS

ROOT = Path(__file__).resolve().parents[1]

RUNS_EXPERIMENTS = tuple(f"rigidbench.experiments.{m}" for m in ("runner", "trials", "scenes", "frontends"))


def _modules_after_importing(*modules: str) -> set[str]:
    code = f"import sys, {', '.join(modules)}; print(' '.join(sorted(sys.modules)))"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    return set(result.stdout.split())


def test_the_report_and_the_figures_import_nothing_that_runs_an_experiment():
    reporters = [f"{kind.package}.report" for kind in KINDS.values()]
    loaded = _modules_after_importing("rigidbench.experiments.report", *reporters)
    running = {m for m in loaded if m.startswith(RUNS_EXPERIMENTS) or m.endswith(".run")}
    assert not running, f"the report imports {sorted(running)}"


def test_the_command_line_lists_and_checks_without_the_experiments_extra():
    # pandas, matplotlib and tqdm belong to the 'experiments' extra: list and check must not need them.
    loaded = _modules_after_importing("rigidbench.experiments.cli", "rigidbench.estimators.checks")
    assert not {"pandas", "matplotlib", "tqdm"} & loaded


DECOY = "raise ImportError('the decoy {name} package was imported')\n"


def test_a_projects_own_estimators_and_experiments_do_not_shadow_the_suite(tmp_path):
    # A user's project with folders of these generic names, run from its folder as `python -c` and pytest do.
    for name in ("estimators", "experiments"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "__init__.py").write_text(DECOY.format(name=name))
    code = "from rigidbench import estimators, experiments; print(estimators.__file__, experiments.__file__)"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, check=True)
    suite = Path(rigidbench.estimators.__file__).resolve().parents[1]
    assert all(Path(f).resolve().is_relative_to(suite) for f in result.stdout.split()), result.stdout
    listed = subprocess.run([Path(sys.executable).with_name("rigidbench"), "list"], capture_output=True, text=True,
                            cwd=tmp_path)  # fmt: skip
    assert listed.returncode == 0 and "\ndq " in "\n" + listed.stdout, listed.stderr


def test_the_installed_suite_is_importable_only_as_rigidbench(tmp_path):
    env = {key: value for key, value in os.environ.items() if key != "PYTHONPATH"}
    for name in ("estimators", "experiments"):
        result = subprocess.run([sys.executable, "-c", f"import {name}"], capture_output=True, text=True,
                                cwd=tmp_path, env=env)  # fmt: skip
        assert result.returncode != 0 and f"No module named '{name}'" in result.stderr, result.stderr
    # What the distribution installs: one top-level package, and (from a wheel) only modules inside it.
    assert metadata.distribution("rigidbench").read_text("top_level.txt").split() == ["rigidbench"]
    files = [str(f) for f in metadata.files("rigidbench") or [] if f.suffix == ".py" and "__editable__" not in str(f)]
    assert all(f.startswith("rigidbench/") for f in files), files
