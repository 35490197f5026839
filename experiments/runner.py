"""Run experiments from their configs, cell by cell, and publish each as one result set; `reproduce` runs them all,
then writes the report from the result files."""

from pathlib import Path

import pandas as pd
from tqdm import tqdm

import estimators
from estimators.registry import historical_names

from .config import ConfigError, Experiment, all_configs
from .datasets import MissingDataError
from .paths import CONFIG_DIR, PAPER_DIR, RESULTS_DIR
from .results import csv_text, result_set
from .resultset import check_writable_folder, publish


def estimator_names(experiment: Experiment) -> list[str]:
    """The experiment's estimators: every registered one for "all", else the listed ones (which must exist; a
    historical variant runs only when named)."""
    if experiment.estimators == "all":
        return estimators.names()
    known = estimators.names() + historical_names()
    unknown = [n for n in experiment.estimators if n not in known]
    if unknown:
        raise ConfigError(f"{experiment.name}.toml", "estimators", "registered names: " + ", ".join(known), unknown)
    return list(experiment.estimators)


def tables(experiment: Experiment, names: list[str], data_dir: Path | None = None) -> dict[str, pd.DataFrame]:
    """Every cell of the experiment, combined into its tables in the cells' own order (never the order they
    finish in), each with exactly the columns its kind declares."""
    kind = experiment.kind_spec
    module = kind.run_module()
    keys = module.cells(experiment, names)
    rows: dict[str, list[dict]] = {role: [] for role in kind.tables}
    bar = tqdm(keys, desc=experiment.name, unit="cell", leave=False, dynamic_ncols=True, disable=None)
    for key in bar:
        for role, part in module.run_cell(experiment, names, key, data_dir).items():
            for row in part:
                if set(row) != set(kind.tables[role]):
                    raise RuntimeError(f"a {kind.name} cell {key} wrote {role} columns {sorted(row)}; the kind "
                                       f"declares {sorted(kind.tables[role])}")  # fmt: skip
            rows[role] += part
    return {role: pd.DataFrame(rows[role], columns=list(columns)) for role, columns in kind.tables.items()}


def run(experiment: Experiment, out_dir: Path, data_dir: Path | None = None) -> list[Path]:
    """Run one experiment; publish its tables and provenance into `out_dir` as one set.

    Registration experiments read scans from `data_dir` (see `datasets.data_dir`) and raise MissingDataError,
    naming what is missing and where to get it, when they are not there.
    """
    check_writable_folder(out_dir)
    results = tables(experiment, estimator_names(experiment), data_dir)
    files = {experiment.outputs[role].file: csv_text(table) for role, table in results.items()}
    return publish(out_dir, result_set(experiment, files, out_dir))


def reproduce(
    out_dir: Path,
    paper_dir: Path | None = None,
    config_dir: Path = CONFIG_DIR,
    data_dir: Path | None = None,
    experiments: list[Experiment] | None = None,
) -> tuple[list[Path], list[str]]:
    """Run every config of `config_dir` (or the `experiments` given), then write the report and its figures from
    the result files (into `paper/`, or `<out_dir>/paper` for another out_dir). Returns (the files written, a
    message per experiment skipped because its data is missing)."""
    from .report import write_report

    if paper_dir is None:
        paper_dir = PAPER_DIR if out_dir.resolve() == RESULTS_DIR else out_dir / "paper"
    experiments = all_configs(config_dir) if experiments is None else experiments
    check_writable_folder(out_dir)
    check_writable_folder(paper_dir)
    written, skipped = [], []
    for experiment in tqdm(experiments, desc="reproduce", unit="experiment", dynamic_ncols=True, disable=None):
        try:
            written += run(experiment, out_dir, data_dir)
        except MissingDataError as error:
            skipped.append(f"{experiment.name}: {error}")
    written += write_report(out_dir, paper_dir, config_dir)
    return written, skipped
