"""What a front-end is: it turns two scans and the current pose into correspondences for any estimator."""

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from numbers import Integral, Real
from typing import Protocol

import numpy as np

from rigidbench.estimators import DegenerateInputError, InvalidInputError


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
        inputs = {
            "model_points": self.model_points,
            "measured_points": self.measured_points,
            "point_weights": self.point_weights,
        }
        if with_directions and self.model_directions is not None and len(self.model_directions):
            inputs |= {
                "model_directions": self.model_directions,
                "measured_directions": self.measured_directions,
                "direction_weights": self.direction_weights,
            }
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


ORTHONORMALITY_TOLERANCE = 1e-9
"""How far from the identity R^T R of a start pose may be (largest entry). Rounding leaves a rotation computed in
float64 orthonormal to about 1e-16 per operation, so even thousands of compositions stay below 1e-12; anything past
1e-9 is not rounding but a matrix that is not a rotation: scaled, sheared, or written with too few digits (the
3DMatch demo's gt.npy is off by 7e-5). kiss-icp's Sophus aborts the process beyond about 1e-5."""


def check_pose(T, name: str = "init") -> np.ndarray:
    """A 4x4 rigid transform as a float array, or InvalidInputError saying what is wrong with it."""
    try:
        array = np.asarray(T, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{name} must be a 4x4 array of numbers; got {type(T).__name__}") from None
    if array.shape != (4, 4):
        raise InvalidInputError(f"{name} must be a 4x4 homogeneous transform; got shape {array.shape}")
    if not np.isfinite(array).all():
        raise InvalidInputError(f"{name} has NaN or infinite entries at {np.argwhere(~np.isfinite(array)).tolist()}")
    if not np.array_equal(array[3], [0.0, 0.0, 0.0, 1.0]):
        raise InvalidInputError(f"{name} must have the bottom row (0, 0, 0, 1) exactly; got {array[3].tolist()}")
    R = array[:3, :3]
    rank = int(np.linalg.matrix_rank(R))
    if rank < 3:
        raise InvalidInputError(f"{name}'s rotation block is singular (rank {rank}), not a rotation")
    determinant = float(np.linalg.det(R))
    if determinant < 0:
        raise InvalidInputError(
            f"{name}'s rotation block has determinant {determinant:.3g}: a reflection, not a rotation"
        )
    deviation = float(np.abs(R.T @ R - np.eye(3)).max())
    if deviation > ORTHONORMALITY_TOLERANCE:
        raise InvalidInputError(
            f"{name} is not rigid: R^T R differs from the identity by {deviation:.2g} (more than "
            f"{ORTHONORMALITY_TOLERANCE:g}), as for a scaled or sheared matrix, or one written with too few digits; "
            f"if it should be a rotation, project it onto the nearest one (estimators.geometry.nearest_rigid)"
        )
    return array


def real_option(
    owner: str, name: str, value, valid: Callable[[float], bool], expected: str, optional: bool = False
) -> float | None:
    """`value` as a float when it is a finite real number for which `valid` holds (or None, when `optional`), else
    InvalidInputError naming `owner` and the option."""
    if value is None and optional:
        return None
    if isinstance(value, bool) or not isinstance(value, Real) or not math.isfinite(value) or not valid(float(value)):
        raise InvalidInputError(f"{owner}: {name} must be {expected}{' or None' if optional else ''}; got {value!r}")
    return float(value)


def positive_option(owner: str, name: str, value) -> float | None:
    """A length or distance option: a finite number > 0, or None for the front-end's default."""
    return real_option(owner, name, value, lambda v: v > 0, "a finite number > 0", optional=True)


def int_option(owner: str, name: str, value, minimum: int) -> int:
    """`value` when it is an integer >= `minimum` (not a bool, not a float), else InvalidInputError."""
    if isinstance(value, bool) or not isinstance(value, Integral) or value < minimum:
        raise InvalidInputError(f"{owner}: {name} must be an integer >= {minimum}; got {value!r}")
    return int(value)


def bool_option(owner: str, name: str, value) -> bool:
    if not isinstance(value, bool | np.bool_):
        raise InvalidInputError(f"{owner}: {name} must be True or False; got {value!r}")
    return bool(value)


def shrink_option(owner: str, value) -> float | None:
    """The gate shrink factor: > 1, or None for a fixed gate. The next gate is shrink x the RMS of the pairs inside
    the current one, which is below the current gate; at shrink <= 1 the gate would therefore fall every iteration,
    whatever the residual, to min_gate."""
    return real_option(owner, "shrink", value, lambda v: v > 1, "a finite number > 1", optional=True)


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
    from rigidbench.estimators.geometry import pose_errors

    rotation, translation = pose_errors(delta, np.eye(4))
    return float(rotation), float(translation)
