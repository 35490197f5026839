"""Result files: provenance, and the diff that CI runs against the committed results."""

import hashlib
import json
import math
import os
import platform
import re
import subprocess
import sys
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .cellstore import Usage, code_sha256, estimator_sources
from .config import build_experiment
from .experiment import Experiment, Output
from .paths import PAPER_DIR, RESULTS_DIR

PACKAGES = ("rigidbench", "numpy", "scipy", "numba", "pandas", "matplotlib", "open3d-cpu", "kiss-icp")
ROOT = Path(__file__).resolve().parents[1]
LOCK_FILE = ROOT / "requirements.lock"
# The commit is asked of the checkout holding this file, wherever the command is run from.
CODE_FILE = Path(__file__).resolve()
# What a run writes into the checkout: changes there are its product, not a change to the code.
COMMITTED_OUTPUTS = (RESULTS_DIR, PAPER_DIR)
DIRTY_PATHS_KEPT = 20
RUNTIME_BLAS_FIELDS = ("internal_api", "version", "architecture", "threading_layer", "num_threads")


def _installed(package: str) -> str:
    try:
        return metadata.version(package)
    except metadata.PackageNotFoundError:
        return "not installed"


def locked_versions(lock: Path = LOCK_FILE) -> dict[str, str]:
    """name -> version pinned in a pip requirements lock file (`name==version \\` lines)."""
    pins = re.findall(r"^([A-Za-z0-9][A-Za-z0-9._-]*)==([^\s;\\]+)", lock.read_text(), flags=re.MULTILINE)
    return {_normalise(name): version for name, version in pins}


def _normalise(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def environment() -> dict[str, Any]:
    """The lock file's hash, and every locked package whose installed version differs from its pin."""
    if not LOCK_FILE.is_file():
        return {"lock_sha256": "no lock file", "differs_from_lock": {}}
    differs = {}
    for name, version in locked_versions().items():
        installed = _installed(name)
        if installed != version:
            differs[name] = {"locked": version, "installed": installed}
    return {"lock_sha256": hashlib.sha256(LOCK_FILE.read_bytes()).hexdigest(), "differs_from_lock": differs}


class GitUnavailableError(Exception):
    """Why no commit can be recorded: git is missing, or the code is not in (or not tracked by) a checkout."""


def _git(*args: str, cwd: Path | None = None) -> str:
    cwd = CODE_FILE.parent if cwd is None else cwd
    try:
        return subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True, check=True).stdout
    except FileNotFoundError:
        raise GitUnavailableError("git is not installed") from None
    except OSError as error:
        raise GitUnavailableError(f"git cannot be run: {error}") from None
    except subprocess.CalledProcessError as error:
        said = error.stderr.strip().splitlines() or [f"exit status {error.returncode}"]
        raise GitUnavailableError(f"`git {' '.join(args)}` in {cwd} failed: {said[0]}") from None


def git_state(out_dir: Path | None = None) -> dict[str, Any]:
    """The commit of the checkout that holds this code and the tracked files changed since (the first
    DIRTY_PATHS_KEPT of them), or null fields and the reason when there is no such checkout.

    The committed results, the report and `out_dir` are left out: the run itself writes them.
    """
    try:
        top = Path(_git("rev-parse", "--show-toplevel").strip()).resolve()
        # A copy of the code (an installed package) inside some other checkout would name that checkout's commit.
        if not _git("ls-files", "--", CODE_FILE.name).strip():
            raise GitUnavailableError(f"{CODE_FILE} is not tracked by the checkout {top}: the code is a copy")
        commit = _git("rev-parse", "--verify", "HEAD").strip()
        changed = _changed_paths(top, [*COMMITTED_OUTPUTS, *([out_dir] if out_dir is not None else [])])
    except GitUnavailableError as error:
        return {
            "git_commit": None,
            "git_dirty": None,
            "git_dirty_files": None,
            "git_dirty_paths": [],
            "git_dirty_read": [],
            "git_unavailable": str(error),
        }
    read = _read_by_this_process(top)
    return {
        "git_commit": commit,
        "git_dirty": bool(changed),
        "git_dirty_files": len(changed),
        "git_dirty_paths": changed[:DIRTY_PATHS_KEPT],
        # The changed files this run read: a module it imported, or a data file of the two packages.
        "git_dirty_read": [path for path in changed if path in read][:DIRTY_PATHS_KEPT],
        "git_unavailable": None,
    }


