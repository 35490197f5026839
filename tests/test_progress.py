"""Progress of `rigidbench run` and `reproduce`: a bar on a terminal, one line per finished cell and per finished
experiment in a log (CI), where a bar shows nothing."""

import io
import re
import sys

import pytest

from rigidbench.experiments import config, runner
from rigidbench.experiments.cellstore import round_trip
from rigidbench.experiments.executors import run_cell
from rigidbench.experiments.kinds import KINDS
from rigidbench.experiments.paths import CONFIG_DIR

# The degenerate study shrunk to three cells of two trials each.
SMALL = {
    "estimators": ["dq"],
    "degenerate_study": {
        "cases": ["planar", "collinear", "nearly-collinear"],
        "closeness": [1e-1],
        "noise_levels": [0.0],
        "trials": 2,
    },
}
CELL_LINE = re.compile(r"^rigidbench: degenerate: cell (\d+) of (\d+) (.+) done in \d+\.\d s \(\d+\.\d s so far\)$")


class _Terminal(io.StringIO):
    """A stderr that says it is a terminal, as a user's shell is."""

    def isatty(self) -> bool:
        return True


@pytest.fixture
def small():
    experiment = config.load(CONFIG_DIR / "degenerate.toml", overrides=SMALL)
    keys = KINDS[experiment.kind].run_module().cells(experiment, ["dq"])
    return experiment, keys


def test_a_log_gets_one_line_per_cell_and_per_experiment(small, capsys, tmp_path):
    experiment, keys = small
    runner.run(experiment, tmp_path / "out")
    lines = capsys.readouterr().err.splitlines()
    cells = [match for line in lines if (match := CELL_LINE.match(line))]
    assert [int(m[1]) for m in cells] == list(range(1, len(keys) + 1))
    assert {int(m[2]) for m in cells} == {len(keys)}
    assert sorted(m[3] for m in cells) == sorted(str(key) for key in keys)  # each cell named once
    finished = [line for line in lines if line.startswith("rigidbench: degenerate: finished in ")]
    assert len(finished) == 1 and f"{len(keys)} cell(s) computed and 0 resumed" in finished[0]


def test_a_resumed_run_counts_on_from_the_stored_cells(small, capsys, tmp_path):
    experiment, keys = small
    out = tmp_path / "out"
    store = runner.checked_store(experiment, ["dq"], out)
    store.save(keys[0], *_cell(experiment, keys[0]))  # one cell finished before an interruption
    capsys.readouterr()
    runner.run(experiment, out, resume=True)
    cells = [m for line in capsys.readouterr().err.splitlines() if (m := CELL_LINE.match(line))]
    assert [int(m[1]) for m in cells] == list(range(2, len(keys) + 1))
    assert str(keys[0]) not in {m[3] for m in cells}


def _cell(experiment, key):
    tables, usage, _ = run_cell(experiment, ["dq"], key, None)
    return round_trip(tables, f"cell {key}"), usage


def test_a_terminal_gets_the_bar_and_no_cell_lines(small, monkeypatch, tmp_path):
    experiment, _ = small
    terminal = _Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    runner.run(experiment, tmp_path / "out")
    written = terminal.getvalue()
    assert "degenerate:" in written  # the bar, drawn with the experiment's name
    assert not any(CELL_LINE.match(line) for line in re.split(r"[\r\n]", written))
    assert "finished in" not in written


def test_cells_run_on_dask_report_their_own_seconds(small, capsys, tmp_path):
    pytest.importorskip("dask.distributed")
    from rigidbench.experiments.executors import dask_executor

    experiment, keys = small
    with dask_executor(workers=1) as executor:
        runner.run(experiment, tmp_path / "out", executor=executor)
    cells = [m for line in capsys.readouterr().err.splitlines() if (m := CELL_LINE.match(line))]
    assert sorted(m[3] for m in cells) == sorted(str(key) for key in keys)
