"""Run experiments from their configs and write results; `reproduce` runs them all and writes the report."""

from collections.abc import Callable
from pathlib import Path

import pandas as pd

import estimators

from . import degenerate, figures, mixed, montecarlo, noise, report, timing
from .config import CONFIG_DIR, ConfigError, Experiment, all_configs
from .results import write_provenance, write_table

ROOT = Path(__file__).resolve().parents[1]
RESULTS_DIR = ROOT / "results"
PAPER_DIR = ROOT / "paper"

KINDS: dict[str, Callable[[Experiment, list[str]], dict[str, pd.DataFrame]]] = {
    "monte-carlo": montecarlo.run,
    "timing": timing.run,
    "noise-sweep": noise.run,
    "degenerate": degenerate.run,
    "mixed": mixed.run,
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


def run(experiment: Experiment, out_dir: Path = RESULTS_DIR) -> list[Path]:
    """Run one experiment; write its tables, its figure and its provenance into `out_dir`."""
    tables = KINDS[experiment.kind](experiment, estimator_names(experiment))
    written = []
    for role, table in tables.items():
        path = out_dir / experiment.outputs[role].file
        write_table(table, path)
        written.append(path)
    if experiment.figure:
        path = out_dir / experiment.figure
        figures.save_svg(figures.FIGURES[experiment.name](tables[next(iter(tables))]), path)
        written.append(path)
    written.append(write_provenance(out_dir, experiment))
    return written


def reproduce(out_dir: Path = RESULTS_DIR, paper_dir: Path | None = None, config_dir: Path = CONFIG_DIR) -> list[Path]:
    """Run every config, then regenerate the report (into `paper/`, or `<out_dir>/paper` for another out_dir)."""
    if paper_dir is None:
        paper_dir = PAPER_DIR if out_dir.resolve() == RESULTS_DIR else out_dir / "paper"
    written = []
    for experiment in all_configs(config_dir):
        written += run(experiment, out_dir)
    written.append(report.write_report(out_dir, paper_dir))
    return written