def _read_by_this_process(top: Path) -> set[str]:
    """The files of the checkout `top` this process has read: the modules it imported, and every file of the
    estimators and experiments packages that is not Python (configs, published tables, the kernels' record)."""
    read = {Path(f).resolve() for module in list(sys.modules.values())
            if isinstance(f := getattr(module, "__file__", None), str)}  # fmt: skip
    for package in ("estimators", "experiments"):
        for path in (ROOT / package).rglob("*"):
            if path.is_file() and path.suffix not in (".py", ".pyc") and "__pycache__" not in path.parts:
                read.add(path.resolve())
    return {path.relative_to(top).as_posix() for path in read if path.is_relative_to(top)}


def _changed_paths(top: Path, outputs: list[Path]) -> list[str]:
    """Tracked files of the checkout `top` that differ from its commit, staged or not, outside `outputs`.

    Untracked files cannot change a result without a tracked change beside them (built-ins and kinds are imported
    by name, plugins are installed packages recorded under "estimators", the config is stored whole), so they are
    not counted.
    """
    inside = [p for p in map(Path.resolve, outputs) if p != top and p.is_relative_to(top)]
    excluded = [f":(exclude,literal){p.relative_to(top).as_posix()}" for p in inside]
    # --no-optional-locks: a provenance record must not take the index lock from a git command run beside it.
    status = _git(
        "--no-optional-locks", "status", "--porcelain=v1", "-z", "--untracked-files=no", "--", ".", *excluded, cwd=top
    )
    entries, paths = iter(status.split("\0")), []
    for entry in entries:
        if entry:
            paths.append(entry[3:])
            if "R" in entry[:2] or "C" in entry[:2]:
                next(entries)  # a rename's or copy's source path follows
    return sorted(paths)


def cpu_model() -> str:
    """The CPU's model name where Linux reports it, else the processor or architecture Python knows: rounding-level
    results differ between CPUs of one architecture (Sec. 12)."""
    return _cpuinfo_model(Path("/proc/cpuinfo")) or platform.processor() or platform.machine() or "unknown"


def _cpuinfo_model(cpuinfo: Path) -> str | None:
    try:
        names = re.findall(r"^model name\s*:\s*(\S.*?)\s*$", cpuinfo.read_text(), flags=re.MULTILINE)
    except OSError:
        return None
    return names[0] if names else None


def linear_algebra() -> dict[str, Any]:
    """The BLAS and LAPACK numpy was built against, numpy's SIMD extensions, and the BLAS loaded at run time with
    its kernels and threads (where threadpoolctl, optional, can tell): what rounding-level results depend on."""
    config = np.show_config(mode="dicts")
    build, simd = config.get("Build Dependencies", {}), config.get("SIMD Extensions", {})
    return {
        "blas": _build_library(build.get("blas", {})),
        "lapack": _build_library(build.get("lapack", {})),
        "numpy_simd": {"baseline": list(simd.get("baseline", [])), "found": list(simd.get("found", []))},
        **_runtime_blas(),
    }


def _build_library(entry: Mapping[str, Any]) -> dict[str, str | None]:
    # Build paths are the build machine's; OpenBLAS's build configuration names the build machine's core, not the
    # kernels chosen at run time, so it is kept apart from the runtime record.
    return {
        "name": str(entry.get("name", "unknown")),
        "version": str(entry.get("version", "unknown")),
        "build_config": entry.get("openblas configuration"),
    }


def _runtime_blas() -> dict[str, Any]:
    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        return {"runtime": [], "runtime_unavailable": "threadpoolctl is not installed"}
    loaded = [lib for lib in threadpool_info() if lib.get("user_api") == "blas"]
    # numpy's own copy; failing that (numpy linked to a system BLAS), every BLAS loaded, another package's included.
    chosen = [lib for lib in loaded if _in_numpy(Path(lib.get("filepath", "")))] or loaded
    runtime = sorted(({k: lib.get(k) for k in RUNTIME_BLAS_FIELDS} for lib in chosen), key=str)
    return {"runtime": runtime, "runtime_unavailable": None if runtime else "threadpoolctl found no BLAS loaded"}


def _in_numpy(library: Path) -> bool:
    """Whether a shared library ships with numpy (inside its package, or its wheel's numpy.libs beside it)."""
    package = Path(np.__file__).resolve().parent
    return any(library.resolve().is_relative_to(folder) for folder in (package, package.with_name("numpy.libs")))


