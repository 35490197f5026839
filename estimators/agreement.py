"""Which compiled kernels may run: each only while the sources it was checked against are the ones on disk.

A built-in has two implementations (docs/design.md, Sec. 13): its module (`estimators/dq.py`, ...), which cites the
paper and is the reference, and a kernel in `estimators/compiled/`. The agreement tests (tests/test_compiled.py)
hold the kernel to the reference; `make certify` runs them and, when they pass, records the sha256 of every file
either side is computed from in `compiled/agreement.json`. At run time a method's kernel is used only while each of
its files still has its recorded hash: after an edit to the method's module, to a module its reference path shares
(moments, conditioning, ...) or to a kernel source, that method runs on the reference path, with a
`KernelNotCheckedWarning` naming the files, and provenance records which path ran (`backend.counting`). So an
experiment always computes what the method's module says.
"""

import functools
import hashlib
import json
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent
RECORD = PACKAGE / "compiled" / "agreement.json"

REFERENCE_SOURCES = (
    "conditioning.py",
    "dualquat.py",
    "geometry.py",
    "linalg.py",
    "moments.py",
    "problem.py",
    "estimator.py",
    "registry.py",
    "thresholds.py",
)
"""What every built-in's reference path computes with besides its own module: validation, the moments, the gate,
the algebra, the thresholds both paths share, the wrapper and the registry that builds it."""

METHOD_SOURCES = {
    "dq": "dq.py",
    "horn-quaternion": "horn_quaternion.py",
    "faugeras-hebert": "faugeras_hebert.py",
    "arun-svd": "arun_svd.py",
    "horn-orthonormal": "horn_orthonormal.py",
}
"""Each compiled method's own module (`compiled.METHODS`)."""


NOT_COMPUTED_FROM = ("cache.py", "__main__.py")
"""Files of `compiled/` that only store or warm the kernels: no answer depends on them."""


def sources(method: str) -> list[str]:
    """The files a method's two implementations are computed from, relative to the package's parent."""
    kernels = sorted(
        f"compiled/{path.name}" for path in (PACKAGE / "compiled").glob("*.py") if path.name not in NOT_COMPUTED_FROM
    )
    return [f"{PACKAGE.name}/{name}" for name in (*kernels, *REFERENCE_SOURCES, METHOD_SOURCES[method])]


@functools.cache
def file_sha256(relative: str) -> str:
    return hashlib.sha256((PACKAGE.parent / relative).read_bytes()).hexdigest()


@functools.cache
def recorded() -> dict[str, str]:
    """The hashes the agreement tests last passed with (empty if the record is missing or unreadable)."""
    try:
        files = json.loads(RECORD.read_text())["files"]
    except (OSError, ValueError, KeyError, TypeError):
        return {}
    return files if isinstance(files, dict) else {}


@functools.cache
def changed_sources(method: str) -> tuple[str, ...]:
    """The method's files whose contents are not those its kernel was checked against; empty when it may run."""
    return tuple(name for name in sources(method) if recorded().get(name) != file_sha256(name))


def fingerprint(method: str) -> str:
    """One sha256 of the method's files as they are now: what provenance names its code by."""
    digest = hashlib.sha256()
    for name in sources(method):
        digest.update(f"{name}\0{file_sha256(name)}\0".encode())
    return digest.hexdigest()


def record() -> Path:
    """Write the current hashes of every method's files as the checked ones (after the agreement tests pass)."""
    files = {name: file_sha256(name) for method in METHOD_SOURCES for name in sources(method)}
    text = json.dumps({"checked_by": "tests/test_compiled.py (make certify)", "files": files}, indent=1) + "\n"
    temporary = RECORD.with_suffix(".json.tmp")
    temporary.write_text(text)
    temporary.replace(RECORD)
    recorded.cache_clear()
    changed_sources.cache_clear()
    return RECORD
