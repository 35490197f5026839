"""The compiled path's entry: the kernels, loaded on first use, and the calls that hand them a problem.

`load()` compiles every entry point of `driver` (or loads it from the cache) the first time a process needs them,
and returns the `Kernels`. `Kernels.estimate` is the lean entry: the common case (float64 C-contiguous arrays,
points of shape (..., N, 3) with equal or one-sided batch shapes, optional weights and directions of matching
shapes) goes straight to a kernel after a few attribute checks in Python; anything else is `NOT_TAKEN` and takes the
general path, which validates with the named errors of `estimators.problem` and then calls
`Kernels.estimate_problem`. A single problem the kernel leaves comes back `DEFERRED`, a batch with some problems
left as PARTIAL, holding their inputs (`outcome.Outcome`).
"""

import functools
import time
from types import ModuleType

import numpy as np

from ..problem import MAX_BATCH_DIMENSIONS
from . import cache
from .outcome import DEFERRED, NOT_TAKEN, Outcome, Status

_ENTRY_POINTS = ("solve_points", "solve_one", "solve_batch", "solve_batch_parallel")
_NO_BATCH_WEIGHTS = np.empty((1, 0))
_NO_BATCH_DIRECTIONS = np.empty((1, 0, 3))
_FLOAT = np.dtype(np.float64)
_NO_WEIGHTS = np.empty(0)
_NO_DIRECTIONS = np.empty((0, 3))


def _warm(driver: ModuleType, report: bool) -> int:
    """Call every entry point of `driver` once, which compiles it (or loads it from the cache); returns how many
    were loaded from the cache. With `report`, a line per entry point compiled on stderr, its name and seconds."""
    model = np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]])
    measured, T, directions = model + 1.0, np.empty((4, 4)), np.eye(3)
    batch = np.stack([model] * driver.PARALLEL_PROBLEMS)
    batch_T, solved = np.empty((len(batch), 4, 4)), np.empty(len(batch), np.bool_)
    calls = {
        "solve_points": lambda: driver.solve_points(0, model, measured, T),
        "solve_one": lambda: driver.solve_one(0, model, measured, np.ones(4), directions, directions, np.ones(3), T),
        "solve_batch": lambda: driver.solve_batch(
            0,
            batch,
            batch + 1.0,
            _NO_BATCH_WEIGHTS,
            _NO_BATCH_DIRECTIONS,
            _NO_BATCH_DIRECTIONS,
            _NO_BATCH_WEIGHTS,
            batch_T,
            solved,
        ),
        "solve_batch_parallel": lambda: driver.solve_batch_parallel(
            0,
            batch,
            batch + 1.0,
            _NO_BATCH_WEIGHTS,
            _NO_BATCH_DIRECTIONS,
            _NO_BATCH_DIRECTIONS,
            _NO_BATCH_WEIGHTS,
            batch_T,
            solved,
        ),
    }
    for number, (name, call) in enumerate(calls.items(), 1):
        start = time.perf_counter()
        call()
        if report:
            cache.progress(f"compiled kernel {number} of {len(calls)}, {name}, in {time.perf_counter() - start:.1f} s")
    return sum(sum(getattr(driver, name).stats.cache_hits.values()) for name in calls)


def _prepare() -> tuple[ModuleType, int]:
    """`driver` with every entry point compiled or loaded (docs/design.md, Sec. 13: built whole, published whole),
    and how many were loaded from the cache."""
    cache.prefer_thread_safe_threading()
    folder = cache.directory()
    if cache.complete(folder):
        with cache.loading(folder):
            from . import driver

            loaded = _warm(driver, report=False)
        return driver, loaded
    cache.progress(f"compiling the estimators' kernels (once per version of their sources) into {folder}")
    with cache.building(folder):
        from . import driver

        _warm(driver, report=True)
    return driver, 0


@functools.cache
def load() -> "Kernels":
    """The kernels of this process, compiled or loaded from the cache on the first call (and then sealed)."""
    started = time.perf_counter()
    driver, loaded = _prepare()
    kernels = Kernels(driver, loaded, time.perf_counter() - started)
    cache.seal(kernels.entry_points)
    return kernels


