"""Validation of estimator inputs, and the sufficient statistics every built-in solves from.

`validate` turns whatever the caller passed into a `Problem` of float64 arrays with one common batch shape, or
raises `InvalidInputError` naming the argument, what is wrong and, in a batch, the first problem affected.
`Moments` are the weighted sums that all the built-in estimators reduce to (DESIGN.md, Performance); they are
taken about a reference point of each cloud (its first point) rather than the world origin, so coordinates
far from the origin (georeferenced scans) keep the accuracy of the centred problem, and they come from one
BLAS product per feature type.
"""

import dataclasses
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .errors import DegenerateInputError, InvalidInputError, batch_location

DIRECTION_UNIT_TOLERANCE = 1e-6
"""Direction vectors whose length differs from 1 by more than this are rejected, not silently normalised."""

SUSPICIOUS = 1e-3
"""Problems whose cross-covariance has s2 / s1 below this get the full degeneracy check of each side."""

DEGENERACY_TOLERANCE = 1e-10
"""A feature set is degenerate (rotation undetermined) when the second invariant of its scatter, roughly the
ratio of the second-largest to the largest eigenvalue, is at most this. Near that ratio the rotation about
the dominant axis is fixed only to about eps / ratio = 2e-6 rad by double precision; closer to the limit an
estimator would return a rotation whose error is rounding, so the features count as degenerate."""


@dataclass(frozen=True)
class Problem:
    """Validated inputs: float64 arrays broadcast to one batch shape (possibly empty)."""

    model_points: np.ndarray  # (..., N, 3)
    measured_points: np.ndarray  # (..., N, 3)
    model_directions: np.ndarray  # (..., M, 3), M may be 0
    measured_directions: np.ndarray  # (..., M, 3)
    point_weights: np.ndarray  # (..., N)
    direction_weights: np.ndarray  # (..., M)
    unit_point_weights: bool = False  # the caller gave no point weights: all are 1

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
        return np.broadcast_to(1.0, (*batch_shape, count))  # a read-only view: no allocation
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
    has_directions = model_directions is not None
    if has_directions:
        if not supports_directions:
            raise InvalidInputError(f"{estimator} takes points only; it does not accept direction features")
        model_dirs = _vectors(model_directions, "model_directions")
        measured_dirs = _vectors(measured_directions, "measured_directions")
        if model_dirs.shape[-2] != measured_dirs.shape[-2]:
            raise InvalidInputError(
                f"model_directions and measured_directions must pair up: {model_dirs.shape[-2]} model "
                f"but {measured_dirs.shape[-2]} measured directions"
            )
        arrays = {
            "model_points": model,
            "measured_points": measured,
            "model_directions": model_dirs,
            "measured_directions": measured_dirs,
        }
    else:
        arrays = {"model_points": model, "measured_points": measured}
    try:
        batch_shape = np.broadcast_shapes(*(a.shape[:-2] for a in arrays.values()))
    except ValueError:
        shapes = ", ".join(f"{k} {v.shape}" for k, v in arrays.items())
        raise InvalidInputError(f"the leading (batch) dimensions do not broadcast: {shapes}") from None
    for name, array in arrays.items():
        if array.shape[:-2] != batch_shape:
            arrays[name] = np.broadcast_to(array, batch_shape + array.shape[-2:])
    if not has_directions:
        arrays["model_directions"] = arrays["measured_directions"] = np.zeros((*batch_shape, 0, 3))
    # Points are checked for NaN and infinity through their moments (`Moments.of`), which saves a pass over
    # large clouds; directions are checked here, then for unit length.
    n_points, n_directions = model.shape[-2], arrays["model_directions"].shape[-2]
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
    if has_directions:
        for name in ("model_directions", "measured_directions"):
            _require_finite(arrays[name], name, batch_shape)
            squared = np.einsum("...i,...i->...", arrays[name], arrays[name])
            off_unit = (np.abs(np.sqrt(squared) - 1) > DIRECTION_UNIT_TOLERANCE).any(axis=-1)
            if off_unit.any():
                raise InvalidInputError(
                    f"{batch_location(off_unit, batch_shape)}{name} must be unit vectors (|n| within "
                    f"{DIRECTION_UNIT_TOLERANCE:g} of 1); normalise them first"
                )
    return Problem(
        point_weights=point_w, direction_weights=direction_w, unit_point_weights=point_weights is None, **arrays
    )


FAR_FROM_ORIGIN = 4.0
"""Moments are taken about the world origin unless a cloud's squared centroid distance exceeds this many times
its mean squared spread; then about its approximate centroid, so cancellation in the centring costs less than
a digit (georeferenced scans, offsets of 1e6 with millimetre noise)."""


