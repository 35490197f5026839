"""Where the compiled kernels are cached, and how a cache is built so that no run can load a broken one.

A cache folder is named by a hash of numba's version and of every source the kernels are compiled from (numba keys a
cached function by its own file only, and a change in a callee's file or in a constant read from another module
would reuse stale machine code), under RIGIDBENCH_CACHE_DIR, else NUMBA_CACHE_DIR, else ~/.cache/rigidbench.

Only the entry points of `driver` are cached, and only whole: numba links each one's callees into its own machine
code, but a kernel compiled in a process that loaded its callees from the cache, instead of compiling them, was
saved with references into that process and crashed the next one (SIGSEGV). So a process that finds no complete
folder compiles every entry point in a private folder beside it (`building`), writes a manifest of every file's
sha256 and renames the folder into place: one rename, atomic, so another process sees no folder or a whole one; of
two processes building at once the first rename wins and the other discards its own. A folder is loaded only if
its manifest matches its files; a corrupt or partial one is rebuilt and replaced. Loaded or built, the entry points
then compile nothing more (`seal`), so nothing is ever written into a published folder.
"""

import contextlib
import hashlib
import json
import os
import shutil
import sys
import tempfile
import uuid
from collections.abc import Iterator
from pathlib import Path

import numba

PACKAGE = Path(__file__).resolve().parent
_READ_FROM = ("conditioning", "dualquat", "linalg", "moments", "problem", "thresholds")
SOURCES = (*sorted(PACKAGE.glob("*.py")), *(PACKAGE.parent / f"{name}.py" for name in _READ_FROM))
"""The files the kernels compile code or constants from, whole."""

MANIFEST = "MANIFEST.json"


def fingerprint() -> str:
    """A hash of numba's version, the CPU, the kernels' sources and where they are (numba keys its files by the
    source's folder): it changes whenever a cached kernel could be stale or would not be found."""
    from llvmlite import binding

    digest = hashlib.sha256(f"{numba.__version__}\0{binding.get_host_cpu_name()}\0{PACKAGE}".encode())
    digest.update(binding.get_host_cpu_features().flatten().encode())
    for path in SOURCES:
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def directory() -> Path:
    """The cache folder of this version of the kernels."""
    base = os.environ.get("RIGIDBENCH_CACHE_DIR") or os.environ.get("NUMBA_CACHE_DIR")
    if not base:
        base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "rigidbench"
    return Path(base) / "kernels" / fingerprint()


def _file_hashes(folder: Path) -> dict[str, str]:
    return {
        str(path.relative_to(folder)): hashlib.sha256(path.read_bytes()).hexdigest()
        for path in sorted(folder.rglob("*"))
        if path.is_file() and path.name != MANIFEST
    }


def complete(folder: Path) -> bool:
    """Whether `folder` holds a whole build: a manifest, and every file it lists with its hash and no other."""
    try:
        listed = json.loads((folder / MANIFEST).read_text())["files"]
        return bool(listed) and listed == _file_hashes(folder)
    except (OSError, ValueError, KeyError, TypeError):
        return False


@contextlib.contextmanager
def _numba_cache_dir(folder: Path) -> Iterator[None]:
    previous = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = str(folder)
    try:
        yield
    finally:
        numba.config.CACHE_DIR = previous


@contextlib.contextmanager
def loading(folder: Path) -> Iterator[None]:
    """Kernels decorated inside the block load from the complete `folder`."""
    with _numba_cache_dir(folder):
        yield


@contextlib.contextmanager
def building(folder: Path) -> Iterator[Path]:
    """Kernels decorated and compiled inside the block go to a private folder beside `folder`, which is published
    as `folder` when the block ends without an error (and discarded otherwise)."""
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        private = folder.parent / f".building-{folder.name}-{os.getpid()}-{uuid.uuid4().hex[:8]}"
        private.mkdir()
    except OSError as error:  # an unwritable cache folder: compile for this process alone
        progress(f"cannot write the kernel cache {folder.parent} ({error}); compiling for this process only")
        folder, private = None, Path(tempfile.mkdtemp(prefix="rigidbench-kernels-"))
    try:
        with _numba_cache_dir(private):
            yield private
        if folder is not None:
            (private / MANIFEST).write_text(json.dumps({"files": _file_hashes(private)}, indent=1) + "\n")
            _publish(private, folder)
    finally:
        shutil.rmtree(private, ignore_errors=True)


def _publish(private: Path, folder: Path) -> None:
    """Rename `private` to `folder`; a complete `folder` published meanwhile stands, a broken one is replaced."""
    for _ in range(2):
        try:
            os.rename(private, folder)
            return
        except OSError:
            if complete(folder):
                return  # another process published the same kernels first
            stale = folder.parent / f".stale-{folder.name}-{uuid.uuid4().hex[:8]}"
            with contextlib.suppress(OSError):
                os.rename(folder, stale)
            shutil.rmtree(stale, ignore_errors=True)


def seal(dispatchers) -> None:
    """No more compiling: a call with a signature not compiled here raises instead of writing a cache entry."""
    for dispatcher in dispatchers:
        dispatcher.disable_compile()


def progress(message: str) -> None:
    """A line on stderr, with or without a terminal (CI logs show it too)."""
    print(f"rigidbench: {message}", file=sys.stderr, flush=True)


def prefer_thread_safe_threading() -> None:
    """Unless the user chose numba's threading layer, prefer OpenMP (thread-safe) over the workqueue (which aborts
    when two threads run parallel kernels at once) and over a TBB that may be too old to load."""
    if not (os.environ.get("NUMBA_THREADING_LAYER") or os.environ.get("NUMBA_THREADING_LAYER_PRIORITY")):
        numba.config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]
