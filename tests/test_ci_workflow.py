"""The GitHub workflow a lab copies runs what .ci/run runs, in the same order: the two cannot drift apart. Read as
text (pyyaml is no dependency of the suite): every `run:` command of the workflow, one-line or block."""

import re
from pathlib import Path

from rigidbench.estimators.compiled import cache

ROOT = Path(__file__).resolve().parents[1]
WORKFLOW = ROOT / ".github" / "workflows" / "ci.yml"
CI_RUN = ROOT / ".ci" / "run"

# .ci/run's own shell setup, which the workflow has from its runner (`defaults.run.shell`, `env.scratch`).
SCRIPT_ONLY = {
    "set -euo pipefail",
    'cd "$(dirname "$0")/.."',
    "scratch=$(mktemp -d)",
    "trap 'rm -rf \"$scratch\"' EXIT",
}
# The workflow's own steps: system libraries through sudo, the data check, the runner's scratch folder.
WORKFLOW_ONLY = ["bash scripts/system-libs.sh", "bash scripts/data.sh", 'mkdir -p "$scratch"']


def _commands(lines: list[str]) -> list[str]:
    return [line.strip() for line in lines if line.strip() and not line.strip().startswith("#")]


def workflow_commands(text: str) -> list[str]:
    """The lines of every `run:` of a workflow: a one-line `run: command`, or a block `run: |` and the lines
    indented deeper than its key."""
    lines, found = text.splitlines(), []
    for i, line in enumerate(lines):
        match = re.match(r"^(\s*)(?:- )?run:\s*(.*)$", line)
        if not match:
            continue
        indent, value = len(match.group(1)), match.group(2).strip()
        if value not in ("|", ">", "|-", ">-"):
            found.append(value)
            continue
        for inner in lines[i + 1 :]:
            if inner.strip() and len(inner) - len(inner.lstrip()) <= indent:
                break
            found.append(inner)
    return _commands(found)


def test_the_parser_reads_one_line_and_block_runs():
    text = "steps:\n  - run: make test\n  - name: x\n    run: |\n      a\n\n      b\n  - run: c\n"
    assert workflow_commands(text) == ["make test", "a", "b", "c"]


def test_the_workflow_runs_the_commands_of_ci_run_in_order():
    script = [c for c in _commands(CI_RUN.read_text().splitlines()[1:]) if c not in SCRIPT_ONLY]
    workflow = workflow_commands(WORKFLOW.read_text())
    assert [c for c in workflow if c not in WORKFLOW_ONLY] == script
    assert [c for c in workflow if c in WORKFLOW_ONLY] == WORKFLOW_ONLY  # each once, system libraries first


def test_the_workflow_caches_the_venv_and_the_kernels_on_what_they_depend_on(monkeypatch):
    for variable in ("RIGIDBENCH_CACHE_DIR", "NUMBA_CACHE_DIR", "XDG_CACHE_HOME"):
        monkeypatch.delenv(variable, raising=False)  # as on a runner
    kernels = cache.directory().parents[1]  # <base>/kernels/<fingerprint>
    text = WORKFLOW.read_text()
    assert 'python-version: "3.11"' in text
    assert "path: .venv" in text and "hashFiles('requirements.lock', 'pyproject.toml', 'setup.py')" in text
    assert f"path: ~/{kernels.relative_to(Path.home())}" in text
    assert "RIGIDBENCH_CACHE_DIR" not in text and "NUMBA_CACHE_DIR" not in text
