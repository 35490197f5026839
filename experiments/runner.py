"""Run experiments from their configs, cell by cell, and publish each as one result set; `reproduce` runs them all,
then writes the report from the result files."""

import sys
import time
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
from tqdm import tqdm

from rigidbench import estimators
from rigidbench.estimators.registry import historical_names

from .atomic import check_writable_folder, publish
from .cellstore import CellStore, Usage, column_problem, round_trip
from .config import ConfigError, all_configs
from .datasets import MissingDataError
from .diff import published_by_this_code
from .executors import InProcess, OnDask, Outcome
from .experiment import Experiment
from .kinds import KINDS
from .paths import CONFIG_DIR, PAPER_DIR, RESULTS_DIR
from .provenance import csv_text, provenance_name, result_set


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


class CellsFailedError(RuntimeError):
    """Some cells raised; the others are stored, so a rerun with `--resume` computes only these."""

    def __init__(self, experiment: str, failures: dict[tuple, BaseException]) -> None:
        self.failures = failures
        listing = "; ".join(f"cell {key}: {type(error).__name__}: {error}" for key, error in failures.items())
        super().__init__(
            f"{experiment}: {len(failures)} cell(s) failed ({listing}); the other cells are kept, and "
            "`--resume` reruns only the failed ones"
        )


@dataclass
class CellCounts:
    """How a run came by its cells: computed now, or resumed from the store."""

    computed: int = 0
    resumed: int = 0


def tables(
    experiment: Experiment,
    names: list[str],
    data_dir: Path | None = None,
    executor: InProcess | OnDask | None = None,
    store: CellStore | None = None,
    resume: bool = False,
    counts: CellCounts | None = None,
    usage: Usage | None = None,
) -> dict[str, pd.DataFrame]:
    """Every cell of the experiment, combined into its tables in the cells' own key order (never the order they
    finish in), each with exactly the columns its kind declares. Each finished cell goes into `store` at once;
    with `resume`, the cells the store holds are not run again. `usage` is given every cell's count of the
    problems each path answered, per estimator."""
    kind = KINDS[experiment.kind]
    keys = kind.run_module().cells(experiment, names)
    executor = executor or InProcess()
    counts = counts if counts is not None else CellCounts()
    stored = {key: found for key in keys if resume and store and (found := store.load(key)) is not None}
    done = {key: tables for key, (tables, _) in stored.items()}
    cell_usage = {key: used for key, (_, used) in stored.items()}
    counts.resumed += len(done)
    todo = [key for key in keys if key not in done]
    failures: dict[tuple, BaseException] = {}
    progress = CellProgress(experiment.name, len(keys), len(done))
    parallelism = executor.parallelism  # on Dask a round trip to the scheduler: once, not per finished cell
    with progress:
        for outcome in executor.run(experiment, names, todo, data_dir):
            if outcome.tables is None:
                failures[outcome.key] = outcome.error
                say(f"{experiment.name}: cell {outcome.key} failed: {outcome.described}")
            else:
                # The stored form, whether stored or not: a resumed run publishes the same bytes (Sec. 16).
                cell = round_trip(outcome.tables, f"a {kind.name} cell {outcome.key}")
                problem = column_problem(kind.tables, cell)
                if problem is not None:
                    raise RuntimeError(f"a {kind.name} cell {outcome.key} is malformed: {problem}")
                done[outcome.key] = cell
                cell_usage[outcome.key] = outcome.usage or {}
                counts.computed += 1
                if store is not None:
                    store.save(outcome.key, cell, cell_usage[outcome.key])
            pending = len(keys) - len(done) - len(failures)
            progress.finished(outcome, running=min(pending, parallelism), failed=len(failures))
    if failures:
        raise CellsFailedError(experiment.name, failures)
    if usage is not None:
        for key in keys:
            for name, paths in cell_usage[key].items():
                for path, problems in paths.items():
                    usage.setdefault(name, {})[path] = usage.get(name, {}).get(path, 0) + problems
    rows: dict[str, list[dict]] = {role: [] for role in kind.tables}
    for key in keys:
        for role, part in done[key].items():
            rows[role] += part
    return {role: pd.DataFrame(rows[role], columns=list(columns)) for role, columns in kind.tables.items()}


def on_terminal() -> bool:
    """Whether stderr is a terminal, which shows progress bars; a log (CI, a file) gets a line per event instead."""
    return sys.stderr.isatty()


def say(message: str) -> None:
    """A progress line on stderr, clear of any bar drawn there."""
    tqdm.write(f"rigidbench: {message}", file=sys.stderr)


