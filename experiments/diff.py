"""Reading result folders back and comparing them: the diff CI runs against the committed results, cell by cell
within each output's tolerances, after checking each set against its provenance (`provenance.py` writes it)."""

import difflib
import hashlib
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from .cellstore import code_sha256
from .config import Experiment, Output, build_experiment, config_paths, load
from .provenance import experiment_estimators, provenance_name


class UncomparableError(ValueError):
    """The results cannot be compared: a folder or file is missing or unreadable, or a set does not match its
    provenance. `rigidbench diff` exits 2 on it, naming the path."""


class MissingResultError(UncomparableError):
    """A result file expected by a config is absent from one side of a diff."""


def _read_csv(path: Path) -> pd.DataFrame:
    if not path.is_file():
        raise MissingResultError(f"{path} is missing: regenerate it with `rigidbench run` or `rigidbench reproduce`")
    try:
        return pd.read_csv(path)
    except (OSError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as error:
        raise UncomparableError(f"{path} cannot be read as a result table: {error}") from None


def published_by_this_code(folder: Path, experiment: Experiment) -> bool:
    """Whether `folder` holds a whole result set of this config made by this code and these estimators, at their
    versions (what `--resume` skips): the identity a stored cell carries (docs/design.md, Sec. 16)."""
    try:
        record = check_provenance(folder, experiment)
    except UncomparableError:
        return False
    return record.get("code_sha256") == code_sha256() and record.get("estimators") == experiment_estimators(experiment)


def read_provenance(path: Path) -> dict[str, Any]:
    """A provenance record, refused (UncomparableError naming the file) unless it is a JSON object whose config
    hash is a string and whose file hashes map names to strings."""
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError, RecursionError) as error:
        raise UncomparableError(
            f"{path} is not a readable provenance record ({type(error).__name__}: {error})"
        ) from None
    if not isinstance(record, dict):
        why = f"a JSON {type(record).__name__}, not an object"
    elif not isinstance(record.get("config_sha256"), str):
        why = "its config_sha256 is missing or not a string"
    elif not isinstance(files := record.get("files"), dict) or not all(isinstance(h, str) for h in files.values()):
        why = "its files are missing or not a mapping of file names to sha256 strings"
    else:
        return record
    raise UncomparableError(f"{path} is not a readable provenance record: {why}; regenerate it with `rigidbench run`")


def check_provenance(folder: Path, experiment: Experiment) -> dict[str, Any]:
    """The set in `folder` was made from this config, and each of its files is the one its provenance records:
    a table edited by hand, or a set mixed from two runs, is refused rather than compared. Returns the record."""
    path = folder / provenance_name(experiment)
    if not path.is_file():
        raise MissingResultError(f"{path} is missing: regenerate the {experiment.name} results with `rigidbench run`")
    record = read_provenance(path)
    config_sha256, hashes = record["config_sha256"], record["files"]
    if config_sha256 != experiment.digest:
        raise UncomparableError(
            f"{path}: the results in {folder} were made from another {experiment.name} config than the one "
            f"compared against (config sha256 {config_sha256[:12]}... against {experiment.digest[:12]}...); "
            f"regenerate them with `rigidbench run`"
        )
    for name in [o.file for o in experiment.outputs.values()]:
        file = folder / name
        if not file.is_file():
            raise MissingResultError(f"{file} is missing: regenerate it with `rigidbench run`")
        if hashlib.sha256(file.read_bytes()).hexdigest() != hashes.get(name):
            raise UncomparableError(
                f"{file} is not the file its provenance {path.name} records: it was changed after it was written, "
                f"or the set mixes two runs; regenerate the {experiment.name} results with `rigidbench run`"
            )
    return record


ESTIMATOR_COLUMNS = ("estimator", "method")
"""The identifier columns that name a row's estimator, first found wins: most tables name it `estimator`; Table 3's
limits and readings name the paper's methods (SVD, DQ) `method`."""