@dataclass(frozen=True)
class Moments:
    """Weighted sufficient statistics of a batch of problems.

    With point weights b and direction weights a, and x0 = p0 - o0, x = p - o the points about reference
    origins o0 (model) and o (measured): the world origin, or the approximate centroid for a problem far
    from it (FAR_FROM_ORIGIN). Each product is one batched BLAS call over the features.
    """

    point_weight: np.ndarray  # W = sum b, shape (...)
    model_origin: np.ndarray  # o0, (..., 3)
    measured_origin: np.ndarray  # o, (..., 3)
    model_sum: np.ndarray  # sum b x0, (..., 3)
    measured_sum: np.ndarray  # sum b x, (..., 3)
    model_square: np.ndarray  # sum b |x0|^2, (...)
    measured_square: np.ndarray  # sum b |x|^2, (...)
    cross: np.ndarray  # sum b x0 x^T (model by measured), (..., 3, 3)
    direction_cross: np.ndarray  # sum a n0 n^T

    @classmethod
    def of(cls, problem: Problem) -> "Moments":
        """The moments of a validated problem; InvalidInputError if a coordinate is NaN or infinite."""
        with np.errstate(over="ignore", invalid="ignore"):  # non-finite input is reported just below
            raw = cls._about(problem, None, None)
        if not (np.isfinite(raw.model_square).all() and np.isfinite(raw.measured_square).all()):
            for name in ("model_points", "measured_points"):
                _require_finite(getattr(problem, name), name, problem.batch_shape)
            raise InvalidInputError("the coordinates are too large: their squares overflow double precision")
        far = raw._far_from_origin()
        if not far.any():
            return raw
        if far.ndim == 0:
            return cls._about(problem, raw.model_centroid, raw.measured_centroid)
        subset = Problem(
            **{f: getattr(problem, f)[far] for f in _ARRAY_FIELDS}, unit_point_weights=problem.unit_point_weights
        )
        shifted = cls._about(subset, raw.model_centroid[far], raw.measured_centroid[far])
        merged = {}
        for name in _MOMENT_FIELDS:
            value = getattr(raw, name).copy()
            value[far] = getattr(shifted, name)
            merged[name] = value
        return cls(**merged)

    @classmethod
    def _about(cls, problem: Problem, model_origin, measured_origin) -> "Moments":
        model, measured = problem.model_points, problem.measured_points
        batch_shape = problem.batch_shape
        if model_origin is None:
            model_origin = measured_origin = np.zeros((*batch_shape, 3))
        else:
            model = model - model_origin[..., None, :]
            measured = measured - measured_origin[..., None, :]
        # Sums over the points as matrix-vector products: much faster than strided reductions.
        if problem.unit_point_weights:
            b = _ones(model.shape[-2])
            weighted, weight = model, np.full(batch_shape, float(model.shape[-2]))
            model_square, measured_square = _sum_of_squares(model), _sum_of_squares(measured)
        else:
            b = problem.point_weights
            weighted, weight = model * b[..., None], b.sum(axis=-1)
            model_square = np.einsum("...ni,...ni,...n->...", model, model, b)
            measured_square = np.einsum("...ni,...ni,...n->...", measured, measured, b)
        if problem.has_directions:
            a = problem.direction_weights
            direction_cross = np.swapaxes(problem.model_directions * a[..., None], -1, -2) @ problem.measured_directions
        else:
            direction_cross = np.zeros((*batch_shape, 3, 3))
        return cls(
            point_weight=weight,
            model_origin=model_origin,
            measured_origin=measured_origin,
            model_sum=(np.swapaxes(model, -1, -2) @ b[..., None])[..., 0],
            measured_sum=(np.swapaxes(measured, -1, -2) @ b[..., None])[..., 0],
            model_square=model_square,
            measured_square=measured_square,
            cross=np.swapaxes(weighted, -1, -2) @ measured,
            direction_cross=direction_cross,
        )

    def _far_from_origin(self) -> np.ndarray:
        def ratio(squared_sum: np.ndarray, total: np.ndarray) -> np.ndarray:
            centroid = squared_sum / self.point_weight**2
            spread = total / self.point_weight - centroid
            return np.divide(centroid, spread, out=np.full_like(centroid, np.inf), where=spread > 0)

        model = ratio(np.einsum("...i,...i->...", self.model_sum, self.model_sum), self.model_square)
        measured = ratio(np.einsum("...i,...i->...", self.measured_sum, self.measured_sum), self.measured_square)
        return (model > FAR_FROM_ORIGIN) | (measured > FAR_FROM_ORIGIN)

    @property
    def model_centroid(self) -> np.ndarray:
        return self.model_origin + self.model_sum / self.point_weight[..., None]

    @property
    def measured_centroid(self) -> np.ndarray:
        return self.measured_origin + self.measured_sum / self.point_weight[..., None]

    def _centred(self, matrix: np.ndarray, left: np.ndarray, right: np.ndarray) -> np.ndarray:
        return matrix - left[..., :, None] * right[..., None, :] / self.point_weight[..., None, None]

    @cached_property
    def centred_cross(self) -> np.ndarray:
        """sum b (p0 - c0)(p - c)^T about the weighted centroids."""
        return self._centred(self.cross, self.model_sum, self.measured_sum)

    @cached_property
    def cross_covariance(self) -> np.ndarray:
        """H = sum b (p0 - c0)(p - c)^T + sum a n0 n^T: what the rotation of the joint cost E maximises."""
        return self.centred_cross + self.direction_cross

    def translation(self, R: np.ndarray) -> np.ndarray:
        """The least-squares translation for a given rotation: t = c - R c0 (centroids of the points)."""
        return self.measured_centroid - (R @ self.model_centroid[..., None])[..., 0]


