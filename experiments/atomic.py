"""Writing results so that nothing already written is lost: single files atomically, an experiment's set as one unit.

A result set (an experiment's tables, figure and provenance) is staged in a hidden folder inside the results
folder, completed with a manifest, and only then moved into place, with SIGINT and SIGTERM held back while the
files move. An interrupt before the manifest leaves the old set untouched and the staging folder is removed; a
hard kill (SIGKILL, power loss) while the files move leaves a staging folder with its manifest, which the next
publish into that folder completes (`recover`). Either way a reader finds the old set or the new one, and the
provenance's file hashes (`provenance.provenance`) let `diff` tell a mixed set from a whole one.

A results folder is handed around (CI artifacts, a colleague's run), so nothing in it is trusted to name a path:
a staging manifest may name only plain files of its own staging folder, and symbolic links in the folder are
replaced or ignored, never written or deleted through (docs/design.md, Sec. 12).
"""

import errno
import json
import os
import shutil
import signal
import stat
import sys
import tempfile
import uuid
from collections.abc import Iterable, Iterator, Mapping
from contextlib import contextmanager, suppress
from pathlib import Path

STAGING_PREFIX = ".rigidbench-staging-"
MANIFEST = "MANIFEST.json"
_HELD = (signal.SIGINT, signal.SIGTERM)


class OutputFolderError(ValueError):
    """An output folder cannot hold results: it is a file or a symbolic link where a folder must be, or it cannot be
    created or written."""


def is_plain_name(name: object) -> bool:
    """Whether `name` names a file directly inside a folder: no separator, not `.` or `..`, no NUL."""
    separators = {"/", os.sep, os.altsep or "/"}
    return (
        isinstance(name, str)
        and name not in ("", ".", "..")
        and "\0" not in name
        and not any(s in name for s in separators)
    )


def read_regular_file(path: Path) -> bytes:
    """The bytes of `path` when it is a regular file. A symbolic link is not followed and a FIFO or device is not
    read (either is an OSError), so a file planted in a results folder cannot make a reader read elsewhere or block."""
    try:
        handle = os.open(path, os.O_RDONLY | os.O_NOFOLLOW | os.O_NONBLOCK)
    except OSError as error:
        if error.errno == errno.ELOOP:
            raise OSError(errno.ELOOP, "a symbolic link, not followed", str(path)) from None
        raise
    with os.fdopen(handle, "rb") as stream:
        if not stat.S_ISREG(os.fstat(stream.fileno()).st_mode):
            raise OSError(errno.EINVAL, "not a regular file", str(path))
        return stream.read()


def _warn(message: str) -> None:
    print(f"rigidbench: {message}", file=sys.stderr)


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


def _manifest_names(staging: Path) -> list[str] | None:
    """The plain file names a staging folder's manifest lists, or None when it has no readable manifest."""
    try:
        record = json.loads(read_regular_file(staging / MANIFEST))
    except FileNotFoundError:
        return None
    except (OSError, ValueError, RecursionError) as error:
        _warn(f"ignored the manifest of {staging}: {getattr(error, 'strerror', None) or error}")
        return None
    names = record.get("files") if isinstance(record, dict) else None
    if not isinstance(names, list):
        _warn(f"ignored the manifest of {staging}: it lists no files")
        return None
    plain = [name for name in names if is_plain_name(name) and name != MANIFEST]
    for name in names:
        if name not in plain:
            _warn(f"ignored {name!r} in the manifest of {staging}: not a plain file name of that folder")
    return plain


def _completed(staging: Path, folder: Path, names: list[str]) -> list[str]:
    """Move each listed file that is a regular file of `staging` over its namesake in `folder` (a link there is
    replaced, not written through); returns the names moved."""
    moved = []
    for name in names:
        source, target = staging / name, folder / name
        if not os.path.lexists(source):
            continue  # moved before the interruption
        if source.is_symlink() or not source.is_file():
            _warn(f"ignored {source}: not a regular file")
        elif target.is_dir() and not target.is_symlink():
            _warn(f"ignored {source}: {target} is a folder")
        else:
            os.replace(source, target)
            moved.append(name)
    return moved


def recover(folder: Path) -> list[str]:
    """Finish or discard what interrupted publishes left in `folder`; returns what was done, one line each.

    A staging folder with a manifest was interrupted while its files moved: the rest are moved now, completing
    the new set. One without a manifest never started to move: it is removed and the old set stands. Folders of
    publishes still running (their process is alive) are left alone, and so is anything that is not a real folder
    (a symbolic link is never followed), with a warning.
    """
    done = []
    for staging in sorted(folder.glob(STAGING_PREFIX + "*")):
        if staging.is_symlink() or not staging.is_dir():
            _warn(f"ignored {staging}: not a staging folder (a symbolic link or a file)")
            continue
        owner = _owner(staging)
        if owner is not None and owner != os.getpid() and _alive(owner):
            continue
        names = _manifest_names(staging)
        if names is None:
            done.append(f"discarded an unfinished staging folder {staging.name} in {folder}")
        else:
            moved = _completed(staging, folder, names)
            done.append(f"completed an interrupted publish of {', '.join(moved) or 'no file'} in {folder}")
        shutil.rmtree(staging)  # a real folder: rmtree removes links inside it, never what they point to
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


def check_writable_folder(folder: Path, files: Iterable[str] = (), what: str = "--out") -> None:
    """Make sure results can be written into `folder`, before anything is computed: by writing and removing a file
    there, with the folder and its missing parents created for the probe and removed again (a refused run leaves
    nothing behind). `files`, the names to be written, must not be folders there. `what` names the folder in the
    error (an option, say)."""
    missing, existing = [], folder
    while not existing.exists() and existing.parent != existing:
        missing.append(existing)
        existing = existing.parent
    if existing.exists() and not existing.is_dir():
        where = "is a file" if existing == folder else f"lies under {existing}, which is a file"
        raise OutputFolderError(f"{what} {folder} {where}, not a folder; give a folder for the results")
    for name in files:
        if (folder / name).is_dir() and not (folder / name).is_symlink():
            raise OutputFolderError(f"{what} {folder} holds a folder {name} where a result file is written")
    created: list[Path] = []
    try:
        for parent in reversed(missing):
            parent.mkdir()
            created.append(parent)
        handle, probe = tempfile.mkstemp(dir=folder, prefix=".rigidbench-probe-", suffix=".tmp")
        os.close(handle)
        os.unlink(probe)
    except OSError as error:
        reason = error.strerror or str(error)
        raise OutputFolderError(
            f"{what} {folder} cannot be written ({reason}); give a folder you can write to"
        ) from None
    finally:
        for made in reversed(created):
            with suppress(OSError):
                made.rmdir()
