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

The choice is a context variable: `use` and `select` change the backend of the calling thread (or asyncio task)
only, so threads that run estimators side by side each keep their own.
"""

import contextlib
import functools
import os
import warnings
from collections.abc import Iterator
from contextvars import ContextVar
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

from . import agreement
from .errors import KernelNotCheckedWarning

if TYPE_CHECKING:
    from .compiled.entry import Kernels

Backend = Literal["compiled", "numpy"]
BACKENDS: tuple[Backend, ...] = ("compiled", "numpy")
ENVIRONMENT_VARIABLE = "RIGIDBENCH_BACKEND"


def _checked(name: str, source: str) -> Backend:
    if name not in BACKENDS:
        raise ValueError(f"{source}: unknown backend {name!r}; choose one of {', '.join(BACKENDS)}")
    return name  # type: ignore[return-value]


@dataclass(frozen=True)
class _Choice:
    name: Backend
    explicit: bool  # asked for (environment, `select`, `use`): then 'compiled' without numba is an error


_requested = os.environ.get(ENVIRONMENT_VARIABLE)
_chosen: ContextVar[_Choice] = ContextVar(
    "rigidbench_backend",
    default=_Choice(_checked(_requested, ENVIRONMENT_VARIABLE), True) if _requested else _Choice("compiled", False),
)


def current() -> Backend:
    """The backend the built-in estimators run now, in this thread (numpy where numba is missing and the compiled
    one was not asked for)."""
    choice = _chosen.get()
    if choice.explicit or choice.name != "compiled":
        return choice.name
    return "numpy" if _numba_missing() else "compiled"


def select(name: Backend) -> None:
    """Make `name` the backend of this thread from now on (an explicit choice: 'compiled' without numba is an
    error)."""
    _chosen.set(_Choice(_checked(name, "backend.select"), True))


@contextlib.contextmanager
def use(name: Backend) -> Iterator[None]:
    """Run the built-in estimators on `name` inside the block, in this thread, then go back to the previous backend."""
    token = _chosen.set(_Choice(_checked(name, "backend.use"), True))
    try:
        yield
    finally:
        _chosen.reset(token)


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


def kernels_for(method: str) -> "Kernels | None":
    """`kernels()` for the compiled method `method`, or None while its kernel is not checked against its sources
    (warning once per method and process, naming the files that changed; the kernels are then not even loaded)."""
    if current() != "compiled":
        return None
    changed = agreement.changed_sources(method)
    if not changed:
        return _loaded()  # `kernels()` without asking `current()` again: this is every estimate's path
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


def kernels() -> "Kernels | None":
    """The compiled kernels when the compiled backend is selected (loaded on first use), else None."""
    return _loaded() if current() == "compiled" else None


@functools.cache
def _loaded() -> "Kernels":
    try:
        from .compiled import entry
    except ImportError as error:  # the compiled backend was asked for (else `current` says numpy)
        raise ImportError(
            f"the compiled backend needs numba ({error}); install it (pip install numba) or select the numpy "
            f"backend ({ENVIRONMENT_VARIABLE}=numpy)"
        ) from error
    return entry.load()


@functools.cache
def _numba_missing() -> str:
    """Why the compiled path cannot be imported in this process ('' when it can); warns the first time it cannot.
    Asked only where the compiled backend is the default, not a request."""
    try:
        from .compiled import entry  # noqa: F401  (imports numba)
    except ImportError as error:
        warnings.warn(
            f"rigidbench: numba is not available ({error}); the built-in estimators run on the numpy path, which is "
            f"correct but slower. Install numba for the compiled one.",
            RuntimeWarning,
            stacklevel=4,
        )
        return str(error)
    return ""