@dataclass(frozen=True)
class Drift:
    file: str
    row: str  # identifier values, and the line in the expected file
    column: str
    expected: Any
    actual: Any
    tolerance: str
    loose: bool = False
    estimator: str = ""  # the row's estimator identifier, where its table has one

    def __str__(self) -> str:
        kind = "loose (not a failure)" if self.loose else "DRIFT"
        return (
            f"{kind} {self.file} {self.row} column {self.column}: expected {self.expected}, "
            f"actual {self.actual}, tolerance {self.tolerance}"
        )

    @property
    def relative(self) -> float | None:
        """|actual - expected| / |expected|: inf from an expected zero or to or from a NaN or an infinity, None
        where the cell is not a number on both sides (a row or a header that differs, a changed label)."""
        numeric = all(pd.api.types.is_number(v) and not pd.api.types.is_bool(v) for v in (self.expected, self.actual))
        if not numeric:
            return None
        expected, actual = float(self.expected), float(self.actual)
        if not (math.isfinite(expected) and math.isfinite(actual)) or expected == 0:
            return math.inf
        return abs(actual - expected) / abs(expected)


def _same(expected: Any, actual: Any) -> bool:
    both_nan = isinstance(expected, float) and isinstance(actual, float) and math.isnan(expected) and math.isnan(actual)
    return both_nan or expected == actual


class _NaN:
    """One value for every NaN identifier: NaN != NaN, so NaN keys would never match (the rows are the same)."""

    def __repr__(self) -> str:
        return "nan"


_NAN = _NaN()


def _identity(row: pd.Series, keys: list[str]) -> tuple:
    return tuple(_NAN if isinstance(row[k], float) and math.isnan(row[k]) else row[k] for k in keys)


def rows_by_identity(table: pd.DataFrame, keys: list[str]) -> dict[tuple, tuple[int, pd.Series]]:
    """Each row of `table` under its identifier values (a NaN identifier matching a NaN), with its position: how a
    row of one result table is found in another."""
    return {_identity(row, keys): (line, row) for line, row in table.iterrows()}


def diff_table(
    expected_path: Path, actual_path: Path, output: Output, estimators: set[str] | None = None
) -> list[Drift]:
    """Identifier columns exactly, numeric columns within the output's tolerances, every drifting cell.

    With `estimators`, only the rows of those estimators are compared, and only those present in both tables (a
    run with other estimators beside them has other comparison rows).
    """
    return _compare_table(expected_path, actual_path, output, estimators)[1]


