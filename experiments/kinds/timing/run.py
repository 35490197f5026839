"""Solution time against the number of samples (the paper's Fig. 4), for every estimator.

Samples follow the paper: 3 samples are 3 points; larger counts are equal numbers of points and unit
directions (for an odd count the extra sample is a point). Estimators that take points only get all samples
as points. Each size is timed as the median of repeated single calls, and as one batched call over many
problems divided by their number.
"""

import time
from functools import partial

import numpy as np

import estimators

from ... import scenes
from ...config import Experiment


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


def median_seconds(call, repeats: int) -> float:
    """Median wall time of `repeats` calls, after one warm-up call."""
    call()
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        call()
        times.append(time.perf_counter() - start)
    return float(np.median(times))


def cells(experiment: Experiment, names: list[str]) -> list[tuple]:
    """One cell per estimator and sample count."""
    return [(name, n) for name in names for n in experiment.settings.sizes]


def run_cell(experiment: Experiment, names: list[str], key: tuple, data_dir=None) -> dict[str, list[dict]]:
    name, n = key
    timing = experiment.settings.timing
    estimator = estimators.get(name)
    n_points, n_directions = split_samples(n, estimator.supports_directions)
    repeats = timing.large_repeats if n >= timing.large_from else timing.repeats
    single = _problem(experiment, n_points, n_directions, 1)
    median = median_seconds(partial(estimator.estimate, **single), repeats)
    batch = min(timing.max_batch, timing.batch_elements // n)
    per_problem = float("nan")
    if batch >= 2:
        batched = _problem(experiment, n_points, n_directions, batch)
        per_problem = median_seconds(partial(estimator.estimate, **batched), max(3, repeats // 5)) / batch
    return {"timing": [{
        "estimator": name, "n_samples": n, "n_points": n_points, "n_directions": n_directions, "median_s": median,
        "per_problem_batched_s": per_problem, "batch_size": batch if batch >= 2 else 0, "repeats": repeats,
    }]}  # fmt: skip
