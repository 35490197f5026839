"""Every kind against the kind contract (`experiments/kinds/__init__.py`), one small named check at a time, as
scikit-learn's `parametrize_with_checks` checks estimators; and a new kind is one folder and one config."""

import dataclasses
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from copies import copy_packages

from rigidbench.experiments import kinds
from rigidbench.experiments.config import CONFIG_DIR, all_configs
from rigidbench.experiments.kinds import KINDS, FigureReportModule, Kind, ReportModule, RunModule
from rigidbench.experiments.paths import RESULTS_DIR
from rigidbench.experiments.runner import estimator_names

CONFIGS = all_configs(CONFIG_DIR)


def _configs_of(kind: Kind):
    return [experiment for experiment in CONFIGS if experiment.kind == kind.name]


def check_settings_are_a_frozen_dataclass_with_defaults(kind: Kind) -> None:
    assert dataclasses.is_dataclass(kind.settings) and kind.settings.__dataclass_params__.frozen
    defaults = kind.settings()  # every key has its default in code
    own = {f.name for f in dataclasses.fields(kind.settings)}
    problems = getattr(defaults, "problems", list)()  # nested sections check themselves (config.build)
    assert all(isinstance(expected, str) and key.split(".")[0] in own for key, expected in problems), problems


def check_tables_have_columns(kind: Kind) -> None:
    assert kind.tables
    for role, columns in kind.tables.items():
        assert columns and len(set(columns)) == len(columns), role


def check_committed_configs_load(kind: Kind) -> None:
    configs = _configs_of(kind)
    assert configs, f"no committed config of the {kind.name} kind"
    for experiment in configs:
        assert set(experiment.outputs) == set(kind.tables) and isinstance(experiment.settings, kind.settings)


def check_run_module_gives_stable_hashable_cells(kind: Kind) -> None:
    module = kind.run_module()
    assert isinstance(module, RunModule)
    for experiment in _configs_of(kind):
        names = estimator_names(experiment)
        keys = module.cells(experiment, names)
        assert keys and all(isinstance(key, tuple) and hash(key) is not None for key in keys), experiment.name
        assert len(set(keys)) == len(keys) and module.cells(experiment, names) == keys, experiment.name


def check_report_module_satisfies_the_report_side(kind: Kind) -> None:
    assert isinstance(kind.report_module(), ReportModule)
    assert kind.draws_figure == isinstance(kind.report_module(), FigureReportModule)


def check_draws_figure_agrees_with_the_committed_configs(kind: Kind) -> None:
    figures = [experiment.figure for experiment in _configs_of(kind) if experiment.figure]
    assert bool(figures) == kind.draws_figure, figures


RENDER = """
import json, sys
from rigidbench.experiments.kinds import KINDS
from rigidbench.experiments.report import experiments_in
from rigidbench.experiments.report_context import ReportContext
kind = KINDS[sys.argv[1]]
ctx = ReportContext(sys.argv[2], sys.argv[3])
report = kind.report_module()
done = []
for experiment in [e for e in experiments_in(ctx.results_dir) if e.kind == kind.name]:
    section, rows = report.section(ctx, experiment), report.summary(ctx, experiment)
    assert section.startswith("#") and all(len(row) == 3 for row in rows), experiment.name
    if experiment.figure:
        report.figure(ctx, experiment)
    done.append(experiment.name)
print(json.dumps([done, sorted(m for m in sys.modules if m.endswith(".run"))]))
"""


