"""Solution time against the number of samples (the paper's Fig. 4), for every estimator.

Samples follow the paper: 3 samples are 3 points; larger counts are equal numbers of points and unit
directions (for an odd count the extra sample is a point). Estimators that take points only get all samples
as points.

Each size is timed in independent blocks. A block takes the fastest of a few single calls (the statistic timing
tools use against load: interference only ever adds time), the fastest of as many calls of a reference on the
same machine at the same moment (`A.T @ B` over two (samples, 3) arrays), and one batched call over many problems
divided by their number. The blocks give each time a median with a distribution-free 95% interval, and the
ratio to the reference, which carries across machines better than seconds do. The built-ins' kernels run on one
thread here: Fig. 4 is the per-sample cost of an algorithm, not of a machine's cores (which a neighbouring
process can take).
"""

import contextlib
import time
from collections.abc import Iterator
from functools import partial

import numpy as np
import pandas as pd

import estimators

from ... import scenes
from ...config import Experiment
from ...stats import median_interval


def split_samples(n_samples: int, supports_directions: bool) -> tuple[int, int]:
    """(points, directions) for a sample count, as in the paper's Fig. 4."""
    if n_samples <= 3 or not supports_directions:
        return n_samples, 0
    return n_samples - n_samples // 2, n_samples // 2


def _problem(experiment: Experiment, n_points: int, n_directions: int, batch: int) -> dict[str, np.ndarray]:
    rng = scenes.rng_for(experiment, n_points, n_directions, batch)
    settings = experiment.settings
    model = scenes.model_of(settings.scene)
    T = scenes.true_motion(settings.motion)
    shape = (batch,) if batch > 1 else ()
    points, _ = model.sample_surface(rng, int(np.prod(shape, dtype=int)) * n_points)
    points = points.reshape(*shape, n_points, 3)
    inputs = {
        "model_points": points,
        "measured_points": points @ T[:3, :3].T + T[:3, 3] + settings.noise.sigma * rng.standard_normal(points.shape),
    }
    if n_directions:
        _, normals = model.sample_surface(rng, int(np.prod(shape, dtype=int)) * n_directions)
        normals = normals.reshape(*shape, n_directions, 3)
        if n_directions >= 2:
            # Normals of parallel faces are parallel; make the second direction the Feeder edge least parallel
            # to the first, so that every estimator (the separate solve too) gets its rotation from them.
            overlap = np.abs(normals[..., 0, :] @ model.edge_directions.T)
            normals[..., 1, :] = model.edge_directions[np.argmin(overlap, axis=-1)]
        inputs["model_directions"] = normals
        inputs["measured_directions"] = scenes.measure_directions(rng, T, normals, settings.noise.sigma / 100)
    return inputs


def fastest_seconds(call, calls: int) -> float:
    """The fastest of `calls` timed calls."""
    best = np.inf
    for _ in range(calls):
        start = time.perf_counter()
        call()
        best = min(best, time.perf_counter() - start)
    return float(best)


@contextlib.contextmanager
def one_thread() -> Iterator[None]:
    """The compiled kernels on one thread inside the block (results are the same on any number: Sec. 13)."""
    if estimators.backend.kernels() is None:
        yield
        return
    import numba

    threads = numba.get_num_threads()
    numba.set_num_threads(1)
    try:
        yield
    finally:
        numba.set_num_threads(threads)


def _reference(experiment: Experiment, n_samples: int):
    """`A.T @ B` over two (n_samples, 3) arrays: one pass over as many numbers as the estimate reads."""
    rng = scenes.rng_for(experiment, n_samples, 0, 0)
    a, b = rng.standard_normal((2, n_samples, 3))
    return partial(np.matmul, a.T, b)


def cells(experiment: Experiment, names: list[str]) -> list[tuple]:
    """One cell per estimator and sample count."""
    return [(name, n) for name in names for n in experiment.settings.sizes]


def run_cell(experiment: Experiment, names: list[str], key: tuple, data_dir=None) -> dict[str, list[dict]]:
    name, n = key
    timing = experiment.settings.timing
    estimator = estimators.get(name)
    n_points, n_directions = split_samples(n, estimator.supports_directions)
    calls = timing.large_calls if n >= timing.large_from else timing.calls
    single = partial(estimator.estimate, **_problem(experiment, n_points, n_directions, 1))
    reference = _reference(experiment, n)
    batch = min(timing.max_batch, timing.batch_elements // n)
    batched = partial(estimator.estimate, **_problem(experiment, n_points, n_directions, batch)) if batch >= 2 else None
    with one_thread():
        for call in (single, reference, batched):  # warm-up: first-call costs are not the steady state
            if call is not None:
                call()
        single_calls, reference_calls = (max(calls, round(timing.block_seconds / fastest_seconds(call, 1)))
                                         for call in (single, reference))  # fmt: skip
        batched_calls = max(1, round(timing.block_seconds / fastest_seconds(batched, 1))) if batched else 0
        blocks = [{
            "estimator": name, "n_samples": n, "block": block,
            "single_s": fastest_seconds(single, single_calls),
            "reference_s": fastest_seconds(reference, reference_calls),
            "per_problem_batched_s": fastest_seconds(batched, batched_calls) / batch if batched else float("nan"),
        } for block in range(timing.blocks)]  # fmt: skip
    row = {"estimator": name, "n_samples": n, "n_points": n_points, "n_directions": n_directions}
    summary = {**row, **intervals(pd.DataFrame(blocks)), "batch_size": batch if batched else 0, "blocks": timing.blocks}
    return {"timing": [summary], "blocks": blocks}


def intervals(blocks: pd.DataFrame) -> dict[str, float]:
    """One size's medians over its blocks with their 95% intervals: the single call, its ratio to the reference and
    the batched time per problem (NaN where there was no batch)."""
    median, low, high = median_interval(blocks.single_s)
    ratio, ratio_low, ratio_high = median_interval(blocks.single_s / blocks.reference_s)
    batched = blocks.per_problem_batched_s.dropna()
    batched_s, batched_low, batched_high = median_interval(batched) if len(batched) else (float("nan"),) * 3
    return {
        "median_s": median, "low_s": low, "high_s": high, "reference_s": float(blocks.reference_s.median()),
        "ratio": ratio, "ratio_low": ratio_low, "ratio_high": ratio_high,
        "per_problem_batched_s": batched_s, "batched_low_s": batched_low, "batched_high_s": batched_high,
    }  # fmt: skip