def _compare_table(
    expected_path: Path, actual_path: Path, output: Output, estimators: set[str] | None = None
) -> tuple[int, list[Drift]]:
    """`diff_table`'s drifts, after the number of cells compared: each value cell of a row on both sides, and
    one per row on one side only."""
    expected, actual = _read_csv(expected_path), _read_csv(actual_path)
    if estimators is not None and "estimator" in expected.columns:
        expected = expected[expected.estimator.isin(estimators)]
        actual = actual[actual.estimator.isin(estimators)]
        keys = [k for k in output.identifiers if k in expected.columns]
        expected = expected.merge(actual[keys], on=keys).reset_index(drop=True)
    file = output.file
    drifts = []
    if list(expected.columns) != list(actual.columns):
        return 1, [Drift(file, "header", "(columns)", list(expected.columns), list(actual.columns), "exact")]
    keys = output.identifiers
    missing_keys = [k for k in keys if k not in expected.columns]
    if missing_keys:
        return 1, [Drift(file, "header", ", ".join(missing_keys), "identifier columns", "absent", "exact")]
    for side, table in (("expected", expected), ("actual", actual)):
        if table.duplicated(keys).any():
            raise UncomparableError(f"{file} ({side}): identifier columns {keys} do not identify rows uniquely")
    expected_rows = rows_by_identity(expected, keys)
    actual_rows = {key: row for key, (_, row) in rows_by_identity(actual, keys).items()}

    def label(key: tuple, line: int | None) -> str:
        where = ", ".join(f"{k}={v}" for k, v in zip(keys, key, strict=True))
        return f"row ({where})" + (f" (line {line + 2})" if line is not None else "")

    named = next((keys.index(c) for c in ESTIMATOR_COLUMNS if c in keys), None)

    def estimator_of(key: tuple) -> str:
        return "" if named is None else str(key[named])

    extra = actual_rows.keys() - expected_rows.keys()
    for key in extra:
        drifts.append(Drift(file, label(key, None), "(row)", "absent", "present", "exact", estimator=estimator_of(key)))
    values = [c for c in expected.columns if c not in keys]
    cells = len(extra)
    for key, (line, row) in expected_rows.items():
        if key not in actual_rows:
            drifts.append(
                Drift(file, label(key, line), "(row)", "present", "absent", "exact", estimator=estimator_of(key))
            )
            cells += 1
            continue
        other = actual_rows[key]
        cells += len(values)
        for column in values:
            e, a = row[column], other[column]
            tolerance = output.tolerance_of(column, row[output.regime_column] if output.regime_column else None)
            numeric = pd.api.types.is_number(e) and pd.api.types.is_number(a)
            if numeric and tolerance.accepts(float(e), float(a)):
                continue
            if not numeric and _same(e, a):
                continue
            text = tolerance.describe() if numeric else "exact"
            loose = numeric and tolerance.loose
            drifts.append(Drift(file, label(key, line), column, e, a, text, loose, estimator_of(key)))
    return cells, drifts


def recorded_experiments(folder: Path) -> list[Experiment]:
    """The experiments whose result sets `folder` holds, from the effective configs their provenance records."""
    if not Path(folder).is_dir():
        raise UncomparableError(f"{folder} is not a results folder (it does not exist or is not a folder)")
    experiments = []
    for path in sorted(Path(folder).glob("*.provenance.json")):
        config = read_provenance(path).get("config")
        if not isinstance(config, dict):
            raise UncomparableError(f"{path} is not a readable provenance record: it records no config")
        try:
            experiments.append(build_experiment(config, path))
        except ValueError as error:  # a ConfigError naming the file and key
            raise UncomparableError(f"{path} is not a readable provenance record ({error})") from None
    return experiments


@dataclass(frozen=True)
class Provenances:
    """What the two sides' provenance says beyond the numbers: warnings (other code or other paths ran), and the
    sets made from uncommitted changes to files their run read, which `diff --strict` refuses."""

    warnings: list[str]
    dirty: list[str]


def compare_provenance(expected_dir: Path, actual_dir: Path, experiments: list[Experiment]) -> Provenances:
    """Warnings where the sets were made by other code (an estimator's code fingerprint), on other paths (compiled
    kernel, numpy reference, the kernel left unused), and the sets made from a dirty tree."""
    dirty: list[str] = []
    code: dict[str, list[str]] = {}
    paths: dict[tuple[str, str, str], list[str]] = {}
    for experiment in experiments:
        records = [read_provenance(folder / provenance_name(experiment)) for folder in (expected_dir, actual_dir)]
        for folder, record in zip((expected_dir, actual_dir), records, strict=True):
            changed = record.get("git_dirty_read", record.get("git_dirty_paths") if record.get("git_dirty") else [])
            if changed:
                dirty.append(
                    f"{folder}/{provenance_name(experiment)} was made from uncommitted changes to "
                    f"{', '.join(map(str, changed))}"
                )
        expected, actual = (r.get("code_paths") if isinstance(r.get("code_paths"), dict) else {} for r in records)
        for name in sorted(set(expected) & set(actual)):
            if expected[name].get("code_sha256") != actual[name].get("code_sha256"):
                code.setdefault(name, []).append(experiment.name)
            ran = tuple(_paths_taken(record.get("problems")) for record in (expected[name], actual[name]))
            if ran[0] != ran[1]:
                paths.setdefault((name, *ran), []).append(experiment.name)
    warnings = [
        f"{name}'s code differs between {expected_dir} and {actual_dir} (in {', '.join(names)})"
        for name, names in code.items()
    ]
    warnings += [
        f"{name} ran on {first} in {expected_dir} but on {second} in {actual_dir} (in {', '.join(names)})"
        for (name, first, second), names in paths.items()
    ]
    return Provenances(warnings, dirty)