class CellProgress:
    """An experiment's finished cells: a bar on a terminal; else one line per cell on stderr, since a log shows no
    bar (CI would otherwise print nothing until the experiment ends)."""

    def __init__(self, experiment: str, total: int, resumed: int) -> None:
        self.experiment, self.total, self.count = experiment, total, resumed
        self.started = time.perf_counter()
        self.bar = tqdm(
            total=total,
            initial=resumed,
            desc=experiment,
            unit="cell",
            leave=False,
            dynamic_ncols=True,
            disable=not on_terminal(),
        )

    def __enter__(self) -> "CellProgress":
        return self

    def __exit__(self, *exception) -> None:
        self.bar.close()

    def finished(self, outcome: Outcome, running: int, failed: int) -> None:
        """One more cell done (or failed): `running` cells are under way, `failed` have failed so far."""
        self.count += 1
        self.bar.update(1)
        self.bar.set_postfix(running=running, failed=failed, refresh=False)
        if self.bar.disable:
            state = "failed" if outcome.seconds is None else f"done in {outcome.seconds:.1f} s"
            elapsed = time.perf_counter() - self.started
            say(f"{self.experiment}: cell {self.count} of {self.total} {outcome.key} {state} ({elapsed:.1f} s so far)")


def checked_store(experiment: Experiment, names: list[str], out_dir: Path) -> CellStore:
    """The experiment's cell store, once its result files and its cells are known to be writable into `out_dir`:
    checked before any cell is computed (docs/design.md, Sec. 12)."""
    files = [output.file for output in experiment.outputs.values()] + [provenance_name(experiment)]
    check_writable_folder(out_dir, files)
    store = CellStore(out_dir, experiment, names)
    store.check()
    return store


def run(
    experiment: Experiment,
    out_dir: Path,
    data_dir: Path | None = None,
    executor: InProcess | OnDask | None = None,
    resume: bool = False,
    counts: CellCounts | None = None,
) -> list[Path]:
    """Run one experiment; publish its tables and provenance into `out_dir` as one set.

    Every finished cell is kept under `out_dir` until the set is published, so an interrupted run loses no
    finished cell and `resume=True` picks up where it stopped. Registration experiments read scans from
    `data_dir` (see `datasets.data_dir`) and raise MissingDataError, naming what is missing and where to get it,
    when they are not there.
    """
    started = time.perf_counter()
    names = estimator_names(experiment)
    store = checked_store(experiment, names, out_dir)
    _say_which_kernels_are_unchecked(names)
    if resume and published_by_this_code(out_dir, experiment):
        if counts is not None:
            counts.resumed += len(KINDS[experiment.kind].run_module().cells(experiment, names))
        if not on_terminal():
            say(f"{experiment.name}: already published by this code in {out_dir}; nothing to run")
        return []  # the whole set is there already
    usage: Usage = {}
    counts = counts if counts is not None else CellCounts()
    before = counts.computed, counts.resumed
    results = tables(experiment, names, data_dir, executor, store, resume, counts, usage)
    files = {experiment.outputs[role].file: csv_text(table) for role, table in results.items()}
    written = publish(out_dir, result_set(experiment, files, out_dir, usage))
    store.clear()
    if not on_terminal():
        computed, resumed = counts.computed - before[0], counts.resumed - before[1]
        say(
            f"{experiment.name}: finished in {time.perf_counter() - started:.1f} s, {computed} cell(s) computed "
            f"and {resumed} resumed; published in {out_dir}"
        )
    return written


def _say_which_kernels_are_unchecked(names: list[str]) -> None:
    """Warn here, in the process the user watches, for each built-in whose kernel is not checked against today's
    sources (the cells may run elsewhere, or silence warnings): it runs on its numpy path (`estimators.agreement`).
    This loads the kernels too, so a first run compiles them here, its lines on stderr ahead of any progress bar."""
    from rigidbench.estimators import backend, compiled

    for name in names:
        if name in compiled.METHODS:
            backend.kernels_for(name)


def reproduce(
    out_dir: Path,
    paper_dir: Path | None = None,
    config_dir: Path = CONFIG_DIR,
    data_dir: Path | None = None,
    experiments: list[Experiment] | None = None,
    executor: InProcess | OnDask | None = None,
    resume: bool = False,
    counts: CellCounts | None = None,
) -> tuple[list[Path], list[str]]:
    """Run every config of `config_dir` (or the `experiments` given), then write the report and its figures from
    the result files (into `paper/`, or `<out_dir>/paper` for another out_dir). Returns (the files written, a
    message per experiment skipped because its data is missing)."""
    from .report import write_report

    if paper_dir is None:
        paper_dir = PAPER_DIR if out_dir.resolve() == RESULTS_DIR else out_dir / "paper"
    experiments = all_configs(config_dir) if experiments is None else experiments
    check_writable_folder(out_dir)
    check_writable_folder(paper_dir, what="--paper")
    for experiment in experiments:  # every output path, before the first experiment's cells
        names = estimator_names(experiment)
        checked_store(experiment, names, out_dir)
        _say_which_kernels_are_unchecked(names)  # and a first run's compile lines, before any bar is drawn
    written, skipped = [], []
    for experiment in tqdm(
        experiments, desc="reproduce", unit="experiment", dynamic_ncols=True, disable=not on_terminal()
    ):
        try:
            written += run(experiment, out_dir, data_dir, executor, resume, counts)
        except MissingDataError as error:
            skipped.append(f"{experiment.name}: {error}")
    written += write_report(out_dir, paper_dir, config_dir)
    return written, skipped
