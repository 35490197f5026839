"""Run experiments from their configs and write results; `reproduce` runs them all and writes the report."""

from collections.abc import Callable
from pathlib import Path

import pandas as pd

import estimators

from . import degenerate, figures, mixed, montecarlo, noise, registration, report, timing
from .config import CONFIG_DIR, ConfigError, Experiment, all_configs
from .datasets import MissingDataError
from .results import csv_text, result_set
from .resultset import check_writable_folder, publish

ROOT = Path(__file__).resolve().parents[1]
RESULTS_DIR = ROOT / "results"
PAPER_DIR = ROOT / "paper"

KINDS: dict[str, Callable[..., dict[str, pd.DataFrame]]] = {
    "monte-carlo": montecarlo.run,
    "timing": timing.run,
    "noise-sweep": noise.run,
    "degenerate": degenerate.run,
    "mixed": mixed.run,
    "registration": registration.run,
}


def estimator_names(experiment: Experiment) -> list[str]:
    """The experiment's estimators: every registered one for "all", else the listed ones (which must exist)."""
    if experiment.estimators == "all":
        return estimators.names()
    unknown = [n for n in experiment.estimators if n not in estimators.names()]
    if unknown:
        raise ConfigError(
            f"{experiment.name}.toml", "estimators", "registered names: " + ", ".join(estimators.names()), unknown
        )
    return list(experiment.estimators)


def run(experiment: Experiment, out_dir: Path = RESULTS_DIR, data_dir: Path | None = None) -> list[Path]:
    """Run one experiment; publish its tables, its figure and its provenance into `out_dir` as one set.

    Registration experiments read scans from `data_dir` (see `datasets.data_dir`) and raise MissingDataError,
    naming what is missing and where to get it, when they are not there.
    """
    check_writable_folder(out_dir)
    names = estimator_names(experiment)
    if experiment.kind == "registration":
        tables = registration.run(experiment, names, data_dir)
    else:
        tables = KINDS[experiment.kind](experiment, names)
    files = {experiment.outputs[role].file: csv_text(table) for role, table in tables.items()}
    if experiment.figure:
        files[experiment.figure] = figures.svg_text(figures.FIGURES[experiment.kind](tables))
    return publish(out_dir, result_set(experiment, files))


def reproduce(
    out_dir: Path = RESULTS_DIR,
    paper_dir: Path | None = None,
    config_dir: Path = CONFIG_DIR,
    data_dir: Path | None = None,
) -> tuple[list[Path], list[str]]:
    """Run every config, then regenerate the report (into `paper/`, or `<out_dir>/paper` for another out_dir).

    Returns (the files written, a message per experiment skipped because its data is missing).
    """
    if paper_dir is None:
        paper_dir = PAPER_DIR if out_dir.resolve() == RESULTS_DIR else out_dir / "paper"
    experiments = all_configs(config_dir)
    check_writable_folder(out_dir)
    check_writable_folder(paper_dir)
    written, skipped = [], []
    for experiment in experiments:
        try:
            written += run(experiment, out_dir, data_dir)
        except MissingDataError as error:
            skipped.append(f"{experiment.name}: {error}")
    written.append(report.write_report(out_dir, paper_dir))
    return written, skipped
