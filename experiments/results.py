"""Result files: atomic writes, provenance, and the diff that CI runs against the committed results."""

import json
import math
import os
import platform
import subprocess
import tempfile
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import pandas as pd

from .config import Experiment, Output

PACKAGES = ("rigidbench", "numpy", "scipy", "pandas", "matplotlib", "open3d-cpu", "kiss-icp")


def write_atomically(path: Path, text: str) -> None:
    """Write to a temporary file beside `path`, then rename: a reader never sees a half-written file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(handle, "w") as stream:
            stream.write(text)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(temporary, 0o666 & ~umask)  # mkstemp makes the file private; results are for everyone
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def write_table(table: pd.DataFrame, path: Path) -> None:
    write_atomically(path, table.to_csv(index=False, lineterminator="\n"))


def provenance(experiment: Experiment) -> dict[str, Any]:
    """What produced a result: the effective config and its hash, the code's commit, packages and machine.

    Nothing here changes from one run to the next on the same checkout and machine.
    """
    root = Path(__file__).resolve().parents[1]

    def git(*args: str) -> str:
        try:
            return subprocess.run(["git", *args], cwd=root, capture_output=True, text=True, check=True).stdout.strip()
        except (OSError, subprocess.CalledProcessError):
            return "unknown"

    versions = {}
    for package in PACKAGES:
        try:
            versions[package] = metadata.version(package)
        except metadata.PackageNotFoundError:
            versions[package] = "not installed"
    return {
        "experiment": experiment.name,
        "config_sha256": experiment.digest,
        "git_commit": git("rev-parse", "HEAD"),
        # Uncommitted changes to the code; regenerated results and the report do not count.
        "git_dirty": git("status", "--porcelain", "--untracked-files=no", "--", ".", ":!results", ":!paper")
        not in ("", "unknown"),
        "packages": versions,
        "machine": {
            "python": platform.python_version(),
            "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "cpu_count": os.cpu_count(),
        },
        "config": experiment.as_dict(),
    }


def provenance_path(results_dir: Path, experiment: Experiment) -> Path:
    return results_dir / f"{experiment.name}.provenance.json"


def write_provenance(results_dir: Path, experiment: Experiment) -> Path:
    path = provenance_path(results_dir, experiment)
    write_atomically(path, json.dumps(provenance(experiment), indent=2, sort_keys=True) + "\n")
    return path


# --- diff -------------------------------------------------------------------------------------------------


class MissingResultError(FileNotFoundError):
    """A result file expected by a config is absent from one side of a diff."""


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


def _within(expected: float, actual: float, absolute: float, relative: float) -> bool:
    if math.isnan(expected) or math.isnan(actual):
        return math.isnan(expected) and math.isnan(actual)
    return abs(actual - expected) <= absolute + relative * abs(expected)


def diff_table(expected_path: Path, actual_path: Path, output: Output) -> list[Drift]:
    """Identifier columns exactly, numeric columns within the output's tolerances, every drifting cell."""
    for path in (expected_path, actual_path):
        if not path.is_file():
            raise MissingResultError(
                f"{path} is missing: regenerate it with `rigidbench run` or `rigidbench reproduce`"
            )
    expected, actual = pd.read_csv(expected_path), pd.read_csv(actual_path)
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
            raise ValueError(f"{file} ({side}): identifier columns {keys} do not identify rows uniquely")
    expected_rows = {tuple(r[k] for k in keys): (i, r) for i, r in expected.iterrows()}
    actual_rows = {tuple(r[k] for k in keys): r for _, r in actual.iterrows()}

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
            tolerance = output.tolerance_of(column)
            numeric = pd.api.types.is_number(e) and pd.api.types.is_number(a)
            if numeric and _within(float(e), float(a), tolerance.absolute, tolerance.relative):
                continue
            if not numeric and _same(e, a):
                continue
            text = f"abs {tolerance.absolute:g} + rel {tolerance.relative:g}" if numeric else "exact"
            drifts.append(Drift(file, label(key, line), column, e, a, text, loose=numeric and tolerance.loose))
    return drifts


def diff_results(expected_dir: Path, actual_dir: Path, experiments: list[Experiment]) -> list[Drift]:
    """Every drifting cell of every output table the experiments declare."""
    drifts = []
    for experiment in experiments:
        for output in experiment.outputs.values():
            drifts += diff_table(expected_dir / output.file, actual_dir / output.file, output)
    return drifts
