"""Which implementation the built-in estimators run: the compiled kernels (numba) or the numpy reference.

    from rigidbench.estimators import backend
    backend.current()                 # 'compiled' (the default) or 'numpy'
    with backend.use("numpy"):        # the reference path, e.g. to debug or to compare
        T = estimators.get("dq").estimate(model_points, measured_points)

The environment variable RIGIDBENCH_BACKEND sets the default. Both give the same answers to rounding and the same
errors (tests/test_compiled.py); the compiled path hands every problem it does not solve clearly to the numpy one
(docs/design.md, Sec. 13), and a method's kernel runs only while the sources it was checked against are unchanged
(`estimators.agreement`), else that method runs on the numpy path with a warning. `counting()` tells which path
answered how many problems, per estimator. Plugins are unaffected: they run their own code. numba is imported on
first use, so `from rigidbench import estimators` stays light; where numba is missing the default falls back to numpy
with a warning, and an explicit request for the compiled backend is an error.
"""

import contextlib
import os
import warnings
from collections.abc import Iterator
from types import ModuleType
from typing import Literal

from . import agreement
from .errors import KernelNotCheckedWarning

Backend = Literal["compiled", "numpy"]
BACKENDS: tuple[Backend, ...] = ("compiled", "numpy")
ENVIRONMENT_VARIABLE = "RIGIDBENCH_BACKEND"

COMPILED_METHODS = ("dq", "horn-quaternion", "faugeras-hebert", "arun-svd", "horn-orthonormal")
"""The built-ins with a compiled solve (`estimators.compiled.solvers`), by their kernel index."""


def _checked(name: str, source: str) -> Backend:
    if name not in BACKENDS:
        raise ValueError(f"{source}: unknown backend {name!r}; choose one of {', '.join(BACKENDS)}")
    return name  # type: ignore[return-value]


_requested = os.environ.get(ENVIRONMENT_VARIABLE)
_selected: Backend = _checked(_requested, ENVIRONMENT_VARIABLE) if _requested else "compiled"
_explicit = bool(_requested)
_kernels: ModuleType | None = None


def current() -> Backend:
    """The backend the built-in estimators run now."""
    return _selected


def select(name: Backend) -> None:
    """Make `name` the backend from now on (an explicit choice: 'compiled' without numba is an error)."""
    global _selected, _explicit
    _selected, _explicit = _checked(name, "backend.select"), True


@contextlib.contextmanager
def use(name: Backend) -> Iterator[None]:
    """Run the built-in estimators on `name` inside the block, then go back to the previous backend."""
    global _selected, _explicit
    previous = _selected, _explicit
    _selected, _explicit = _checked(name, "backend.use"), True
    try:
        yield
    finally:
        _selected, _explicit = previous


Path = Literal["compiled", "deferred", "reference", "own"]
"""Who answered a problem: the kernel; the numpy path, for a problem the kernel left ("deferred"); the numpy path
with the kernel not used ("reference": numpy selected, numba missing, or the kernel not checked against today's
sources); a plugin's own code ("own")."""

_counters: list[dict[str, dict[str, int]]] = []
_unchecked_warned: set[str] = set()


@contextlib.contextmanager
def counting() -> Iterator[dict[str, dict[str, int]]]:
    """Count, inside the block, the problems each path answers: {estimator: {path: problems}}."""
    counts: dict[str, dict[str, int]] = {}
    _counters.append(counts)
    try:
        yield counts
    finally:
        _counters.remove(counts)


def count(estimator: str, path: Path, problems: int) -> None:
    """Record that `path` answered `problems` problems of `estimator` (a no-op unless `counting`)."""
    for counts in _counters:
        per_path = counts.setdefault(estimator, {})
        per_path[path] = per_path.get(path, 0) + problems


def kernels_for(method: str) -> ModuleType | None:
    """`kernels()` for the compiled method `method`, or None while its kernel is not checked against its sources
    (warning once per method and process, naming the files that changed; the kernels are then not even loaded)."""
    if _selected != "compiled":
        return None
    changed = agreement.changed_sources(method)
    if not changed:
        return kernels()
    if method not in _unchecked_warned:
        _unchecked_warned.add(method)
        warnings.warn(
            f"rigidbench: {method} runs on the numpy (reference) path: {', '.join(changed)} "
            f"{'differs' if len(changed) == 1 else 'differ'} from the sources its compiled kernel was checked "
            f"against (estimators/compiled/agreement.json). The answers are what the reference code computes; "
            f"`make certify` runs the agreement tests and records the sources, so that the kernel runs again",
            KernelNotCheckedWarning,
            stacklevel=3,
        )
    return None


def kernels() -> ModuleType | None:
    """`estimators.compiled` when the compiled backend is selected (imported on first use), else None."""
    if _selected != "compiled":
        return None
    return _kernels if _kernels is not None else _load_kernels()


def _load_kernels() -> ModuleType | None:
    global _kernels, _selected
    try:
        from . import compiled
    except ImportError as error:
        if _explicit:
            raise ImportError(
                f"the compiled backend needs numba ({error}); install it (pip install numba) or select the numpy "
                f"backend ({ENVIRONMENT_VARIABLE}=numpy)"
            ) from error
        warnings.warn(
            f"rigidbench: numba is not available ({error}); the built-in estimators run on the numpy path, which is "
            f"correct but slower. Install numba for the compiled one.",
            RuntimeWarning,
            stacklevel=3,
        )
        _selected = "numpy"
        return None
    _kernels = compiled
    return compiled
