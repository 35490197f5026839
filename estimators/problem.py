"""Validation of estimator inputs, and the sufficient statistics every built-in solves from.

`validate` turns whatever the caller passed into a `Problem` of float64 arrays with one common batch shape, or
raises `InvalidInputError` naming the argument, what is wrong and, in a batch, the first problem affected.
`Moments` are the weighted sums that all the built-in estimators reduce to (DESIGN.md, Performance); they are
taken about a reference point of each cloud (its first point) rather than the world origin, so coordinates
far from the origin (georeferenced scans) keep the accuracy of the centred problem, and they come from one
BLAS product per feature type.
"""

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .errors import DegenerateInputError, InvalidInputError, batch_location

DIRECTION_UNIT_TOLERANCE = 1e-6
"""Direction vectors whose length differs from 1 by more than this are rejected, not silently normalised."""

DEGENERACY_TOLERANCE = 1e-12
"""A feature set is degenerate (rotation undetermined) when the second invariant of its scatter, roughly the
ratio of the second-largest to the largest eigenvalue, is at most this. At that ratio rounding alone already
moves the rotation about the dominant axis by about 1e-4 rad."""


@dataclass(frozen=True)
class Problem:
    """Validated inputs: float64 arrays broadcast to one batch shape (possibly empty)."""

    model_points: np.ndarray  # (..., N, 3)
    measured_points: np.ndarray  # (..., N, 3)
    model_directions: np.ndarray  # (..., M, 3), M may be 0
    measured_directions: np.ndarray  # (..., M, 3)
    point_weights: np.ndarray  # (..., N)
    direction_weights: np.ndarray  # (..., M)

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return self.model_points.shape[:-2]

    @property
    def has_directions(self) -> bool:
        return self.model_directions.shape[-2] > 0

    @cached_property
    def moments(self) -> "Moments":
        return Moments.of(self)


def _as_float_array(value, name: str) -> np.ndarray:
    try:
        array = np.asarray(value)
    except Exception as error:  # ragged lists and the like
        raise InvalidInputError(f"{name} could not be read as an array: {error}") from None
    if array.dtype.kind not in "biuf":
        raise InvalidInputError(f"{name} must hold real numbers; got dtype {array.dtype}")
    return array.astype(np.float64, copy=False)


def _vectors(value, name: str) -> np.ndarray:
    array = _as_float_array(value, name)
    if array.ndim < 2 or array.shape[-1] != 3:
        raise InvalidInputError(f"{name} must have shape (..., count, 3); got {array.shape}")
    return array


def _require_finite(array: np.ndarray, name: str, batch_shape: tuple[int, ...]) -> None:
    """`array` has shape batch_shape + item shape."""
    finite = np.isfinite(array)
    if finite.all():
        return
    bad = ~finite.reshape((*batch_shape, -1)).all(axis=-1)
    raise InvalidInputError(f"{batch_location(bad, batch_shape)}{name} contain NaN or infinite values")


def _weights(value, name: str, count: int, batch_shape: tuple[int, ...]) -> np.ndarray:
    if value is None:
        return np.ones((*batch_shape, count))
    weights = _as_float_array(value, name)
    if weights.ndim == 0 or weights.shape[-1] != count:
        raise InvalidInputError(f"{name} must have shape (..., {count}) to match the features; got {weights.shape}")
    try:
        weights = np.broadcast_to(weights, (*batch_shape, count))
    except ValueError:
        raise InvalidInputError(
            f"{name} of shape {weights.shape} do not broadcast to the batch shape {batch_shape}"
        ) from None
    _require_finite(weights, name, batch_shape)
    negative = (weights < 0).any(axis=-1)
    if negative.any():
        raise InvalidInputError(f"{batch_location(negative, batch_shape)}{name} must not be negative")
    if count and (all_zero := ~(weights > 0).any(axis=-1)).any():
        raise InvalidInputError(
            f"{batch_location(all_zero, batch_shape)}{name} are all zero: give at least one feature a positive weight"
        )
    return weights


