"""The scale-free sufficient statistics that every built-in estimator solves from (docs/design.md, Sec. 8).

With point weights b and direction weights a, the cost E = sum a |R n0 - n|^2 + sum b |R p0 + t - p|^2 depends on
the points through their weighted centroids and the cross-covariance of the centred points, and on the
directions through sum a n0 n^T. Computed naively these sums overflow, underflow or cancel: squares of coordinates
of 1e200, weights of 1e-200, one weight of 1e45 beside weights of 1, clouds 1e6 away from the origin. So:

- coordinates are taken about a reference point of each cloud and divided by the problem's extent L (the
  largest coordinate difference from the reference, over both clouds), so that every scaled coordinate is at
  most 1 and no square can overflow or underflow whatever the units;
- the reference point is the heaviest point (the first point for equal weights): a point that carries most of
  the weight then contributes exactly zero instead of a rounding residue, and the centring correction is small;
  a problem whose weighted centroid lies far from that point (relative to its spread) is taken again about the
  centroid, so that centring costs less than a digit;
- point weights are divided by their largest, and the point and direction terms of the cost by the larger of
  b_max L^2 and a_max (`point_share` is the points' share, in [0, 1]), computed in logarithms: the minimiser is
  unchanged (E is scaled by a positive constant), and a term too small to matter in double precision underflows
  to zero instead of overflowing the other.

The minimiser is invariant to scaling all weights and to scaling both clouds; so are these statistics, up to
the exact powers of two of the scaling.
"""

import dataclasses
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .errors import InvalidInputError, batch_location

SAFE_SCALE = (1e-100, 1e100)
"""Problems with equal weights whose extent L lies in this range keep their coordinates and divide the sums by L
and L^2: squares of coordinates up to 1e100 summed over up to 1e100 points stay within double precision's normal
range. Unequal weights scale the coordinates first: a tiny weight times a tiny square could underflow."""

CHUNK = 4096
"""Sums over more points (or directions) than this are taken CHUNK terms at a time and the partial sums added in
order, on both paths (`compiled.sums` too): the rounding of a sum then grows with CHUNK plus the number of chunks,
not with the number of terms (`conditioning.summation_depth`), whatever order BLAS adds a chunk's terms in."""

FAR_FROM_REFERENCE = 4.0
"""Moments are taken again about the weighted centroid when the squared distance from the reference point to the
centroid exceeds this many times the points' mean squared spread: centring then loses at most log10(5) digits."""


