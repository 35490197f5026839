"""`rigidbench diff` for people, on copies of the committed results/: the summary before the details, --only,
--limit and --details, configs named one by one, and folders that hold only some of the experiments."""

import re
import shutil
from pathlib import Path

import pandas as pd
import pytest
from copies import rewrite_table

from rigidbench.experiments import diff, provenance
from rigidbench.experiments.cli import main, parser
from rigidbench.experiments.config import CONFIG_DIR
from rigidbench.experiments.paths import RESULTS_DIR

MOVE = 1e-3  # every dq estimate moved by this relative amount
WORST = ("noise", "noise.csv", "median_rotation_deg", 1e-2)  # and one column of one table moved further


def _perturbed_dq(folder: Path, only: tuple[str, ...] = ()) -> None:
    """Move every non-identifier float of dq's rows by MOVE, and WORST's column by its own amount."""
    for experiment in diff.recorded_experiments(folder):
        if only and experiment.name not in only:
            continue
        for output in experiment.outputs.values():
            table = pd.read_csv(folder / output.file)
            if "estimator" not in output.identifiers or not (table.estimator == "dq").any():
                continue
            rows = table.estimator == "dq"
            for column in table.select_dtypes("float").columns.difference(output.identifiers):
                worst = (experiment.name, output.file, column) == WORST[:3]
                table.loc[rows, column] *= 1 + (WORST[3] if worst else MOVE)
            rewrite_table(folder, output.file, table)


@pytest.fixture(scope="module")
def perturbed(tmp_path_factory) -> Path:
    copy = tmp_path_factory.mktemp("perturbed") / "results"
    shutil.copytree(RESULTS_DIR, copy)
    _perturbed_dq(copy)
    return copy


def _diff(capsys, expected: Path, actual: Path, *more: str) -> tuple[int, list[str]]:
    code = main(["diff", str(expected), str(actual), *more])
    captured = capsys.readouterr()
    return code, (captured.out + captured.err).splitlines()


def _subset(tmp_path: Path, names: list[str], source: Path = RESULTS_DIR) -> Path:
    """A results folder holding the whole sets of these experiments only."""
    folder = tmp_path / "-".join(names)
    folder.mkdir()
    for experiment in diff.recorded_experiments(source):
        if experiment.name in names:
            for file in [provenance.provenance_name(experiment), *(o.file for o in experiment.outputs.values())]:
                shutil.copy(source / file, folder / file)
    return folder


def _drifted(lines: list[str]) -> int:
    return int(next(m[1] for line in lines if (m := re.fullmatch(r"(\d+) cell\(s\) drifted beyond tolerance", line))))


def test_a_perturbed_dq_is_summarised_in_under_30_lines_before_its_details(perturbed, capsys):
    code, lines = _diff(capsys, RESULTS_DIR, perturbed, "--configs-from-results")
    assert code == 1
    first_detail = next(i for i, line in enumerate(lines) if line.startswith("DRIFT"))
    summary = lines[:first_detail]
    assert len(summary) < 30, "\n".join(summary)
    experiment, file, column, amount = WORST
    headline = next(line for line in summary if line.startswith(f"{experiment}: "))
    assert f"worst by estimator: dq {amount:.1e} ({column})" in headline
    by_column = summary[summary.index(headline) + 1]
    assert by_column.startswith(f"    worst by column: {column} {amount:.1e} (dq)")
    # The default limit lists the 20 worst, starting with WORST's cells, and says how to see the rest.
    details = [line for line in lines if line.startswith("DRIFT")]
    assert len(details) == 20 and f"{file} " in details[0] and f"column {column}:" in details[0]
    total = _drifted(lines)
    assert (
        total > 1000
        and f"not listed: {total - 20:,} more drifting cell(s); --details lists every one" in lines[first_detail + 20]
    )
    for line in summary:  # every experiment's drift is a dq drift
        assert "worst by estimator:" not in line or re.search(r"worst by estimator: dq [^,]*$", line), line


def test_only_compares_the_experiments_named(perturbed, capsys):
    code, lines = _diff(capsys, RESULTS_DIR, perturbed, "--configs-from-results", "--only", "table3,fig4")
    assert code == 1
    compared = [line.split(":")[0] for line in lines if re.match(r"\w+: ", line) and "cells" in line]
    assert compared == ["fig4", "table3"]
    assert _diff(capsys, RESULTS_DIR, perturbed, "--configs-from-results", "--only", "fig4")[0] == 0
    code, lines = _diff(capsys, RESULTS_DIR, perturbed, "--only", "tabel3")
    said = "\n".join(lines)
    assert code == 2 and "'tabel3'" in said and "did you mean table3" in said
    assert "known experiments: degenerate, fig4" in said


def test_limit_and_details(perturbed, capsys):
    where = (RESULTS_DIR, perturbed, "--configs-from-results", "--only", "table3")
    drifting_columns = {  # table3's, in the tables that have an estimator column
        column
        for output in next(e for e in diff.recorded_experiments(RESULTS_DIR) if e.name == "table3").outputs.values()
        if "estimator" in output.identifiers
        for column in pd.read_csv(perturbed / output.file).select_dtypes("float").columns
    }
    code, lines = _diff(capsys, *where, "--limit", "3")
    total = _drifted(lines)
    assert code == 1 and sum(line.startswith("DRIFT") for line in lines) == 3 and total > 3
    assert any(line.startswith(f"not listed: {total - 3:,} more drifting cell(s)") for line in lines)
    by_column = next(line for line in lines if line.startswith("    worst by column: "))
    assert by_column.count("(dq)") == diff.SUMMARY_WORST and re.search(r", and \d+ more$", by_column)
    code, lines = _diff(capsys, *where, "--details")
    assert code == 1 and sum(line.startswith("DRIFT") for line in lines) == total
    assert not any(line.startswith("not listed") for line in lines)
    by_column = next(line for line in lines if line.startswith("    worst by column: "))
    named = {entry.split(" ")[0] for entry in by_column.removeprefix("    worst by column: ").split(", ")}
    assert "more" not in by_column and named <= drifting_columns and len(named) > diff.SUMMARY_WORST
    code, lines = _diff(capsys, *where, "--limit", "0")
    assert code == 1 and not any(line.startswith("DRIFT") for line in lines)