def validate(
    model_points,
    measured_points,
    *,
    model_directions=None,
    measured_directions=None,
    point_weights=None,
    direction_weights=None,
    supports_directions: bool = True,
    supports_weights: bool = True,
    estimator: str = "this estimator",
) -> Problem:
    """Check and normalise estimator inputs, raising `InvalidInputError` with an actionable message."""
    model = _vectors(model_points, "model_points")
    measured = _vectors(measured_points, "measured_points")
    if model.shape[-2] != measured.shape[-2]:
        raise InvalidInputError(
            f"model_points and measured_points must pair up: {model.shape[-2]} model points "
            f"but {measured.shape[-2]} measured points"
        )
    if (model_directions is None) != (measured_directions is None):
        raise InvalidInputError("give model_directions and measured_directions together, or neither")
    if direction_weights is not None and model_directions is None:
        raise InvalidInputError("direction_weights were given without directions")
    if model_directions is not None:
        if not supports_directions:
            raise InvalidInputError(f"{estimator} takes points only; it does not accept direction features")
        model_dirs = _vectors(model_directions, "model_directions")
        measured_dirs = _vectors(measured_directions, "measured_directions")
        if model_dirs.shape[-2] != measured_dirs.shape[-2]:
            raise InvalidInputError(
                f"model_directions and measured_directions must pair up: {model_dirs.shape[-2]} model "
                f"but {measured_dirs.shape[-2]} measured directions"
            )
    else:
        model_dirs = measured_dirs = np.zeros((*model.shape[:-2], 0, 3))

    arrays = {
        "model_points": model,
        "measured_points": measured,
        "model_directions": model_dirs,
        "measured_directions": measured_dirs,
    }
    try:
        batch_shape = np.broadcast_shapes(*(a.shape[:-2] for a in arrays.values()))
    except ValueError:
        shapes = ", ".join(f"{k} {v.shape}" for k, v in arrays.items())
        raise InvalidInputError(f"the leading (batch) dimensions do not broadcast: {shapes}") from None
    for name, array in arrays.items():
        arrays[name] = np.broadcast_to(array, batch_shape + array.shape[-2:])
        _require_finite(arrays[name], name, batch_shape)

    n_points, n_directions = model.shape[-2], model_dirs.shape[-2]
    point_w = _weights(point_weights, "point_weights", n_points, batch_shape)
    direction_w = _weights(direction_weights, "direction_weights", n_directions, batch_shape)
    if not supports_weights:
        for name, weights in (("point_weights", point_w), ("direction_weights", direction_w)):
            uneven = (weights != weights[..., :1]).any(axis=-1) if weights.shape[-1] else np.zeros(batch_shape, bool)
            if uneven.any():
                raise InvalidInputError(
                    f"{batch_location(uneven, batch_shape)}{estimator} does not support weights; "
                    f"{name} must be equal within each problem"
                )

    for name in ("model_directions", "measured_directions"):
        lengths = np.linalg.norm(arrays[name], axis=-1)
        off_unit = (np.abs(lengths - 1) > DIRECTION_UNIT_TOLERANCE).any(axis=-1)
        if off_unit.any():
            raise InvalidInputError(
                f"{batch_location(off_unit, batch_shape)}{name} must be unit vectors (|n| within "
                f"{DIRECTION_UNIT_TOLERANCE:g} of 1); normalise them first"
            )
    return Problem(point_weights=point_w, direction_weights=direction_w, **arrays)