class Kernels:
    """The loaded kernels: `estimate` and `estimate_problem` hand them a problem of `METHODS[method]`."""

    def __init__(self, driver: ModuleType, loaded: int, prepare_seconds: float) -> None:
        self.driver = driver
        self.entry_points = tuple(getattr(driver, name) for name in _ENTRY_POINTS)
        self.loaded = loaded
        self.prepare_seconds = prepare_seconds
        """How long this process took to compile or load its kernels."""

    def warm(self) -> str:
        """Whether this process loaded its kernels from the cache or compiled them."""
        return "loaded from the cache" if len(self.entry_points) == self.loaded else "compiled"

    def estimate(
        self,
        method: int,
        model_points,
        measured_points,
        model_directions,
        measured_directions,
        point_weights,
        direction_weights,
    ) -> Outcome:
        """The lean entry: SOLVED, DEFERRED or PARTIAL, or NOT_TAKEN when the arguments are not the lean case;
        `method` indexes `compiled.METHODS`."""
        if not (_plain(model_points) and _plain(measured_points)):
            return NOT_TAKEN
        shape = model_points.shape
        if (
            len(shape) == 2
            and shape[1] == 3
            and measured_points.shape == shape
            and point_weights is None
            and model_directions is None
            and measured_directions is None
            and direction_weights is None
        ):
            T = np.empty((4, 4))
            solved = self.driver.solve_points(method, model_points, measured_points, T)
            return Outcome(Status.SOLVED, T) if solved else DEFERRED
        return self._estimate_general(
            method,
            model_points,
            measured_points,
            model_directions,
            measured_directions,
            point_weights,
            direction_weights,
        )

    def _estimate_general(
        self, method, model, measured, model_directions, measured_directions, point_weights, direction_weights
    ) -> Outcome:
        model_shape, measured_shape = model.shape, measured.shape
        if len(model_shape) < 2 or model_shape[-1] != 3 or measured_shape[-2:] != model_shape[-2:]:
            return NOT_TAKEN
        batch_shape = _common_batch(model_shape[:-2], measured_shape[:-2])
        if batch_shape is None or len(batch_shape) > MAX_BATCH_DIMENSIONS:  # validation says what is wrong
            return NOT_TAKEN
        point_weights = _weights(point_weights, batch_shape, model_shape[-2])
        if point_weights is None:
            return NOT_TAKEN
        if model_directions is None and measured_directions is None:
            if direction_weights is not None:
                return NOT_TAKEN
            model_directions = measured_directions = _NO_DIRECTIONS
            direction_weights = _NO_WEIGHTS
        else:
            if not (_plain(model_directions) and _plain(measured_directions)):
                return NOT_TAKEN
            directions_shape = model_directions.shape
            if len(directions_shape) < 2 or directions_shape[-1] != 3 or measured_directions.shape != directions_shape:
                return NOT_TAKEN
            if directions_shape[:-2] not in ((), batch_shape):
                return NOT_TAKEN
            direction_weights = _weights(direction_weights, batch_shape, directions_shape[-2])
            if direction_weights is None:
                return NOT_TAKEN
        return self._run(
            method,
            batch_shape,
            model,
            measured,
            point_weights,
            model_directions,
            measured_directions,
            direction_weights,
        )

    def estimate_problem(self, method: int, problem) -> Outcome:
        """SOLVED, DEFERRED or PARTIAL for a validated `Problem` (any input the lean entry does not take)."""
        return self._run(
            method,
            problem.batch_shape,
            _kernel_array(problem.model_points),
            _kernel_array(problem.measured_points),
            _problem_weights(problem.point_weights),
            _kernel_array(problem.model_directions),
            _kernel_array(problem.measured_directions),
            _problem_weights(problem.direction_weights),
        )

    def _run(
        self, method, batch_shape, model, measured, weights, model_directions, measured_directions, direction_weights
    ) -> Outcome:
        """Arrays of one problem each (item shapes, or batch + item shapes for the batched ones) to the kernel."""
        driver = self.driver
        if not batch_shape:
            T = np.empty((4, 4))
            solved = driver.solve_one(
                method, model, measured, weights, model_directions, measured_directions, direction_weights, T
            )
            return Outcome(Status.SOLVED, T) if solved else DEFERRED
        size = _product(batch_shape)
        if size == 0:
            return DEFERRED  # an empty batch: the numpy path knows what to say
        T = np.empty((size, 4, 4))
        solved = np.empty(size, np.bool_)
        kernel = driver.solve_batch_parallel if size >= driver.PARALLEL_PROBLEMS else driver.solve_batch
        stacked = (
            _stacked(model, 2, _NO_BATCH_DIRECTIONS),
            _stacked(measured, 2, _NO_BATCH_DIRECTIONS),
            _stacked(weights, 1, _NO_BATCH_WEIGHTS),
            _stacked(model_directions, 2, _NO_BATCH_DIRECTIONS),
            _stacked(measured_directions, 2, _NO_BATCH_DIRECTIONS),
            _stacked(direction_weights, 1, _NO_BATCH_WEIGHTS),
        )
        deferred = kernel(method, *stacked, T, solved)
        if not deferred:
            return Outcome(Status.SOLVED, T.reshape(*batch_shape, 4, 4))
        if deferred == size:
            return DEFERRED
        left = np.flatnonzero(~solved)
        arguments = {name: _deferred_rows(array, left) for name, array in zip(_ARGUMENTS, stacked, strict=True)}
        return Outcome(Status.PARTIAL, T, left, batch_shape, arguments)


