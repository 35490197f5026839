"""The compiled estimate of a batch: moments, the determination test and the method's solve, problem by problem.

Arrays arrive as the lean entry (`estimators.compiled`) shapes them: points (B or 1, N, 3), weights (B or 1, N) or
(1, 0) for equal weights, directions (B or 1, M, 3) and their weights likewise; a leading 1 is shared by every
problem. Each problem's entry of `solved` says whether the compiled path answered it (True) or leaves it to the numpy
path.
"""

import math

import numpy as np
from numba import njit, prange

from . import gate, solvers, sums

PARALLEL_PROBLEMS = 64
"""From this many problems a batch is spread over threads (each problem is independent: the same result)."""


@njit
def _solve(method, m, H, T) -> bool:
    """The solve of `compiled.METHODS[method]`."""
    if method == 0:
        return solvers.dq(m, H, T)
    if method == 1:
        return solvers.horn_quaternion(m, H, T)
    if method == 2:
        return solvers.faugeras_hebert(m, H, T)
    if method == 3:
        return solvers.arun_svd(m, H, T)
    return solvers.horn_orthonormal(m, H, T)


@njit
def _one(method, model, measured, weights, model_directions, measured_directions, direction_weights, T, parallel):
    m = np.empty(sums.SIZE)
    if not sums.fill(model, measured, weights, model_directions, measured_directions, direction_weights, m, parallel):
        return False
    H = sums.cross_covariance(m)
    if not (gate.accepts(m, H) and _solve(method, m, H, T)):
        return False
    for value in T.ravel():  # noqa: SIM110 (numba compiles loops, not generators)
        if not math.isfinite(value):
            return False
    return True


@njit(inline="always")
def _row(array, b):
    return array[b] if array.shape[0] > 1 else array[0]


@njit(cache=True)
def solve_points(method, model, measured, T) -> bool:
    """One problem of points (N, 3) with equal weights; a large one sums its points on threads."""
    no_weights, no_directions = np.empty(0), np.empty((0, 3))
    parallel = model.shape[0] >= sums.PARALLEL_POINTS
    return _one(method, model, measured, no_weights, no_directions, no_directions, no_weights, T, parallel)


@njit(cache=True)
def solve_one(method, model, measured, weights, model_directions, measured_directions, direction_weights, T) -> bool:
    """One problem with weights (or an empty array for equal ones) and directions (possibly none)."""
    parallel = model.shape[0] >= sums.PARALLEL_POINTS
    return _one(method, model, measured, weights, model_directions, measured_directions, direction_weights, T, parallel)


@njit(cache=True)
def solve_batch(
    method, model, measured, weights, model_directions, measured_directions, direction_weights, T, solved
) -> int:
    """Problems one after another (each large one summing its points on threads); returns how many were left to
    the numpy path."""
    deferred = 0
    parallel = model.shape[1] >= sums.PARALLEL_POINTS
    for b in range(T.shape[0]):
        solved[b] = _one(
            method,
            _row(model, b),
            _row(measured, b),
            _row(weights, b),
            _row(model_directions, b),
            _row(measured_directions, b),
            _row(direction_weights, b),
            T[b],
            parallel,
        )
        deferred += 0 if solved[b] else 1
    return deferred


@njit(cache=True, parallel=True)
def solve_batch_parallel(
    method, model, measured, weights, model_directions, measured_directions, direction_weights, T, solved
) -> int:
    """`solve_batch` with the problems spread over threads (and so each problem's sums on one)."""
    deferred = 0
    # A runtime False, not a literal one, which numba would compile `_one` for a second time.
    serial_sums = T.shape[0] < 0
    for b in prange(T.shape[0]):
        ok = _one(
            method,
            _row(model, b),
            _row(measured, b),
            _row(weights, b),
            _row(model_directions, b),
            _row(measured_directions, b),
            _row(direction_weights, b),
            T[b],
            serial_sums,
        )
        solved[b] = ok
        deferred += 0 if ok else 1
    return deferred
