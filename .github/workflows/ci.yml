# CI for a lab's copy of rigidbench: the commands of .ci/run, step by step (tests/test_ci_workflow.py keeps the two
# the same), with the virtual environment and the compiled kernels cached between runs. The ICP experiments on real
# scans need a data folder: set the repository variable RIGIDBENCH_DATA to one on the runner (README, "CI for your
# lab"); without it they are skipped with a warning and everything else is still checked.
name: ci
on:
  push:
  pull_request:
  workflow_dispatch:

jobs:
  ci:
    runs-on: ubuntu-latest
    timeout-minutes: 120
    defaults:
      run:
        shell: bash  # bash -eo pipefail: a failing command fails its step, as `set -euo pipefail` in .ci/run
    env:
      RIGIDBENCH_DATA: ${{ vars.RIGIDBENCH_DATA }}
      scratch: ${{ runner.temp }}/scratch
    steps:
      - uses: actions/checkout@v4

      - id: python
        uses: actions/setup-python@v5
        with:
          python-version: "3.11"

      # The venv links to this exact Python, and holds exactly what the lock and the package metadata install.
      - uses: actions/cache@v4
        with:
          path: .venv
          key: venv-${{ runner.os }}-${{ steps.python.outputs.python-version }}-${{ hashFiles('requirements.lock', 'pyproject.toml', 'setup.py') }}

      # Kernel folders are named by the fingerprint of their sources (estimators/compiled/cache.py): a restored
      # stale one is never loaded, so any older cache may be restored as a start.
      - uses: actions/cache@v4
        with:
          path: ~/.cache/rigidbench
          key: kernels-${{ runner.os }}-${{ hashFiles('requirements.lock', 'estimators/**/*.py') }}
          restore-keys: kernels-${{ runner.os }}-

      - name: system libraries (through sudo when not root)
        run: bash scripts/system-libs.sh

      - name: data (checked against its SHA256SUMS; absent data is a warning)
        run: bash scripts/data.sh

      - name: set up, lint and test
        run: make test

      - name: the committed report is what the committed results give, byte for byte
        run: |
          mkdir -p "$scratch"
          .venv/bin/rigidbench report --results results --out "$scratch/paper/report.md"
          diff -r paper "$scratch/paper"

      - name: the core package installs and works alone
        run: |
          python3 -m venv "$scratch/core"
          "$scratch/core/bin/python" -m pip install --quiet .
          for decoy in estimators experiments; do
              mkdir -p "$scratch/$decoy" && echo "raise ImportError('a project folder shadowed the suite')" >"$scratch/$decoy/__init__.py"
          done
          (cd "$scratch" && "$scratch/core/bin/python" -c "from rigidbench import estimators; estimators.get('dq')" \
              && "$scratch/core/bin/rigidbench" list >/dev/null && "$scratch/core/bin/rigidbench" check dq >/dev/null)

      - name: regenerate every result and compare with the committed ones
        run: |
          .venv/bin/rigidbench reproduce --out "$scratch/fresh"
          .venv/bin/rigidbench diff --strict results "$scratch/fresh"
