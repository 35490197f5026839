"""Writing results so that nothing already written is lost: single files atomically, an experiment's set as one unit.

A result set (an experiment's tables, figure and provenance) is staged in a hidden folder inside the results
folder, completed with a manifest, and only then moved into place, with SIGINT and SIGTERM held back while the
files move. An interrupt before the manifest leaves the old set untouched and the staging folder is removed; a
hard kill (SIGKILL, power loss) while the files move leaves a staging folder with its manifest, which the next
publish into that folder completes (`recover`). Either way a reader finds the old set or the new one, and the
provenance's file hashes (`results.provenance`) let `diff` tell a mixed set from a whole one.
"""

import json
import os
import shutil
import signal
import tempfile
import uuid
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path

STAGING_PREFIX = ".rigidbench-staging-"
MANIFEST = "MANIFEST.json"
_HELD = (signal.SIGINT, signal.SIGTERM)


class OutputFolderError(ValueError):
    """The results folder cannot hold results: it is a file, or it cannot be created or written."""


def _fsync_write(path: Path, text: str) -> None:
    with open(path, "w", encoding="utf-8", newline="") as stream:
        stream.write(text)
        stream.flush()
        os.fsync(stream.fileno())
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(path, 0o666 & ~umask)  # mkstemp makes files private; results are for everyone


def write_atomically(path: Path, text: str) -> None:
    """Write to a temporary file beside `path`, then rename: a reader never sees a half-written file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(handle)
    try:
        _fsync_write(Path(temporary), text)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


@contextmanager
def signals_deferred() -> Iterator[None]:
    """Hold SIGINT and SIGTERM until the block ends, then deliver them; a no-op outside the main thread."""
    received: list[int] = []
    try:
        previous = {s: signal.signal(s, lambda number, _: received.append(number)) for s in _HELD}
    except ValueError:  # not the main thread: signals are not delivered here anyway
        yield
        return
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)
        if received:
            signal.raise_signal(received[0])


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _owner(staging: Path) -> int | None:
    try:
        return int(staging.name.removeprefix(STAGING_PREFIX).split("-")[0])
    except ValueError:
        return None


def recover(folder: Path) -> list[str]:
    """Finish or discard what interrupted publishes left in `folder`; returns what was done, one line each.

    A staging folder with a manifest was interrupted while its files moved: the rest are moved now, completing
    the new set. One without a manifest never started to move: it is removed and the old set stands. Folders of
    publishes still running (their process is alive) are left alone.
    """
    done = []
    for staging in sorted(folder.glob(STAGING_PREFIX + "*")):
        owner = _owner(staging)
        if not staging.is_dir() or (owner is not None and owner != os.getpid() and _alive(owner)):
            continue
        manifest = staging / MANIFEST
        if manifest.is_file():
            names = json.loads(manifest.read_text())["files"]
            for name in names:
                if (staging / name).exists():
                    os.replace(staging / name, folder / name)
            done.append(f"completed an interrupted publish of {', '.join(names)} in {folder}")
        else:
            done.append(f"discarded an unfinished staging folder {staging.name} in {folder}")
        shutil.rmtree(staging)
    return done


def publish(folder: Path, files: Mapping[str, str]) -> list[Path]:
    """Write `files` (plain name -> text) into `folder` as one unit; returns their paths.

    Earlier interrupted publishes into `folder` are completed or discarded first (`recover`).
    """
    folder.mkdir(parents=True, exist_ok=True)
    recover(folder)
    staging = folder / f"{STAGING_PREFIX}{os.getpid()}-{uuid.uuid4().hex[:12]}"
    staging.mkdir()
    try:
        for name, text in files.items():
            _fsync_write(staging / name, text)
        write_atomically(staging / MANIFEST, json.dumps({"files": list(files)}) + "\n")
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    with signals_deferred():
        for name in files:
            os.replace(staging / name, folder / name)
        shutil.rmtree(staging)
    return [folder / name for name in files]


def check_writable_folder(folder: Path) -> None:
    """Make sure results can be written to `folder` (created on publish if missing), before any computation."""
    existing = folder
    while not existing.exists():
        if existing.parent == existing:
            break
        existing = existing.parent
    if existing.exists() and not existing.is_dir():
        where = "is a file" if existing == folder else f"lies under {existing}, which is a file"
        raise OutputFolderError(f"--out {folder} {where}, not a folder; give a folder for the results")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise OutputFolderError(f"--out {folder} cannot be written: {existing} is not writable")
