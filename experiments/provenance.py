"""What produced a result set: the environment, the git state, the code paths each estimator took, and the
provenance record written with every set (`result_set`). Reading sets back and comparing them is `diff.py`."""

import hashlib
import json
import os
import platform
import re
import subprocess
import sys
from collections.abc import Mapping
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from .cellstore import Usage, code_sha256, estimator_sources
from .distribution import recorded_packages
from .experiment import Experiment
from .paths import PAPER_DIR, RESULTS_DIR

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
    read = {
        Path(f).resolve()
        for module in list(sys.modules.values())
        if isinstance(f := getattr(module, "__file__", None), str)
    }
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
        "packages": {package: _installed(package) for package in recorded_packages()},
        "estimators": experiment_estimators(experiment),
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


def experiment_estimators(experiment: Experiment) -> dict[str, dict[str, str]]:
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
    names = sorted(set(experiment_estimators(experiment)) | set(usage))
    return {
        name: {"problems": dict(sorted(usage.get(name, {}).items())), "code_sha256": estimator_code_sha256(name)}
        for name in names
    }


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