def check_report_renders_from_the_committed_results_alone(kind: Kind) -> None:
    result = subprocess.run(
        [sys.executable, "-c", RENDER, kind.name, str(RESULTS_DIR), str(RESULTS_DIR / "paper")],
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stderr[-3000:]
    rendered, run_modules = json.loads(result.stdout)
    assert rendered, f"no committed results of the {kind.name} kind"
    assert not run_modules, f"rendering imports {run_modules}"


CHECKS = [value for name, value in dict(globals()).items() if name.startswith("check_")]


@pytest.mark.parametrize("check", CHECKS, ids=lambda check: check.__name__.removeprefix("check_"))
@pytest.mark.parametrize("kind", KINDS.values(), ids=list(KINDS))
def test_kind(kind: Kind, check) -> None:
    check(kind)


def test_kinds_are_discovered_in_their_order():
    assert list(KINDS) == [
        "monte-carlo",
        "readings",
        "geometry-sensitivity",
        "historical-svd",
        "timing",
        "noise-sweep",
        "degenerate",
        "mixed",
        "registration",
        "trajectory",
    ]
    folders = {path.parent.name for path in Path(kinds.__file__).parent.glob("*/__init__.py")}
    assert {kind.package.rsplit(".", 1)[1] for kind in KINDS.values()} == folders


def test_loading_every_config_imports_no_run_module():
    code = "import sys; from rigidbench.experiments import config; config.all_configs(); print(*sys.modules)"
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split()
    assert not [m for m in loaded if m.endswith(".run")]


THROWAWAY = {
    "__init__.py": '''
        """A kind that only a test knows: one table of a row per estimator."""
        from dataclasses import dataclass

        from .. import Kind


        @dataclass(frozen=True)
        class Settings:
            repeats: int = 1

            def problems(self) -> list[tuple[str, str]]:
                return [] if self.repeats >= 1 else [("repeats", "at least 1")]


        KIND = Kind(name="throwaway", settings=Settings, tables={"rows": ("estimator", "repeat")}, order=1000,
                    package=__name__)
    ''',
    "run.py": """
        def cells(experiment, names):
            return [(name, repeat) for name in names for repeat in range(experiment.settings.repeats)]


        def run_cell(experiment, names, key, data_dir=None):
            return {"rows": [{"estimator": key[0], "repeat": key[1]}]}
    """,
    "report.py": """
        def section(ctx, experiment):
            rows = ctx.csv(experiment.outputs["rows"].file)
            return f"## Throwaway\\n\\n{len(rows)} rows of {', '.join(rows.estimator.unique())}.\\n"


        def summary(ctx, experiment):
            return []
    """,
}
THROWAWAY_CONFIG = """
name = "throwaway"
kind = "throwaway"
description = "a kind added as one folder"
estimators = ["scipy-kabsch"]
repeats = 3

[outputs.rows]
file = "throwaway.csv"
identifiers = ["estimator", "repeat"]
"""


def test_a_new_kind_is_one_folder_and_one_config(tmp_path):
    package = copy_packages(tmp_path / "code")
    folder = package / "experiments" / "kinds" / "throwaway"
    folder.mkdir()
    for name, text in THROWAWAY.items():
        (folder / name).write_text(textwrap.dedent(text).lstrip())
    config = tmp_path / "throwaway.toml"
    config.write_text(THROWAWAY_CONFIG)
    # On the numpy path: a fresh copy would compile the kernels (keyed by their folder), and this kind runs none.
    env = {**os.environ, "PYTHONPATH": str(tmp_path / "code"), "RIGIDBENCH_BACKEND": "numpy"}

    def cli(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            [sys.executable, "-m", "rigidbench.experiments.cli", *args],
            capture_output=True,
            text=True,
            env=env,
            cwd=tmp_path,
            timeout=600,
        )

    ran = cli("run", str(config), "--out", str(tmp_path / "results"))
    assert ran.returncode == 0, ran.stderr[-3000:]
    assert (tmp_path / "results" / "throwaway.csv").read_text().splitlines() == [
        "estimator,repeat",
        "scipy-kabsch,0",
        "scipy-kabsch,1",
        "scipy-kabsch,2",
    ]
    reported = cli("report", "--results", str(tmp_path / "results"), "--out", str(tmp_path / "paper" / "report.md"))
    assert reported.returncode == 0, reported.stderr[-3000:]
    assert "## Throwaway\n\n3 rows of scipy-kabsch.\n" in (tmp_path / "paper" / "report.md").read_text()