def _paths_taken(problems: object) -> str:
    """The code that answered an estimator's problems; deferrals to the numpy path are left out, since which
    problems a kernel leaves near a threshold depends on the CPU's rounding."""
    counts = problems if isinstance(problems, dict) else {}
    taken = [path for path in ("compiled", "reference", "own") if counts.get(path)]
    labels = {"compiled": "the compiled kernel", "reference": "the numpy reference path", "own": "its own code"}
    return " and ".join(labels[path] for path in taken) or "no problem"


def diff_results(expected_dir: Path, actual_dir: Path, experiments: list[Experiment]) -> list[Drift]:
    """Every drifting cell of every output table the experiments declare, after checking that both sides hold
    whole result sets made from these configs (`check_provenance`)."""
    if not experiments:
        raise UncomparableError("no experiment configs to compare against")
    _require_folders(expected_dir, actual_dir)
    return [d for experiment in experiments for d in _diff_experiment(expected_dir, actual_dir, experiment).drifts]


def _require_folders(*folders: Path) -> None:
    for folder in folders:
        if not folder.is_dir():
            raise UncomparableError(f"{folder} is not a results folder (it does not exist or is not a folder)")


@dataclass(frozen=True)
class ExperimentDiff:
    """One experiment's comparison: how many cells were compared and every drift among them, loose or not."""

    name: str
    cells: int
    drifts: list[Drift]

    @property
    def failures(self) -> list[Drift]:
        return [d for d in self.drifts if not d.loose]


def _diff_experiment(expected_dir: Path, actual_dir: Path, experiment: Experiment) -> ExperimentDiff:
    for folder in (expected_dir, actual_dir):
        check_provenance(folder, experiment)
    cells, drifts = 0, []
    for output in experiment.outputs.values():
        counted, found = _compare_table(expected_dir / output.file, actual_dir / output.file, output)
        cells, drifts = cells + counted, drifts + found
    return ExperimentDiff(experiment.name, cells, drifts)


@dataclass(frozen=True)
class ResultsDiff:
    """What `rigidbench diff` reports: the experiments compared, one line per experiment left out (held by one
    side only), and what the two sides' provenance says (`compare_provenance`)."""

    experiments: list[ExperimentDiff]
    skipped: list[str]
    provenances: Provenances

    @property
    def drifts(self) -> list[Drift]:
        return [d for e in self.experiments for d in e.drifts]

    @property
    def failures(self) -> list[Drift]:
        return [d for d in self.drifts if not d.loose]


def load_configs(paths: Sequence[Path]) -> list[Experiment]:
    """The experiments of `paths`, each a folder of configs (every *.toml in it) or one config file, sorted by
    name; the same config reached twice counts once, two different configs of one name are refused."""
    found: dict[str, tuple[Path, Experiment]] = {}
    for path in map(Path, paths):
        for file in [path] if path.suffix == ".toml" or path.is_file() else config_paths(path):
            experiment = load(file)
            first, earlier = found.setdefault(experiment.name, (file, experiment))
            if earlier.digest != experiment.digest:
                raise UncomparableError(
                    f"{first} and {file} are two different configs of the experiment {experiment.name}: "
                    f"name only one of them in --configs"
                )
    return [experiment for _, (_, experiment) in sorted(found.items())]