def _plain(array) -> bool:
    """The one array type the kernels are compiled for (and, sealed, accept: `cache.seal`)."""
    if type(array) is not np.ndarray or array.dtype is not _FLOAT:
        return False
    flags = array.flags
    return flags.c_contiguous and flags.writeable and flags.aligned


def _kernel_array(array: np.ndarray) -> np.ndarray:
    """`array` itself if `_plain`, else a copy that is."""
    return array if _plain(array) else np.array(array, dtype=_FLOAT, order="C")


def _problem_weights(weights: np.ndarray) -> np.ndarray:
    """Weights that are one constant 1 (what `validate` makes of None) as the kernel's marker for equal weights."""
    if not any(weights.strides) and (weights.size == 0 or weights.flat[0] == 1.0):
        return _NO_WEIGHTS
    return _kernel_array(weights)


_ARGUMENTS = (
    "model_points",
    "measured_points",
    "point_weights",
    "model_directions",
    "measured_directions",
    "direction_weights",
)


def _deferred_rows(stacked: np.ndarray, left: np.ndarray) -> np.ndarray | None:
    """The deferred problems' rows of a stacked argument; a shared one as is; None for the kernel's markers."""
    if stacked.size == 0:
        return None
    return stacked[0] if stacked.shape[0] == 1 else stacked[left]


def _product(shape: tuple[int, ...]) -> int:
    size = 1
    for extent in shape:
        size *= extent
    return size


def _common_batch(a: tuple[int, ...], b: tuple[int, ...]) -> tuple[int, ...] | None:
    """The batch shape when the two are equal or one is empty (shared by every problem); else None."""
    if a == b or not b:
        return a
    return b if not a else None


def _stacked(array: np.ndarray, item_ndim: int, empty: np.ndarray) -> np.ndarray:
    """A view with the batch flattened to one leading axis (of length 1 for an array shared by the batch)."""
    if array.size == 0 and array.ndim == item_ndim:
        return empty
    if array.ndim == item_ndim:
        return array[None]
    return array.reshape(_product(array.shape[:-item_ndim]), *array.shape[-item_ndim:])


def _weights(weights, batch_shape: tuple[int, ...], count: int) -> np.ndarray | None:
    """Weights of shape (count,) or batch + (count,); the equal-weights marker for None; None if neither."""
    if weights is None:
        return _NO_WEIGHTS
    if not _plain(weights) or weights.shape[-1:] != (count,) or weights.shape[:-1] not in ((), batch_shape):
        return None
    return weights
