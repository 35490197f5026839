"""What a front-end is: it turns two scans and the current pose into correspondences for any estimator."""

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from estimators import DegenerateInputError, InvalidInputError


class CorrespondenceError(DegenerateInputError):
    """A front-end found no pairs, or too few to solve; the message says which and how many."""


@dataclass(frozen=True)
class Correspondences:
    """Pairs for an estimator: source points (the model) and the target points they map to (measured)."""

    model_points: np.ndarray  # (N, 3), source frame
    measured_points: np.ndarray  # (N, 3), target frame
    point_weights: np.ndarray  # (N,)
    model_directions: np.ndarray | None = None  # (M, 3) unit normals, source frame
    measured_directions: np.ndarray | None = None
    direction_weights: np.ndarray | None = None
    distances: np.ndarray = field(default_factory=lambda: np.zeros(0))  # pair distances at the current pose

    def __len__(self) -> int:
        return len(self.model_points)

    def estimator_inputs(self, with_directions: bool) -> dict[str, np.ndarray]:
        inputs = {"model_points": self.model_points, "measured_points": self.measured_points,
                  "point_weights": self.point_weights}  # fmt: skip
        if with_directions and self.model_directions is not None and len(self.model_directions):
            inputs |= {"model_directions": self.model_directions, "measured_directions": self.measured_directions,
                       "direction_weights": self.direction_weights}  # fmt: skip
        return inputs


class Frontend(Protocol):
    """One source of correspondences. `prepare` sees both scans once (trees, maps, normals, features); `pairs`
    is called every iteration with the current source-to-target pose; `observe` gets the pose change of the
    iteration (for adaptive gates); `initial_pose` may return a global registration, or None."""

    name: str

    def prepare(self, source: np.ndarray, target: np.ndarray) -> None: ...

    def pairs(self, pose: np.ndarray) -> Correspondences: ...

    def observe(self, change: np.ndarray) -> None: ...

    def initial_pose(self, estimator) -> np.ndarray | None: ...


def check_cloud(points, name: str) -> np.ndarray:
    """An (N, 3) finite float array, or InvalidInputError saying what is wrong with it."""
    array = np.asarray(points, dtype=float)
    if array.ndim != 2 or array.shape[1] != 3:
        raise InvalidInputError(f"the {name} cloud must have shape (N, 3); got {array.shape}")
    if len(array) == 0:
        raise InvalidInputError(f"the {name} cloud is empty")
    bad = ~np.isfinite(array).all(axis=1)
    if bad.any():
        raise InvalidInputError(
            f"the {name} cloud has {int(bad.sum())} points with NaN or infinite coordinates (first at index "
            f"{int(np.argmax(bad))}); drop them before registering"
        )
    return array


def spacing(points: np.ndarray, rng: np.random.Generator, sample: int = 2000, tree=None) -> float:
    """Median distance from a point to its nearest neighbour, from a sample of the points (`tree`: a cKDTree
    of `points` the caller already has)."""
    from scipy.spatial import cKDTree

    tree = tree if tree is not None else cKDTree(points)
    probe = points[rng.choice(len(points), size=min(sample, len(points)), replace=False)]
    distances, _ = tree.query(probe, k=2)
    return float(np.median(distances[:, 1]))


def pose_change(delta: np.ndarray) -> tuple[float, float]:
    """(rotation in degrees, translation) of a pose change."""
    from estimators.geometry import rotation_error

    return float(np.degrees(rotation_error(delta[:3, :3], np.eye(3)))), float(np.linalg.norm(delta[:3, 3]))
