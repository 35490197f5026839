"""Copies of the suite's code for tests that edit it: laid out as installed (`rigidbench/estimators`,
`rigidbench/experiments`), so that a process with the copy's folder on PYTHONPATH imports the copy."""

import shutil
import subprocess
import sys
from pathlib import Path

import rigidbench
from rigidbench import estimators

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