@dataclass(frozen=True)
class Moments:
    """Weighted sums of a batch of problems in the scaled frame x = (p - o) / L of each cloud.

    Weights are b = b_given / max(b_given) for the points; the cross-covariance H, the quantity the rotation
    maximises tr(R^T H) of, is `point_share` times the centred point cross-covariance plus the direction term.
    """

    point_weight: np.ndarray  # W = sum b, shape (...)
    model_origin: np.ndarray  # o0, (..., 3), in the given units
    measured_origin: np.ndarray  # o, (..., 3)
    scale: np.ndarray  # L, (...): scaled coordinates are (p - o) / L, each at most 1 in magnitude
    model_sum: np.ndarray  # sum b x0, (..., 3)
    measured_sum: np.ndarray  # sum b x, (..., 3)
    model_square: np.ndarray  # sum b |x0|^2, (...)
    measured_square: np.ndarray  # sum b |x|^2, (...)
    cross: np.ndarray  # sum b x0 x^T (model by measured), (..., 3, 3)
    point_share: np.ndarray  # b_max L^2 / max(b_max L^2, a_max), (...)
    direction_scale: np.ndarray  # 1 / max(b_max L^2, a_max), (...): a = a_given times this
    direction_cross: np.ndarray  # sum a n0 n^T, (..., 3, 3)
    direction_weight: np.ndarray  # sum a (the same scaled weights), (...)
    features: int  # points plus directions per problem: how many terms each sum adds

    @property
    def model_centroid(self) -> np.ndarray:
        return self.model_origin + self.scale[..., None] * self.model_sum / self.point_weight[..., None]

    @property
    def measured_centroid(self) -> np.ndarray:
        return self.measured_origin + self.scale[..., None] * self.measured_sum / self.point_weight[..., None]

    @cached_property
    def centred_cross(self) -> np.ndarray:
        """point_share sum b (x0 - c0)(x - c)^T: the points' cross-covariance about their weighted centroids."""
        correction = self.model_sum[..., :, None] * self.measured_sum[..., None, :] / self.point_weight[..., None, None]
        return self.point_share[..., None, None] * (self.cross - correction)

    @cached_property
    def cross_covariance(self) -> np.ndarray:
        """H = point_share sum b (x0 - c0)(x - c)^T + sum a n0 n^T: what the rotation of the joint cost maximises."""
        return self.centred_cross + self.direction_cross

    @cached_property
    def cross_magnitude(self) -> np.ndarray:
        """A bound on sum |term| over the terms of any entry of H: the scale of H's rounding, whatever cancels.

        By Cauchy-Schwarz, sum b |x0_i x_j| <= sqrt(sum b |x0|^2 sum b |x|^2); the centring correction adds
        |sum b x0| |sum b x| / W, and each unit direction pair at most its weight.
        """
        points = np.sqrt(self.model_square) * np.sqrt(self.measured_square)  # the product could underflow
        correction = np.linalg.norm(self.model_sum, axis=-1) * np.linalg.norm(self.measured_sum, axis=-1)
        return self.point_share * (points + correction / self.point_weight) + self.direction_weight

    def translation(self, R: np.ndarray) -> np.ndarray:
        """The least-squares translation for a given rotation: t = c - R c0 (centroids of the points)."""
        return self.measured_centroid - (R @ self.model_centroid[..., None])[..., 0]

    @classmethod
    def of(cls, problem) -> "Moments":
        """The moments of a validated `Problem`; InvalidInputError if a coordinate is not finite."""
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # each case is handled where it arises
            heaviest = np.argmax(problem.point_weights, axis=-1)  # the first of the largest weights
            model_origin = _row(problem.model_points, heaviest)
            measured_origin = _row(problem.measured_points, heaviest)
            moments = cls._about(problem, model_origin, measured_origin, None)
            far = moments._far_from_reference()
            if not far.any():
                return moments
            # Again about the centroid, with the same scale, for the problems that need it.
            if far.ndim == 0:
                return cls._about(problem, moments.model_centroid, moments.measured_centroid, moments.scale)
            subset = dataclasses.replace(problem, **{f: getattr(problem, f)[far] for f in _PER_PROBLEM})
            again = cls._about(subset, moments.model_centroid[far], moments.measured_centroid[far], moments.scale[far])
        merged = {}
        for name in _ARRAY_FIELDS:
            value = getattr(moments, name).copy()
            value[far] = getattr(again, name)
            merged[name] = value
        return cls(**merged, features=moments.features)

    @classmethod
    def _about(cls, problem, model_origin, measured_origin, scale) -> "Moments":
        batch_shape = problem.batch_shape
        model = problem.model_points - model_origin[..., None, :]
        measured = problem.measured_points - measured_origin[..., None, :]
        weights = problem.point_weights
        b_max = weights.max(axis=-1)
        uniform = bool((weights.min(axis=-1) == b_max).all())  # then b = 1 exactly: no products with it
        b = np.ones_like(b_max)[..., None] if uniform else weights / b_max[..., None]
        if scale is None:
            scale = np.maximum(_extent(model), _extent(measured))  # NaN where a coordinate is NaN
            if not np.isfinite(scale).all():
                _raise_non_finite(problem, ~np.isfinite(scale))
            if not uniform and weights.min() == 0:  # points without weight (masked ones) do not set the scale
                used = b > 0
                scale = np.maximum(_extent(model, used), _extent(measured, used))
        unit_scale = np.where(scale > 0, scale, 1.0)  # coincident points: nothing to scale
        # Dividing the sums by L^2 instead of the coordinates by L saves two passes over large clouds; only where
        # squares could leave the normal range are the coordinates themselves scaled first.
        in_range = ((unit_scale > SAFE_SCALE[0]) & (unit_scale < SAFE_SCALE[1])).all()
        coordinates_scaled = not (uniform and in_range)  # unequal weights times squares could underflow
        if coordinates_scaled:
            model = model / unit_scale[..., None, None]
            measured = measured / unit_scale[..., None, None]
        linear = 1.0 if coordinates_scaled else unit_scale
        quadratic = 1.0 if coordinates_scaled else unit_scale**2
        # The points' terms are of order b_max L^2, the directions' of order a_max; divide both by the larger.
        log_points = np.log(b_max) + 2 * np.log(scale)
        a_max = problem.direction_weights.max(axis=-1, initial=0.0)
        log_directions = np.log(a_max)
        log_total = np.maximum(log_points, log_directions)
        # Both terms zero (coincident points, no directions): H is zero anyway.
        point_share = np.where(log_total > -np.inf, np.exp(log_points - log_total), 1.0)
        direction_scale = np.where(a_max > 0, np.exp(log_directions - log_total) / np.where(a_max > 0, a_max, 1), 0)
        a = problem.direction_weights * direction_scale[..., None]
        directions = (problem.model_directions, problem.measured_directions)
        direction_cross, direction_weight = _in_chunks(_direction_sums, directions, a)
        if uniform:
            sums = _in_chunks(_uniform_sums, (model, measured))
        else:
            sums = _in_chunks(_weighted_sums, (model, measured), b)
        count, model_sum, measured_sum, model_square, measured_square, cross = sums
        return cls(
            point_weight=np.broadcast_to(count, batch_shape).astype(float) if uniform else count,
            model_origin=np.asarray(model_origin, dtype=float),
            measured_origin=np.asarray(measured_origin, dtype=float),
            scale=np.asarray(scale, dtype=float),
            model_sum=model_sum / np.asarray(linear)[..., None],
            measured_sum=measured_sum / np.asarray(linear)[..., None],
            model_square=model_square / quadratic,
            measured_square=measured_square / quadratic,
            cross=cross / np.asarray(quadratic)[..., None, None],
            point_share=np.asarray(point_share, dtype=float),
            direction_scale=np.asarray(direction_scale, dtype=float),
            direction_cross=direction_cross.reshape((*batch_shape, 3, 3)),
            direction_weight=direction_weight,
            features=problem.model_points.shape[-2] + problem.model_directions.shape[-2],
        )

    def _far_from_reference(self) -> np.ndarray:
        centroid = np.einsum("...i,...i->...", self.model_sum, self.model_sum) / self.point_weight**2
        spread = self.model_square / self.point_weight - centroid
        measured = np.einsum("...i,...i->...", self.measured_sum, self.measured_sum) / self.point_weight**2
        measured_spread = self.measured_square / self.point_weight - measured
        return (centroid > FAR_FROM_REFERENCE * spread) | (measured > FAR_FROM_REFERENCE * measured_spread)


