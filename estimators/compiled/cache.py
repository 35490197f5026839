"""Where the compiled kernels are cached: a folder keyed by everything they are compiled from.

numba keys a cached function by its own source file only. A change in a callee's file, or in a constant the
kernels read from another module (`moments.SAFE_SCALE`, `conditioning.MAX_IMPRECISION`, ...), would reuse stale
machine code, which can return wrong answers or crash. So the kernels are cached in a folder named by a hash of
numba's version and of every source they are compiled from, under RIGIDBENCH_CACHE_DIR, else NUMBA_CACHE_DIR,
else the user's cache folder (~/.cache/rigidbench). Other numba code in the process keeps its own cache settings.
"""

import contextlib
import hashlib
import os
from collections.abc import Iterator
from pathlib import Path

import numba

PACKAGE = Path(__file__).resolve().parent
_READ_FROM = ("backend", "conditioning", "dualquat", "horn_orthonormal", "horn_quaternion", "linalg", "moments",
              "problem")  # fmt: skip
SOURCES = (*sorted(PACKAGE.glob("*.py")), *(PACKAGE.parent / f"{name}.py" for name in _READ_FROM))


def fingerprint() -> str:
    """A hash of numba's version and the kernels' sources: it changes whenever a cached kernel could be stale."""
    digest = hashlib.sha256(numba.__version__.encode())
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


@contextlib.contextmanager
def keyed() -> Iterator[None]:
    """Kernels decorated inside the block cache in `directory()`; numba's setting is restored after it."""
    previous = numba.config.CACHE_DIR
    numba.config.CACHE_DIR = str(directory())
    try:
        yield
    finally:
        numba.config.CACHE_DIR = previous


def prefer_thread_safe_threading() -> None:
    """Unless the user chose numba's threading layer, prefer OpenMP (thread-safe) over the workqueue (which aborts
    when two threads run parallel kernels at once) and over a TBB that may be too old to load."""
    if not (os.environ.get("NUMBA_THREADING_LAYER") or os.environ.get("NUMBA_THREADING_LAYER_PRIORITY")):
        numba.config.THREADING_LAYER_PRIORITY = ["omp", "workqueue", "tbb"]
