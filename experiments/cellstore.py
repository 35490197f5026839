"""Finished cells, persisted under the output folder as they complete, so that an interrupted run resumes
(`--resume`) without recomputing them; docs/design.md, Sec. 16.

A cell is stored under `<out>/.rigidbench-cells/<experiment>/<config sha256>-<code sha256>/`, one pickle per key,
written atomically (temporary file, fsync, rename): a cell is there whole or not at all. A changed config or
changed code is another folder, so stale cells are never read; publishing the experiment's result set removes
its folder.
"""

import functools
import hashlib
import os
import pickle
import shutil
import tempfile
from pathlib import Path

from .config import Experiment

STORE = ".rigidbench-cells"
_PACKAGES = ("estimators", "experiments")


@functools.cache
def code_sha256() -> str:
    """sha256 of the source the cells run: every .py file of the estimators and experiments packages (a plugin's
    own code is identified by the package and version the registry records, in `run`'s names)."""
    root = Path(__file__).resolve().parents[1]
    digest = hashlib.sha256()
    for package in _PACKAGES:
        for path in sorted((root / package).rglob("*.py")):
            digest.update(str(path.relative_to(root)).encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def _plugin_versions(names: list[str]) -> str:
    import estimators

    return ";".join(f"{name}={estimators.get(name).package}" for name in sorted(names))


class CellStore:
    """The finished cells of one experiment run with the given estimators."""

    def __init__(self, out_dir: Path, experiment: Experiment, names: list[str]) -> None:
        code = hashlib.sha256((code_sha256() + _plugin_versions(names)).encode()).hexdigest()
        self.experiment_folder = Path(out_dir) / STORE / experiment.name
        self.folder = self.experiment_folder / f"{experiment.digest[:16]}-{code[:16]}"
        self.names = list(names)

    def _path(self, key: tuple) -> Path:
        return self.folder / f"{hashlib.sha256(repr(key).encode()).hexdigest()[:24]}.pkl"

    def load(self, key: tuple) -> dict[str, list[dict]] | None:
        """The cell's tables if it finished under this config, code and estimator list, else None."""
        try:
            record = pickle.loads(self._path(key).read_bytes())
        except (OSError, pickle.UnpicklingError, EOFError):
            return None
        if record.get("key") != key or record.get("names") != self.names:
            return None
        return record["tables"]

    def save(self, key: tuple, tables: dict[str, list[dict]]) -> None:
        self.folder.mkdir(parents=True, exist_ok=True)
        data = pickle.dumps({"key": key, "names": self.names, "tables": tables}, protocol=pickle.HIGHEST_PROTOCOL)
        handle, temporary = tempfile.mkstemp(dir=self.folder, prefix=".cell.", suffix=".tmp")
        try:
            with os.fdopen(handle, "wb") as stream:
                stream.write(data)
                stream.flush()
                os.fsync(stream.fileno())
            os.replace(temporary, self._path(key))
        except BaseException:
            Path(temporary).unlink(missing_ok=True)
            raise

    def clear(self) -> None:
        """Forget every stored cell of the experiment (its result set now holds them)."""
        shutil.rmtree(self.experiment_folder, ignore_errors=True)
        store = self.experiment_folder.parent
        if store.is_dir() and not any(store.iterdir()):
            store.rmdir()