def _extent(points: np.ndarray, used: np.ndarray | None = None) -> np.ndarray:
    """max |coordinate| per problem (over the `used` points); NaN if any coordinate considered is NaN."""
    if points.shape[-2] == 0:
        return np.zeros(points.shape[:-2])
    if used is None:  # two flat reductions, no temporary array
        return np.maximum(points.max(axis=(-2, -1)), -points.min(axis=(-2, -1)))
    return np.where(used, np.abs(points).max(axis=-1), 0.0).max(axis=-1)


def _in_chunks(sums, coordinates: tuple[np.ndarray, ...], weights: np.ndarray | None = None):
    """`sums(*coordinates[, weights])` over the features (axis -2 of the coordinates, -1 of the weights), taken
    CHUNK features at a time with the partial results added in order (see CHUNK); tuples of results add entrywise."""
    count = coordinates[0].shape[-2]
    if count <= CHUNK:
        return sums(*coordinates) if weights is None else sums(*coordinates, weights)
    total = None
    for start in range(0, count, CHUNK):
        part = tuple(c[..., start : start + CHUNK, :] for c in coordinates)
        part = sums(*part) if weights is None else sums(*part, weights[..., start : start + CHUNK])
        if total is None:
            total = part
        elif isinstance(part, tuple):
            total = tuple(t + p for t, p in zip(total, part, strict=True))
        else:
            total = total + part
    return total