_ONES = np.ones(0)


def _ones(count: int) -> np.ndarray:
    """A read-only vector of ones, shared between calls: sums as matrix-vector products need one."""
    global _ONES
    if len(_ONES) < count:
        _ONES = np.ones(max(count, 2 * len(_ONES)))
        _ONES.flags.writeable = False
    return _ONES[:count]


def _sum_of_squares(points: np.ndarray) -> np.ndarray:
    """sum |x|^2 per problem; one BLAS dot for a single cloud, where it is several times faster than einsum."""
    if points.ndim == 2:
        return np.asarray(np.vdot(points, points))
    return np.einsum("...ni,...ni->...", points, points)


_ARRAY_FIELDS = (
    "model_points",
    "measured_points",
    "model_directions",
    "measured_directions",
    "point_weights",
    "direction_weights",
)
_MOMENT_FIELDS = tuple(f.name for f in dataclasses.fields(Moments))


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


def cross_rank_below_two(H: np.ndarray, tolerance: float = DEGENERACY_TOLERANCE**2) -> np.ndarray:
    """True where a cross-covariance H (..., 3, 3) has (numerically) rank below 2.

    H^T H has the squared singular values of H, so the tolerance is on (s2 / s1)^2, the square of the
    tolerance on a scatter's eigenvalue ratio.
    """
    return rank_below_two(np.swapaxes(H, -1, -2) @ H, tolerance)


def require_determined(problem: Problem) -> None:
    """Raise `DegenerateInputError` unless the features determine one rigid transform.

    The translation needs a point; the rotation needs the model features to span at least two directions
    (centred points together with direction vectors) and the cross-covariance H of model and measured
    features to have rank two, so that no rotation about a line leaves the cost unchanged. (A measured side
    that spans fewer than two directions makes H rank deficient; the message then names it.)
    """
    batch_shape = problem.batch_shape
    if problem.model_points.shape[-2] == 0:
        raise DegenerateInputError("no points: the translation is not determined without at least one point")
    m = problem.moments
    # A full-rank cross-covariance H settles it for most problems. Where H is close to rank deficient, look
    # at each side's scatter: exactly collinear model points give an H whose second singular value is only
    # the noise (or the rounding of coordinates far from the origin) times the line's length.
    suspicious = cross_rank_below_two(m.cross_covariance, SUSPICIOUS**2)
    if not suspicious.any():
        return
    for side in ("model", "measured"):
        flat = rank_below_two(_feature_scatter(problem, m, side)) & suspicious
        if flat.any():
            raise DegenerateInputError(_underdetermined(side, flat, batch_shape))
    singular = cross_rank_below_two(m.cross_covariance)
    if singular.any():
        raise DegenerateInputError(
            f"{batch_location(singular, batch_shape)}the cross-covariance of model and measured features has "
            f"rank below two, so a family of rotations fits equally well"
        )


def _feature_scatter(problem: Problem, m: Moments, side: str) -> np.ndarray:
    """sum b (p - c)(p - c)^T + sum a n n^T of one side's centred points and directions."""
    points = getattr(problem, f"{side}_points") - getattr(m, f"{side}_centroid")[..., None, :]
    directions = getattr(problem, f"{side}_directions")
    weighted_points = points * problem.point_weights[..., None]
    weighted_directions = directions * problem.direction_weights[..., None]
    return (np.swapaxes(weighted_points, -1, -2) @ points) + (np.swapaxes(weighted_directions, -1, -2) @ directions)


def _underdetermined(side: str, flat: np.ndarray, batch_shape: tuple[int, ...]) -> str:
    return (
        f"{batch_location(flat, batch_shape)}the {side} features do not determine the rotation: the points are "
        f"collinear or coincident (fewer than three non-collinear points) and no direction lies off their line. "
        f"Add a point off the line or a direction feature."
    )
