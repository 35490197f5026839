"""Importing a module of the experiments package defines things and does nothing else: matplotlib is set up when a
figure is drawn, plugins load when an estimator is asked for (docs/design.md's style section)."""

import json
import pkgutil
import subprocess
import sys

import pytest

from rigidbench import experiments

MODULES = [m.name for m in pkgutil.walk_packages(experiments.__path__, f"{experiments.__name__}.")]

PROBE = """
import importlib, json, sys
from importlib import metadata
loaded = []
load = metadata.EntryPoint.load
metadata.EntryPoint.load = lambda self: loaded.append(self.name) or load(self)
importlib.import_module(sys.argv[1])
print(json.dumps({"matplotlib": "matplotlib" in sys.modules, "entry_points": loaded}))
"""


def _draws(module: str) -> bool:
    """A kind's report module draws its figure with pyplot: it needs matplotlib."""
    parts = module.split(".")
    return len(parts) == 5 and parts[2] == "kinds" and parts[4] == "report"


def test_every_module_is_probed():
    assert {
        "rigidbench.experiments.report",
        "rigidbench.experiments.benchmarks",
        "rigidbench.experiments.figures",
        "rigidbench.experiments.diff",
        "rigidbench.experiments.kinds.noise.report",
    } <= set(MODULES)
    assert sum(map(_draws, MODULES)) >= 9


@pytest.mark.slow
@pytest.mark.parametrize("module", MODULES)
def test_importing_a_module_loads_no_entry_point_and_no_unneeded_matplotlib(module):
    found = json.loads(
        subprocess.run([sys.executable, "-c", PROBE, module], capture_output=True, text=True, check=True).stdout
    )
    assert found["entry_points"] == [], f"importing {module} loaded the entry points {found['entry_points']}"
    if not _draws(module):
        assert not found["matplotlib"], f"importing {module} imported matplotlib, which it does not draw with"
