"""Copies of the suite's code and results for tests that edit them. Code is laid out as installed
(`rigidbench/estimators`, `rigidbench/experiments`), so that a process with the copy's folder on PYTHONPATH imports
the copy; a result table is rewritten with its hash, as a regeneration elsewhere would write it."""

import hashlib
import json
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd

import rigidbench
from rigidbench import estimators
from rigidbench.experiments import provenance

CODE = Path(estimators.__file__).resolve().parents[1]
"""The folder holding the estimators and experiments packages under test: the checkout, or the installed copy."""


def copy_packages(folder: Path, code: Path = CODE) -> Path:
    """Copy the packages in `code` into `folder`/rigidbench; returns that package's folder."""
    package = folder / "rigidbench"
    package.mkdir(parents=True)
    shutil.copy(rigidbench.__file__, package / "__init__.py")
    for name in ("estimators", "experiments"):
        shutil.copytree(code / name, package / name, ignore=shutil.ignore_patterns("__pycache__"))
    return package


EXAMPLE_PLUGIN = Path(__file__).resolve().parents[1] / "examples" / "rigidbench-example-plugin"


def install_example_plugin(site: Path) -> Path:
    """Install the example plugin with pip into its own folder `site` (for PYTHONPATH): nothing in the checkout
    changes."""
    pip = ["pip", "install", "--quiet", "--no-deps", "--no-build-isolation", "--no-index", "--target", str(site)]
    subprocess.run([sys.executable, "-m", *pip, str(EXAMPLE_PLUGIN)], check=True)
    return site


def rewrite_table(folder: Path, file: str, table: pd.DataFrame) -> None:
    """Write `table` as a regeneration elsewhere would: the file and its hash in its set's provenance."""
    text = provenance.csv_text(table)
    (folder / file).write_text(text)
    for record_path in folder.glob("*.provenance.json"):
        record = json.loads(record_path.read_text())
        if file in record["files"]:
            record["files"][file] = hashlib.sha256(text.encode()).hexdigest()
            record_path.write_text(json.dumps(record))
