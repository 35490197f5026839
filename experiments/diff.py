"""Reading result folders back and comparing them: the diff CI runs against the committed results, cell by cell
within each output's tolerances, after checking each set against its provenance (`provenance.py` writes it)."""

import hashlib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from .cellstore import code_sha256
from .config import Experiment, Output, build_experiment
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


@dataclass(frozen=True)
class Drift:
    file: str
    row: str  # identifier values, and the line in the expected file
    column: str
    expected: Any
    actual: Any
    tolerance: str
    loose: bool = False

    def __str__(self) -> str:
        kind = "loose (not a failure)" if self.loose else "DRIFT"
        return (
            f"{kind} {self.file} {self.row} column {self.column}: expected {self.expected}, "
            f"actual {self.actual}, tolerance {self.tolerance}"
        )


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
    expected, actual = _read_csv(expected_path), _read_csv(actual_path)
    if estimators is not None and "estimator" in expected.columns:
        expected = expected[expected.estimator.isin(estimators)]
        actual = actual[actual.estimator.isin(estimators)]
        keys = [k for k in output.identifiers if k in expected.columns]
        expected = expected.merge(actual[keys], on=keys).reset_index(drop=True)
    file = output.file
    drifts = []
    if list(expected.columns) != list(actual.columns):
        return [Drift(file, "header", "(columns)", list(expected.columns), list(actual.columns), "exact")]
    keys = output.identifiers
    missing_keys = [k for k in keys if k not in expected.columns]
    if missing_keys:
        return [Drift(file, "header", ", ".join(missing_keys), "identifier columns", "absent", "exact")]
    for side, table in (("expected", expected), ("actual", actual)):
        if table.duplicated(keys).any():
            raise UncomparableError(f"{file} ({side}): identifier columns {keys} do not identify rows uniquely")
    expected_rows = rows_by_identity(expected, keys)
    actual_rows = {key: row for key, (_, row) in rows_by_identity(actual, keys).items()}

    def label(key: tuple, line: int | None) -> str:
        where = ", ".join(f"{k}={v}" for k, v in zip(keys, key, strict=True))
        return f"row ({where})" + (f" (line {line + 2})" if line is not None else "")

    for key in actual_rows.keys() - expected_rows.keys():
        drifts.append(Drift(file, label(key, None), "(row)", "absent", "present", "exact"))
    for key, (line, row) in expected_rows.items():
        if key not in actual_rows:
            drifts.append(Drift(file, label(key, line), "(row)", "present", "absent", "exact"))
            continue
        other = actual_rows[key]
        for column in expected.columns:
            if column in keys:
                continue
            e, a = row[column], other[column]
            tolerance = output.tolerance_of(column, row[output.regime_column] if output.regime_column else None)
            numeric = pd.api.types.is_number(e) and pd.api.types.is_number(a)
            if numeric and tolerance.accepts(float(e), float(a)):
                continue
            if not numeric and _same(e, a):
                continue
            text = tolerance.describe() if numeric else "exact"
            drifts.append(Drift(file, label(key, line), column, e, a, text, loose=numeric and tolerance.loose))
    return drifts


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
    for folder in (expected_dir, actual_dir):
        if not folder.is_dir():
            raise UncomparableError(f"{folder} is not a results folder (it does not exist or is not a folder)")
    drifts = []
    for experiment in experiments:
        for folder in (expected_dir, actual_dir):
            check_provenance(folder, experiment)
        for output in experiment.outputs.values():
            drifts += diff_table(expected_dir / output.file, actual_dir / output.file, output)
    return drifts
