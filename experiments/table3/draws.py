"""The Table 3 protocol's random draws: point sets of distinct vertices, their noisy measurements, and the
bootstrap's stream, the same for every experiment that follows the protocol with the same seed."""

import numpy as np

from .. import scenes
from ..experiment import Experiment

BOOTSTRAP_STREAM = 1  # the bootstrap's generator: (seed, N, 1), apart from the draws' (seed, N)


def protocol_draws(experiment: Experiment, n: int, *stream: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(model points (sets, n, 3), measured points (sets, draws, n, 3), true transform) of one size: the same
    draws for every experiment that follows the protocol with this seed (and stream)."""
    settings = experiment.settings
    T_true = scenes.true_motion(settings.motion)
    rng = scenes.rng_for(experiment, n, *stream)
    model_points = scenes.vertex_sets(rng, scenes.model_of(settings.scene), n, settings.trials.point_sets)
    measured = scenes.measure_points(rng, T_true, model_points, settings.noise.sigma, settings.trials.noise_draws)
    return model_points, measured, T_true


def bootstrap_rng(experiment: Experiment, n: int) -> np.random.Generator:
    return scenes.rng_for(experiment, n, BOOTSTRAP_STREAM)


def distinct_vertex_sets(rng: np.random.Generator, vertices: np.ndarray, n: int, count: int) -> np.ndarray:
    """(count, n, 3): sets of n distinct vertices, each the first n of a random permutation (uniforms ranked):
    one draw for many sets at once, where `scenes.vertex_sets` draws set by set."""
    return vertices[np.argsort(rng.random((count, len(vertices))), axis=1)[:, :n]]