def select_experiments(experiments: list[Experiment], names: Sequence[str]) -> list[Experiment]:
    """The experiments named (all of them when `names` is empty); an unknown name is refused with the closest
    known ones and the full list."""
    known = [e.name for e in experiments]
    for name in names:
        if name not in known:
            close = difflib.get_close_matches(name, known, n=3)
            hint = f"did you mean {' or '.join(close)}? " if close else ""
            raise UncomparableError(f"no experiment is named {name!r}: {hint}known experiments: {', '.join(known)}")
    return [e for e in experiments if e.name in names] if names else experiments


def _held(folder: Path, experiment: Experiment) -> bool:
    """Whether `folder` holds a result set of `experiment`: its provenance is there (`check_provenance` then
    requires the rest). Tables without their provenance are a broken set, refused, not an absent one."""
    provenance = folder / provenance_name(experiment)
    if provenance.exists():
        return True
    strays = [o.file for o in experiment.outputs.values() if (folder / o.file).exists()]
    if strays:
        raise MissingResultError(
            f"{provenance} is missing, yet {folder} holds {', '.join(strays)} of that set: regenerate the "
            f"{experiment.name} results with `rigidbench run`"
        )
    return False


def _data_absent(experiment: Experiment, data_dir: Path | str | None) -> list[str]:
    """Why the measured datasets the experiment reads (its settings' `datasets()`) are not in `data_dir`."""
    from . import datasets  # only for a set one side lacks: the data's readers need scipy

    needed = getattr(experiment.settings, "datasets", tuple)()
    return datasets.absent(needed, datasets.data_dir(data_dir)) if needed else []


def compare_results(
    expected_dir: Path,
    actual_dir: Path,
    experiments: list[Experiment],
    only: Sequence[str] = (),
    strict: bool = False,
    data_dir: Path | str | None = None,
) -> ResultsDiff:
    """Compare the experiments (those in `only`, if given) whose result sets both folders hold, cell by cell
    within their tolerances, and their provenance.

    An experiment held by one side only is skipped and said so; `strict` (CI) refuses one that EXPECTED holds and
    ACTUAL lacks, since a run that dropped an experiment proves nothing about it, unless the measured data it reads
    are absent from `data_dir` (`datasets.data_dir`): a run without them skips it, as `run` and `reproduce` do. A
    set with some of its files missing, or not the files its provenance records, is refused as in
    `check_provenance`, and so is a diff that compares nothing.
    """
    if not experiments:
        raise UncomparableError("no experiment configs to compare against")
    _require_folders(expected_dir, actual_dir)
    selected = select_experiments(experiments, only)
    both, skipped, dropped, neither = [], [], [], []
    for experiment in selected:
        held = _held(expected_dir, experiment), _held(actual_dir, experiment)
        if all(held):
            both.append(experiment)
        elif held[0] and (reasons := _data_absent(experiment, data_dir)):
            skipped.append(f"skipped {experiment.name}: not in ACTUAL ({actual_dir}), its data absent: {reasons[0]}")
        elif held[0]:
            skipped.append(f"skipped {experiment.name}: not in ACTUAL ({actual_dir})")
            dropped.append(experiment.name)
        elif held[1]:
            skipped.append(f"skipped {experiment.name}: not in EXPECTED ({expected_dir})")
        else:
            neither.append(experiment.name)
    if not only:  # sets ACTUAL alone holds of experiments not among those to compare
        names = {e.name for e in experiments}
        for path in sorted(actual_dir.glob("*.provenance.json")):
            name = path.name.removesuffix(".provenance.json")
            if name not in names and not (expected_dir / path.name).exists():
                skipped.append(f"skipped {name}: not in EXPECTED ({expected_dir})")
    if neither:
        skipped.append(f"skipped, in neither folder: {', '.join(neither)}")
    if strict and dropped:
        raise UncomparableError(
            f"--strict: {actual_dir} lacks the {', '.join(dropped)} result set(s) that {expected_dir} holds; a run "
            f"that drops an experiment must not pass (run it, or name the experiments to compare with --only)"
        )
    if not both:
        raise UncomparableError(
            f"no experiment is in both {expected_dir} and {actual_dir}, so nothing was compared ({'; '.join(skipped)})"
        )
    compared = [_diff_experiment(expected_dir, actual_dir, experiment) for experiment in both]
    return ResultsDiff(compared, skipped, compare_provenance(expected_dir, actual_dir, both))