def _weighted_gram(features: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """sum_i w_i f_i f_i^T over the second-to-last axis, as one (batched) BLAS product."""
    return np.swapaxes(features * weights[..., None], -1, -2) @ features


@dataclass(frozen=True)
class Moments:
    """Weighted sufficient statistics of a batch of problems.

    Point sums are about reference origins o0 (model) and o (measured), the first point of each cloud:
    x0 = p0 - o0 and x = p - o. With point weights b and direction weights a:
    """

    point_weight: np.ndarray  # W = sum b, shape (...)
    model_origin: np.ndarray  # o0, (..., 3)
    measured_origin: np.ndarray  # o, (..., 3)
    model_sum: np.ndarray  # sum b x0, (..., 3)
    measured_sum: np.ndarray  # sum b x, (..., 3)
    model_scatter: np.ndarray  # sum b x0 x0^T, (..., 3, 3)
    measured_scatter: np.ndarray  # sum b x x^T
    cross: np.ndarray  # sum b x0 x^T (model by measured)
    direction_cross: np.ndarray  # sum a n0 n^T
    direction_model_scatter: np.ndarray  # sum a n0 n0^T
    direction_measured_scatter: np.ndarray  # sum a n n^T

    @classmethod
    def of(cls, problem: Problem) -> "Moments":
        model_origin = problem.model_points[..., 0, :]
        measured_origin = problem.measured_points[..., 0, :]
        batch_shape = problem.batch_shape
        stacked = np.concatenate(
            [
                problem.model_points - model_origin[..., None, :],
                problem.measured_points - measured_origin[..., None, :],
                np.ones((*batch_shape, problem.model_points.shape[-2], 1)),
            ],
            axis=-1,
        )
        gram = _weighted_gram(stacked, problem.point_weights)
        directions = np.concatenate([problem.model_directions, problem.measured_directions], axis=-1)
        direction_gram = _weighted_gram(directions, problem.direction_weights)
        return cls(
            point_weight=gram[..., 6, 6],
            model_origin=model_origin,
            measured_origin=measured_origin,
            model_sum=gram[..., :3, 6],
            measured_sum=gram[..., 3:6, 6],
            model_scatter=gram[..., :3, :3],
            measured_scatter=gram[..., 3:6, 3:6],
            cross=gram[..., :3, 3:6],
            direction_cross=direction_gram[..., :3, 3:],
            direction_model_scatter=direction_gram[..., :3, :3],
            direction_measured_scatter=direction_gram[..., 3:, 3:],
        )

    @property
    def model_centroid(self) -> np.ndarray:
        return self.model_origin + self.model_sum / self.point_weight[..., None]

    @property
    def measured_centroid(self) -> np.ndarray:
        return self.measured_origin + self.measured_sum / self.point_weight[..., None]

    def _centred(self, matrix: np.ndarray, left: np.ndarray, right: np.ndarray) -> np.ndarray:
        return matrix - left[..., :, None] * right[..., None, :] / self.point_weight[..., None, None]

    @property
    def centred_cross(self) -> np.ndarray:
        """sum b (p0 - c0)(p - c)^T about the weighted centroids."""
        return self._centred(self.cross, self.model_sum, self.measured_sum)

    @property
    def centred_model_scatter(self) -> np.ndarray:
        return self._centred(self.model_scatter, self.model_sum, self.model_sum)

    @property
    def centred_measured_scatter(self) -> np.ndarray:
        return self._centred(self.measured_scatter, self.measured_sum, self.measured_sum)

    def translation(self, R: np.ndarray) -> np.ndarray:
        """The least-squares translation for a given rotation: t = c - R c0 (centroids of the points)."""
        return self.measured_centroid - (R @ self.model_centroid[..., None])[..., 0]


def rank_below_two(scatter: np.ndarray, tolerance: float = DEGENERACY_TOLERANCE) -> np.ndarray:
    """True where a symmetric positive semi-definite 3x3 scatter has (numerically) rank below 2.

    Uses the invariants e2 = sum of the principal 2x2 minors and tr: for eigenvalues l1 >= l2 >= l3,
    e2 / tr^2 is about (l2 + l3) / l1, scale free and cheap for any batch.
    """
    s = scatter
    trace = np.trace(s, axis1=-2, axis2=-1)
    e2 = (
        s[..., 0, 0] * s[..., 1, 1]
        - s[..., 0, 1] * s[..., 1, 0]
        + s[..., 0, 0] * s[..., 2, 2]
        - s[..., 0, 2] * s[..., 2, 0]
        + s[..., 1, 1] * s[..., 2, 2]
        - s[..., 1, 2] * s[..., 2, 1]
    )
    return e2 <= tolerance * trace**2


def require_determined(problem: Problem) -> None:
    """Raise `DegenerateInputError` unless the features determine one rigid transform.

    The translation needs a point; the rotation needs the model features and the measured features each to
    span at least two directions (centred points together with direction vectors), and their cross-covariance
    H to have rank two, so that no rotation about a line leaves the cost unchanged.
    """
    batch_shape = problem.batch_shape
    if problem.model_points.shape[-2] == 0:
        raise DegenerateInputError("no points: the translation is not determined without at least one point")
    m = problem.moments
    sides = {
        "model": m.centred_model_scatter + m.direction_model_scatter,
        "measured": m.centred_measured_scatter + m.direction_measured_scatter,
    }
    for side, scatter in sides.items():
        flat = rank_below_two(scatter)
        if flat.any():
            raise DegenerateInputError(
                f"{batch_location(flat, batch_shape)}the {side} features do not determine the rotation: the "
                f"points are collinear or coincident (fewer than three non-collinear points) and no direction "
                f"lies off their line. Add a point off the line or a direction feature."
            )
    H = m.centred_cross + m.direction_cross
    # H^T H has the squared singular values of H, so the tolerance is squared too.
    singular = rank_below_two(np.swapaxes(H, -1, -2) @ H, DEGENERACY_TOLERANCE**2)
    if singular.any():
        raise DegenerateInputError(
            f"{batch_location(singular, batch_shape)}the cross-covariance of model and measured features has "
            f"rank below two, so a family of rotations fits equally well"
        )
