"""Finished cells, persisted under the output folder as they complete, so that an interrupted run resumes
(`--resume`) without recomputing them; docs/design.md, Sec. 16.

A cell is stored as data, never code (JSON rows: reading a results folder runs nothing), under
`<out>/.rigidbench-cells/<experiment>/<config sha256>-<identity sha256>/`, one file per key, written atomically
(temporary file, fsync, rename): a cell is there whole or not at all. Each record carries the cell's whole
identity (the config's hash, the hash of every file of the code, each estimator's package and version, the key),
which `load` checks with the kind's columns: a cell copied from another run, made by other code or a changed
plugin, or malformed, is recomputed, and a line on stderr says which and why. The store's folders are real
folders: a symbolic link among them is refused, never written or deleted through. Publishing the experiment's
result set removes its folder.
"""

import functools
import hashlib
import json
import os
import shutil
import sys
from collections.abc import Mapping
from itertools import zip_longest
from pathlib import Path
from typing import Any

import numpy as np

from .atomic import OutputFolderError, check_writable_folder, read_regular_file, write_atomically
from .experiment import Experiment
from .kinds import KINDS

STORE = ".rigidbench-cells"
FORMAT = "rigidbench-cell-2"  # 2: with the paths that answered the cell's estimates ("usage")
ROOT = Path(__file__).resolve().parents[1]
_PACKAGES = ("estimators", "experiments")
_COMPILED = {".pyc", ".pyo", ".nbi", ".nbc"}  # Python's and numba's caches, written beside the code by running it

Tables = dict[str, list[dict[str, Any]]]
Usage = dict[str, dict[str, int]]  # estimator -> path -> problems (`estimators.backend.counting`)
PATHS = ("compiled", "deferred", "reference", "own")
_DIFFERENT = {
    "format": "it is stored in another format",
    "experiment": "it is another experiment's cell",
    "config_sha256": "it was made from another config (config sha256)",
    "code_sha256": "it was made by other code (code sha256)",
    "estimators": "it was made with another estimator or version",
}


class CellFormatError(RuntimeError):
    """A computed cell holds something other than rows of str, int, float, bool or None: the kind's own bug."""


@functools.cache
def code_sha256() -> str:
    """sha256 of the code the cells run: every file of the estimators and experiments packages (sources, configs,
    published tables; not caches). A plugin's own code is identified by its package and version
    (`estimator_sources`)."""
    digest = hashlib.sha256()
    for package in _PACKAGES:
        for path in sorted((ROOT / package).rglob("*")):
            name = path.relative_to(ROOT)
            if "__pycache__" in name.parts or path.suffix in _COMPILED or not path.is_file():
                continue
            digest.update(name.as_posix().encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


def estimator_sources(names: list[str]) -> dict[str, dict[str, str]]:
    """Where each named estimator comes from: its package, version and registration."""
    from rigidbench import estimators

    found = {}
    for name in names:
        estimator = estimators.get(name)
        found[name] = {"package": estimator.package, "version": estimator.version, "origin": estimator.origin}
    return found


def _plain(value: Any, where: str) -> str | int | float | bool | None:
    """A JSON scalar of the same value (numpy's scalars converted); anything else, float32 included, is refused
    rather than stored with another value than the one the table would print."""
    if value is None or type(value) in (str, int, float, bool):
        return value
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.float64):
        return float(value)
    if isinstance(value, np.str_):
        return str(value)
    raise CellFormatError(
        f"{where} holds {value!r} of type {type(value).__name__}; a cell holds str, int, float, bool or None"
    )


def round_trip(tables: Mapping[str, list[Mapping[str, Any]]], where: str = "a cell") -> Tables:
    """The tables as a stored cell holds them once read back: every computed cell goes through this, so that a
    resumed run publishes the same bytes as an uninterrupted one."""
    plain = {
        role: [
            {column: _plain(value, f"{where} {role} column {column}") for column, value in row.items()} for row in rows
        ]
        for role, rows in tables.items()
    }
    return json.loads(json.dumps(plain))  # Python's float repr round-trips exactly, NaN and infinities included


def column_problem(declared: Mapping[str, tuple[str, ...]], tables: object) -> str | None:
    """What is wrong with a cell's tables against its kind's declared columns (role -> columns), or None."""
    if not isinstance(tables, dict):
        return f"its tables are a {type(tables).__name__}, not role -> rows"
    for role, rows in tables.items():
        if role not in declared:
            return f"it has a table {role!r}; the kind declares {sorted(declared)}"
        if not isinstance(rows, list) or not all(isinstance(row, dict) for row in rows):
            return f"its {role} table is not a list of rows"
        for row in rows:
            if set(row) != set(declared[role]):
                return f"it has {role} columns {sorted(row)}; the kind declares {sorted(declared[role])}"
            bad = [c for c, v in row.items() if not (v is None or type(v) in (str, int, float, bool))]
            if bad:
                return f"its {role} column {bad[0]} holds a {type(row[bad[0]]).__name__}"
    return None


def usage_problem(usage: object) -> str | None:
    """What is wrong with a stored cell's usage record (estimator -> path -> count), or None."""
    if not isinstance(usage, dict):
        return f"its usage is a {type(usage).__name__}, not estimator -> path -> problems"
    for name, paths in usage.items():
        if not isinstance(paths, dict) or not all(
            path in PATHS and type(count) is int and count >= 0 for path, count in paths.items()
        ):
            return f"its usage of {name!r} is not path -> problems"
    return None


