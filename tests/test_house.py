"""The shape of the experiments layer: the report reads files and runs nothing; the core needs no extra."""

import subprocess
import sys
from pathlib import Path

from experiments.kinds import KINDS

ROOT = Path(__file__).resolve().parents[1]

RUNS_EXPERIMENTS = ("experiments.runner", "experiments.trials", "experiments.scenes", "experiments.frontends")


def _modules_after_importing(*modules: str) -> set[str]:
    code = f"import sys, {', '.join(modules)}; print(' '.join(sorted(sys.modules)))"
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    return set(result.stdout.split())


def test_the_report_and_the_figures_import_nothing_that_runs_an_experiment():
    reporters = [f"{kind.package}.report" for kind in KINDS.values()]
    loaded = _modules_after_importing("experiments.report", *reporters)
    running = {m for m in loaded if m.startswith(RUNS_EXPERIMENTS) or m.endswith(".run")}
    assert not running, f"the report imports {sorted(running)}"


def test_the_command_line_lists_and_checks_without_the_experiments_extra():
    # pandas, matplotlib and tqdm belong to the 'experiments' extra: list and check must not need them.
    loaded = _modules_after_importing("experiments.cli", "estimators.checks")
    assert not {"pandas", "matplotlib", "tqdm"} & loaded