def _direction_sums(model_directions: np.ndarray, measured_directions: np.ndarray, a: np.ndarray) -> tuple:
    """(sum a n0 n^T, sum a)."""
    return np.swapaxes(model_directions * a[..., None], -1, -2) @ measured_directions, a.sum(axis=-1)


def _uniform_sums(model: np.ndarray, measured: np.ndarray) -> tuple:
    """(W, sum x0, sum x, sum |x0|^2, sum |x|^2, sum x0 x^T) with every weight 1: matrix products and dots."""
    ones = _ones(model.shape[-2])
    squares = (
        (np.vdot(model, model), np.vdot(measured, measured))
        if model.ndim == 2
        else (np.einsum("...ni,...ni->...", model, model), np.einsum("...ni,...ni->...", measured, measured))
    )
    return (
        float(model.shape[-2]),
        np.swapaxes(model, -1, -2) @ ones,
        np.swapaxes(measured, -1, -2) @ ones,
        np.asarray(squares[0]),
        np.asarray(squares[1]),
        np.swapaxes(model, -1, -2) @ measured,
    )


def _weighted_sums(model: np.ndarray, measured: np.ndarray, b: np.ndarray) -> tuple:
    """The same sums with weights b; each weight multiplies first, so a weightless far point adds 0, not 0 * inf."""
    weighted = model * b[..., None]
    weighted_measured = measured * b[..., None]
    model_sum = (np.swapaxes(model, -1, -2) @ b[..., None])[..., 0]
    measured_sum = (np.swapaxes(measured, -1, -2) @ b[..., None])[..., 0]
    squares = np.einsum("...ni,...ni->...", weighted, model), np.einsum("...ni,...ni->...", weighted_measured, measured)
    return b.sum(axis=-1), model_sum, measured_sum, *squares, np.swapaxes(weighted, -1, -2) @ measured


_ONES = np.ones(0)


def _ones(count: int) -> np.ndarray:
    """A read-only vector of ones, shared between calls: sums as matrix-vector products need one."""
    global _ONES
    if len(_ONES) < count:
        _ONES = np.ones(max(count, 2 * len(_ONES)))
        _ONES.flags.writeable = False
    return _ONES[:count]


def _row(points: np.ndarray, index: np.ndarray) -> np.ndarray:
    """points[..., index, :] per problem."""
    if points.ndim == 2:
        return points[int(index)]
    return np.take_along_axis(points, index[..., None, None], axis=-2)[..., 0, :]


def _raise_non_finite(problem, bad: np.ndarray) -> None:
    for name in ("model_points", "measured_points"):
        array = getattr(problem, name)
        finite = np.isfinite(array).reshape((*problem.batch_shape, -1)).all(axis=-1)
        if not finite.all():
            raise InvalidInputError(
                f"{batch_location(~finite, problem.batch_shape)}{name} contain NaN or infinite values"
            )
    raise InvalidInputError(
        f"{batch_location(bad, problem.batch_shape)}the coordinates are too large: their differences overflow "
        f"double precision (the supported range is |coordinate| <= {np.finfo(float).max / 2:.3g})"
    )


_PER_PROBLEM = (
    "model_points",
    "measured_points",
    "model_directions",
    "measured_directions",
    "point_weights",
    "direction_weights",
)
_ARRAY_FIELDS = tuple(f.name for f in dataclasses.fields(Moments) if f.name != "features")