def test_a_bad_limit_is_refused(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["diff", str(RESULTS_DIR), str(RESULTS_DIR), "--limit", "some"])
    assert stop.value.code == 2 and "a whole number, not 'some'" in capsys.readouterr().err


def test_configs_names_one_config_file_or_several(capsys):
    code, lines = _diff(capsys, RESULTS_DIR, RESULTS_DIR, "--configs", str(CONFIG_DIR / "table3.toml"))
    assert code == 0 and [line.split(":")[0] for line in lines if "cells agree" in line] == ["table3"]
    files = [str(CONFIG_DIR / "table3.toml"), str(CONFIG_DIR / "fig4.toml"), str(CONFIG_DIR / "table3.toml")]
    code, lines = _diff(capsys, RESULTS_DIR, RESULTS_DIR, "--configs", *files)
    assert code == 0 and [line.split(":")[0] for line in lines if "cells agree" in line] == ["fig4", "table3"]


def test_a_folder_holding_some_experiments_is_compared_on_those(tmp_path, capsys):
    subset = _subset(tmp_path, ["table3", "fig4"])
    others = sorted(p.name.removesuffix(".provenance.json") for p in RESULTS_DIR.glob("*.provenance.json"))
    others = [name for name in others if name not in ("table3", "fig4")]
    code, lines = _diff(capsys, RESULTS_DIR, subset)
    assert code == 0 and lines[-1].startswith("results agree")
    assert [line.split(":")[0] for line in lines if "cells agree" in line] == ["fig4", "table3"]
    assert [line for line in lines if line.startswith("skipped")] == [
        f"skipped {name}: not in ACTUAL ({subset})" for name in others
    ]
    code, lines = _diff(capsys, subset, RESULTS_DIR, "--configs-from-results")
    assert code == 0 and [line for line in lines if line.startswith("skipped")] == [
        f"skipped {name}: not in EXPECTED ({subset})" for name in others
    ]
    assert _diff(capsys, subset, RESULTS_DIR, "--strict")[0] == 0  # ACTUAL holding more is no dropped experiment


def test_strict_refuses_an_actual_that_dropped_an_experiment(tmp_path, capsys):
    subset = _subset(tmp_path, ["table3"])
    code, lines = _diff(capsys, RESULTS_DIR, subset, "--strict", "--only", "table3,fig4")
    said = "\n".join(lines)
    assert code == 2 and f"--strict: {subset} lacks the fig4 result set(s)" in said and "agree" not in said
    assert _diff(capsys, RESULTS_DIR, subset, "--strict", "--only", "table3")[0] == 0


def test_strict_skips_an_experiment_whose_data_are_absent_and_only_then(tmp_path, capsys):
    # A run without the scans skips the ICP experiments (exit 0, a warning each): CI without the data still passes,
    # and one with the data still refuses a run that dropped them.
    subset, empty = _subset(tmp_path, ["table3"]), tmp_path / "no-data"
    empty.mkdir()
    only = ("--only", "table3,icp_bunny")
    code, lines = _diff(capsys, RESULTS_DIR, subset, "--strict", *only, "--data-dir", str(empty))
    skipped = [line for line in lines if line.startswith("skipped icp_bunny")]
    assert code == 0 and len(skipped) == 1 and "its data absent" in skipped[0] and str(empty) in skipped[0]
    code, lines = _diff(capsys, RESULTS_DIR, subset, "--strict", *only)  # the shared data beside the project
    assert code == 2 and f"--strict: {subset} lacks the icp_bunny result set(s)" in "\n".join(lines)


def test_a_set_with_some_of_its_files_is_refused_not_skipped(tmp_path, capsys):
    subset = _subset(tmp_path, ["table3"])
    (subset / "table3_agreement.csv").unlink()
    code, lines = _diff(capsys, RESULTS_DIR, subset)
    assert code == 2 and f"{subset / 'table3_agreement.csv'} is missing" in "\n".join(lines)
    (subset / "table3.provenance.json").unlink()
    code, lines = _diff(capsys, RESULTS_DIR, subset)
    assert code == 2 and f"{subset / 'table3.provenance.json'} is missing, yet {subset} holds" in "\n".join(lines)


def test_nothing_in_common_is_an_error(tmp_path, capsys):
    code, lines = _diff(capsys, _subset(tmp_path, ["table3"]), _subset(tmp_path, ["fig4"]))
    said = "\n".join(lines)
    assert code == 2 and "no experiment is in both" in said and "nothing was compared" in said
    assert "agree" not in said


def test_every_diff_argument_has_help():
    commands = next(a for a in parser()._actions if a.dest == "command")
    arguments = [a for a in commands.choices["diff"]._actions if a.dest != "help"]
    assert {a.dest for a in arguments} >= {"expected", "actual", "configs", "only", "limit", "details", "strict"}
    assert all(a.help and len(a.help) > 20 for a in arguments), [a.dest for a in arguments if not a.help]