def _key_text(key: object) -> str:
    # Keys are tuples of scalars; compared as JSON text, so that 5 and 5.0 differ and a NaN equals itself.
    return json.dumps(key if isinstance(key, list) else [_plain(part, "a cell key") for part in key])


class CellStore:
    """The finished cells of one experiment run with the given estimators."""

    def __init__(self, out_dir: Path, experiment: Experiment, names: list[str]) -> None:
        sources = estimator_sources(names)
        self.experiment = experiment
        self.declared = KINDS[experiment.kind].tables
        self.identity = {
            "format": FORMAT,
            "experiment": experiment.name,
            "config_sha256": experiment.digest,
            "code_sha256": code_sha256(),
            "estimators": [{"name": name, **sources[name]} for name in names],
        }
        code = hashlib.sha256(json.dumps(self.identity, sort_keys=True).encode()).hexdigest()
        self.out_dir = Path(out_dir)
        self._parts = (STORE, experiment.name, f"{experiment.digest[:16]}-{code[:16]}")
        self.experiment_folder = self.out_dir / STORE / experiment.name
        self.folder = self.out_dir.joinpath(*self._parts)

    def _path(self, key: tuple) -> Path:
        return self.folder / f"{hashlib.sha256(repr(key).encode()).hexdigest()[:24]}.json"

    def _real_folders(self, create: bool = False) -> None:
        """Each folder of the store below the output folder is a real folder (made when missing with `create`):
        a link planted in a results folder would have cells written to, or deleted from, where it points."""
        folder = self.out_dir
        for part in self._parts:
            folder = folder / part
            if create and not os.path.lexists(folder):
                folder.mkdir(parents=True, exist_ok=True)
            if folder.is_symlink() or (os.path.lexists(folder) and not folder.is_dir()):
                kind = "a symbolic link" if folder.is_symlink() else "a file"
                raise OutputFolderError(
                    f"{folder} is {kind}, where rigidbench keeps its stored cells in a folder; "
                    "remove it (rigidbench never writes or deletes through a link)"
                )
            if not folder.exists():
                return

    def check(self) -> None:
        """Make sure the cells can be stored, before any is computed (docs/design.md, Sec. 12): no link among the
        store's folders, and a file can be written into the cell folder."""
        self._real_folders()
        check_writable_folder(self.folder, what="the cell folder")

    def load(self, key: tuple) -> tuple[Tables, Usage] | None:
        """The cell's tables and usage if this file holds them for this config, code, estimators and key in the
        kind's columns; else None, with a line on stderr when a file was there but is not usable."""
        path = self._path(key)
        self._real_folders()
        try:
            data = read_regular_file(path)
        except FileNotFoundError:
            return None
        except OSError as error:
            return self._unusable(key, path, f"it cannot be read ({error.strerror or error})")
        try:
            record = json.loads(data)
        except (ValueError, RecursionError) as error:  # a pickle, say: never unpickled
            return self._unusable(key, path, f"it is not a JSON cell record ({error})")
        why = self._mismatch(key, record)
        return (record["tables"], record["usage"]) if why is None else self._unusable(key, path, why)

    def _mismatch(self, key: tuple, record: object) -> str | None:
        if not isinstance(record, dict):
            return f"it holds a JSON {type(record).__name__}, not a cell record"
        missing = [field for field in (*self.identity, "key", "tables", "usage") if field not in record]
        if missing:
            return f"it lacks {', '.join(missing)}"
        for field, expected in self.identity.items():
            recorded = record[field]
            if recorded != expected:
                if field == "estimators" and isinstance(recorded, list):
                    recorded, expected = next((r, e) for r, e in zip_longest(recorded, expected) if r != e)
                return f"{_DIFFERENT[field]}: {_short(recorded)}, this run's {_short(expected)}"
        if not isinstance(record["key"], list) or _key_text(record["key"]) != _key_text(key):
            return f"it holds the cell {_short(record['key'])}"
        return column_problem(self.declared, record["tables"]) or usage_problem(record["usage"])

    def _unusable(self, key: tuple, path: Path, why: str) -> None:
        print(f"{self.experiment.name}: stored cell {key} ({path}) is recomputed: {why}", file=sys.stderr)
        return None

    def save(self, key: tuple, tables: Tables, usage: Usage) -> None:
        """Store a computed cell (already in its stored form, `round_trip`) and its usage atomically."""
        self._real_folders(create=True)
        target = self._path(key)
        if target.is_dir() and not target.is_symlink():
            shutil.rmtree(target)  # planted where this cell goes, inside the store's own folder
        text = json.dumps({**self.identity, "key": json.loads(_key_text(key)), "tables": tables, "usage": usage})
        write_atomically(target, text)  # over a planted link: the link is replaced, not written through

    def clear(self) -> None:
        """Forget every stored cell of the experiment (its result set now holds them). Only real folders are
        removed; rmtree removes links inside them, never what they point to."""
        store = self.out_dir / STORE
        if store.is_symlink() or self.experiment_folder.is_symlink():
            return
        shutil.rmtree(self.experiment_folder, ignore_errors=True)
        if store.is_dir() and not any(store.iterdir()):
            store.rmdir()


def _short(value: object) -> str:
    text = json.dumps(value, default=repr)
    return text if len(text) <= 80 else text[:77] + "..."