def _severity(drift: Drift) -> float:
    """The relative drift as the summary prints it (two digits), so that drifts alike rank as ties and keep the
    tables' order; a cell that is not a number on both sides ranks first."""
    relative = drift.relative
    return math.inf if relative is None else float(f"{relative:.1e}")


def _amount(drift: Drift) -> str:
    relative = drift.relative
    return "changed" if relative is None else f"{relative:.1e}"


def _worst(drifts: list[Drift], group: str, beside: str, shown: int | None) -> str:
    """Each group's worst drift (by column or by estimator), worst first, with the other attribute in brackets:
    the `shown` worst groups, or all of them with `shown` None."""
    worst: dict[str, Drift] = {}
    for drift in drifts:
        key = getattr(drift, group)
        if key and (key not in worst or _severity(drift) > _severity(worst[key])):
            worst[key] = drift
    ranked = sorted(worst.values(), key=_severity, reverse=True)
    shown_text = [
        f"{getattr(d, group)} {_amount(d)}" + (f" ({getattr(d, beside)})" if getattr(d, beside) else "")
        for d in ranked[:shown]
    ]
    more = f", and {len(ranked) - len(shown_text)} more" if len(ranked) > len(shown_text) else ""
    return ", ".join(shown_text) + more


SUMMARY_WORST = 3
"""How many estimators and columns the summary names per experiment, the worst first, unless told."""


def summary_lines(result: ResultsDiff, shown: int | None = SUMMARY_WORST) -> list[str]:
    """Per experiment: cells compared, cells drifted and loose differences, and the worst relative drift of the
    `shown` worst estimators and columns (all with `shown` None), at most two lines an experiment; then the
    experiments skipped."""
    lines = []
    for experiment in result.experiments:
        failures = experiment.failures
        loose = len(experiment.drifts) - len(failures)
        if failures:
            line = f"{experiment.name}: {len(failures):,} of {experiment.cells:,} cells drifted"
        else:
            line = f"{experiment.name}: all {experiment.cells:,} cells agree"
        line += f", {loose:,} loose (timing) difference(s)" if loose else ""
        if any(d.estimator for d in failures):
            line += f"; worst by estimator: {_worst(failures, 'estimator', 'column', shown)}"
        lines.append(line)
        if failures:
            lines.append(f"    worst by column: {_worst(failures, 'column', 'estimator', shown)}")
    if result.failures:
        lines.append("(worst: the largest relative drift |actual - expected| / |expected| of a drifting cell)")
    return lines + result.skipped


def detail_lines(result: ResultsDiff, limit: int | None) -> list[str]:
    """The drifting cells, worst relative drift first: at most `limit` of them, or with `limit` None all of them
    and the loose (timing) differences after; then what was left out and how to see it."""
    failures = sorted(result.failures, key=_severity, reverse=True)  # stable: ties keep the tables' order
    loose = [d for d in result.drifts if d.loose]
    if limit is None:
        return [str(d) for d in failures + loose]
    lines = [str(d) for d in failures[:limit]]
    left = len(failures) - len(lines)
    if left or loose:
        parts = [f"{left:,} more drifting cell(s)"] if left else []
        parts += [f"{len(loose):,} loose (timing) difference(s)"] if loose else []
        lines.append(f"not listed: {' and '.join(parts)}; --details lists every one, --limit N the N worst")
    return lines
