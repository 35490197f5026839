"""What runs is what you read: an edit to a built-in's module changes the default backend's results, and `diff`
reports it; an edit to a kernel alone is not run, and `diff` says that other code ran (estimators/agreement.py).

Each case edits a copy of the packages, as a researcher testing a hypothesis would edit the tree: every `return X`
of the method's `solve` becomes `return shift(X)`, `shift` a plain function of the module that moves the translation
by 1e-3. Then `rigidbench run` of the committed Table 3 config in that copy, on the default backend, and
`rigidbench diff` against the unedited copy's run.
"""

import ast
import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
from copies import copy_packages

from rigidbench.estimators import agreement

SHIFT = """

def shift(T):
    T = np.array(T, dtype=float)
    T[..., :3, 3] += 1e-3
    return T
"""


def _shifted(source: str) -> str:
    """`source` with every return of its function `solve` wrapped in `shift(...)`, and `shift` defined."""
    lines = source.splitlines(keepends=True)
    (solve,) = [node for node in ast.parse(source).body if isinstance(node, ast.FunctionDef) and node.name == "solve"]
    returns = sorted(
        (node for node in ast.walk(solve) if isinstance(node, ast.Return) and node.value),
        key=lambda node: node.lineno,
        reverse=True,
    )
    assert returns, "solve returns nothing"
    for node in returns:
        value = node.value
        last = lines[value.end_lineno - 1]
        lines[value.end_lineno - 1] = last[: value.end_col_offset] + ")" + last[value.end_col_offset :]
        first = lines[value.lineno - 1]
        lines[value.lineno - 1] = first[: value.col_offset] + "shift(" + first[value.col_offset :]
    return "".join(lines) + SHIFT


class Copy:
    """A copy of the estimators and experiments packages, run in fresh processes on a kernel cache of its own."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.package = copy_packages(folder)
        self.environment = {**os.environ, "PYTHONPATH": str(folder), "RIGIDBENCH_CACHE_DIR": str(folder / "cache")}
        self.environment.pop("RIGIDBENCH_BACKEND", None)

    def cli(self, *args: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            [sys.executable, "-m", "rigidbench.experiments.cli", *args],
            capture_output=True,
            text=True,
            env=self.environment,
            cwd=self.folder,
            timeout=1800,
        )

    def table3(self, out: str) -> subprocess.CompletedProcess:
        result = self.cli("run", str(self.package / "experiments/configs/table3.toml"), "--out", str(self.folder / out))
        assert result.returncode == 0, result.stderr[-3000:]
        return result

    def diff(self, expected: str, actual: str) -> subprocess.CompletedProcess:
        # --details: the drifting estimators are read from every drifting cell, not the worst few
        where = [str(self.folder / expected), str(self.folder / actual), "--configs-from-results", "--details"]
        return self.cli("diff", *where)


@pytest.fixture(scope="module")
def copy(tmp_path_factory) -> Copy:
    copied = Copy(tmp_path_factory.mktemp("edited"))
    copied.table3("unedited")
    return copied


def _drifting_estimators(diff: subprocess.CompletedProcess) -> set[str]:
    return {line.split("estimator=")[1].split(",")[0] for line in diff.stdout.splitlines() if "estimator=" in line}


@pytest.mark.parametrize("method", sorted(agreement.METHOD_SOURCES))
def test_an_edit_to_a_methods_module_changes_the_default_backends_results(copy, method):
    module = copy.package / "estimators" / agreement.METHOD_SOURCES[method]
    original = module.read_text()
    module.write_text(_shifted(original))
    try:
        run = copy.table3(f"edited-{method}")
    finally:
        module.write_text(original)
    assert f"{method} runs on the numpy (reference) path: estimators/{module.name}" in run.stderr
    diff = copy.diff("unedited", f"edited-{method}")
    assert diff.returncode == 1, diff.stdout[-2000:] + diff.stderr[-2000:]
    # A shift leaves the spreads of table3.csv alone; the agreement table, each estimator's largest difference from
    # a reference estimator, shows it: in the edited method's rows, or in every other row if it is the reference.
    agreement_table = pd.read_csv(copy.folder / "unedited" / "table3_agreement.csv")
    reference = agreement_table.reference.iloc[0]
    others = set(agreement_table.estimator) - {reference}
    assert _drifting_estimators(diff) == ({method} if method != reference else others)
    assert f"{method}'s code differs" in diff.stderr
    assert f"{method} ran on the compiled kernel in" in diff.stderr and "but on the numpy reference path" in diff.stderr
    edited = pd.read_csv(copy.folder / f"edited-{method}" / "table3.csv")
    unedited = pd.read_csv(copy.folder / "unedited" / "table3.csv")
    assert edited[edited.estimator != method].equals(unedited[unedited.estimator != method])


def test_an_edit_to_a_kernel_alone_runs_the_reference_and_diff_says_so(copy):
    kernels = copy.package / "estimators" / "compiled" / "solvers.py"
    original = kernels.read_text()
    assert original.count("        T[i, 3] = t\n") == 2
    kernels.write_text(original.replace("        T[i, 3] = t\n", "        T[i, 3] = t + 1e-3\n"))
    try:
        run = copy.table3("edited-kernels")
    finally:
        kernels.write_text(original)
    assert "estimators/compiled/solvers.py" in run.stderr and "runs on the numpy (reference) path" in run.stderr
    diff = copy.diff("unedited", "edited-kernels")
    assert diff.returncode == 0, diff.stdout[-2000:]  # the kernel did not run: the reference's numbers agree
    for method in agreement.METHOD_SOURCES:
        assert f"{method}'s code differs" in diff.stderr
        assert f"{method} ran on the compiled kernel in" in diff.stderr
