"""Scenes: the model, the true motion and the noisy measurements that become batched problems."""

import numpy as np

from rigidbench.estimators.geometry import apply, homogeneous, rotation_about

from .experiment import Experiment
from .models import Polyhedron, feeder
from .shared_settings import Motion, Scene


def true_motion(motion: Motion) -> np.ndarray:
    """The 4x4 transform of the config's motion: rotate about the axis through the origin, then translate."""
    return homogeneous(rotation_about(motion.axis, np.radians(motion.angle_deg)), np.array(motion.translation))


def model_of(scene: Scene) -> Polyhedron:
    return {"feeder": feeder}[scene.model]()


def rng_for(experiment: Experiment, *stream: int) -> np.random.Generator:
    """An independent generator per (seed, stream): a size's draws do not depend on the rest of the sweep."""
    return np.random.default_rng([experiment.seed, *stream])


def vertex_sets(rng: np.random.Generator, model: Polyhedron, n_points: int, sets: int) -> np.ndarray:
    """`sets` random sets of `n_points` distinct vertices each: shape (sets, n_points, 3)."""
    chosen = [rng.choice(len(model.vertices), size=n_points, replace=False) for _ in range(sets)]
    return model.vertices[np.array(chosen)]


def measure_points(rng: np.random.Generator, T: np.ndarray, model_points: np.ndarray, sigma: float, draws: int):
    """Moved model points plus Gaussian noise on every coordinate: shape (sets, draws, n, 3)."""
    moved = apply(T, model_points)[..., None, :, :]
    return moved + sigma * rng.standard_normal((*moved.shape[:-3], draws, *moved.shape[-2:]))


def measure_directions(rng: np.random.Generator, T: np.ndarray, model_directions: np.ndarray, sigma: float):
    """Rotated unit directions with Gaussian noise of `sigma` per component, renormalised to unit length."""
    rotated = model_directions @ T[:3, :3].T
    noisy = rotated + sigma * rng.standard_normal(rotated.shape)
    return noisy / np.linalg.norm(noisy, axis=-1, keepdims=True)


def random_motions(rng: np.random.Generator, trials: int, size: float) -> np.ndarray:
    """Uniformly random rotations and translations of up to the object's size: shape (trials, 4, 4)."""
    from rigidbench.estimators.geometry import random_rotations

    return homogeneous(random_rotations(rng, (trials,)), rng.uniform(-size, size, (trials, 3)))


def random_point_sets(rng: np.random.Generator, scene: str, n_points: int, trials: int) -> tuple[np.ndarray, float]:
    """(model points (trials, n, 3), object size): a unit box, or points on the Feeder's surface."""
    if scene == "random-box":
        return rng.uniform(-0.5, 0.5, (trials, n_points, 3)), 1.0
    model = feeder()
    points, _ = model.sample_surface(rng, trials * n_points)
    return points.reshape(trials, n_points, 3), float(np.ptp(model.vertices, axis=0).max())