def provenance(
    experiment: Experiment, files: Mapping[str, str], out_dir: Path | None = None, usage: Usage | None = None
) -> dict[str, Any]:
    """What produced a result set: the effective config and its hash, the sha256 of each file of the set, the
    code's commit and its uncommitted changes (`git_state`; `out_dir` is where the set is written), which code
    answered each estimator's problems (`code_paths`, from `usage`), the packages (and how they differ from the
    lock file), the machine and its linear algebra.

    Nothing here changes from one run to the next on the same checkout and machine. `check_provenance` reads only
    the config's and the files' hashes, so a set made on another commit or machine is compared, not refused.
    """
    return {
        "experiment": experiment.name,
        "config_sha256": experiment.digest,
        "code_sha256": code_sha256(),
        "files": {name: hashlib.sha256(text.encode()).hexdigest() for name, text in sorted(files.items())},
        **git_state(out_dir),
        "packages": {package: _installed(package) for package in PACKAGES},
        "estimators": _estimator_sources(experiment),
        "backend": _backend(),
        "code_paths": code_paths(experiment, usage or {}),
        "environment": environment(),
        "machine": {
            "python": platform.python_version(),
            "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(),
            "cpu_model": cpu_model(),
            "cpu_count": os.cpu_count(),  # logical cores
        },
        "linear_algebra": linear_algebra(),
        "config": experiment.as_dict(),
    }


def _estimator_sources(experiment: Experiment) -> dict[str, dict[str, str]]:
    """Where each estimator of the experiment comes from: its package and version, and its registration."""
    from rigidbench import estimators
    from rigidbench.estimators.registry import historical_names

    names = estimators.names() if experiment.estimators == "all" else experiment.estimators
    known = set(estimators.names()) | set(historical_names())
    return estimator_sources([name for name in names if name in known])


def _backend() -> str:
    """The path the built-in estimators ran on (after any fallback to numpy where numba is missing)."""
    from rigidbench.estimators import backend

    backend.kernels()
    return backend.current()


def code_paths(experiment: Experiment, usage: Usage) -> dict[str, dict[str, Any]]:
    """Per estimator: the problems each path answered ("compiled" kernel, "deferred" to the numpy path by it,
    "reference": the numpy path with the kernel unused, "own": a plugin's code) and the sha256 of the code it is
    computed from (`estimator_code_sha256`), so that a diff can say when two sets were not made by the same code."""
    names = sorted(set(_estimator_sources(experiment)) | set(usage))
    return {name: {"problems": dict(sorted(usage.get(name, {}).items())), "code_sha256": estimator_code_sha256(name)}
            for name in names}  # fmt: skip


def estimator_code_sha256(name: str) -> str:
    """A built-in with a kernel: the hash of its module, its kernel and the modules both compute with
    (`estimators.agreement.fingerprint`); any other estimator: the hash of the file its solver is defined in."""
    import inspect

    from rigidbench import estimators
    from rigidbench.estimators import agreement

    if name in agreement.METHOD_SOURCES:
        return agreement.fingerprint(name)
    solver = estimators.get(name).solver
    try:
        return hashlib.sha256(Path(inspect.getsourcefile(inspect.unwrap(solver)) or "").read_bytes()).hexdigest()
    except (TypeError, OSError):  # a builtin or a callable without a source file
        return "unknown"


def provenance_name(experiment: Experiment) -> str:
    return f"{experiment.name}.provenance.json"


def result_set(
    experiment: Experiment, files: Mapping[str, str], out_dir: Path | None = None, usage: Usage | None = None
) -> dict[str, str]:
    """An experiment's files (name -> text) with its provenance added: the unit `atomic.publish` writes (into
    `out_dir`, which the record's count of changed files leaves out)."""
    record = json.dumps(provenance(experiment, files, out_dir, usage), indent=2, sort_keys=True) + "\n"
    return {**files, provenance_name(experiment): record}


def csv_text(table: pd.DataFrame) -> str:
    return table.to_csv(index=False, lineterminator="\n")


# --- diff -------------------------------------------------------------------------------------------------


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
    return record.get("code_sha256") == code_sha256() and record.get("estimators") == _estimator_sources(experiment)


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
    expected_rows = {_identity(r, keys): (i, r) for i, r in expected.iterrows()}
    actual_rows = {_identity(r, keys): r for _, r in actual.iterrows()}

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
                dirty.append(f"{folder}/{provenance_name(experiment)} was made from uncommitted changes to "
                             f"{', '.join(map(str, changed))}")  # fmt: skip
        expected, actual = (r.get("code_paths") if isinstance(r.get("code_paths"), dict) else {} for r in records)
        for name in sorted(set(expected) & set(actual)):
            if expected[name].get("code_sha256") != actual[name].get("code_sha256"):
                code.setdefault(name, []).append(experiment.name)
            ran = tuple(_paths_taken(record.get("problems")) for record in (expected[name], actual[name]))
            if ran[0] != ran[1]:
                paths.setdefault((name, *ran), []).append(experiment.name)
    warnings = [f"{name}'s code differs between {expected_dir} and {actual_dir} (in {', '.join(names)})"
                for name, names in code.items()]  # fmt: skip
    warnings += [f"{name} ran on {first} in {expected_dir} but on {second} in {actual_dir} (in {', '.join(names)})"
                 for (name, first, second), names in paths.items()]  # fmt: skip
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
