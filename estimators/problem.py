"""Validation of estimator inputs: `validate` turns whatever the caller passed into a `Problem`.

A Problem holds float64 arrays with one common batch shape; anything else raises `InvalidInputError` naming the
argument, what is wrong and, in a batch, the first problem affected. Masked arrays (`numpy.ma`) are honoured: a
feature with any masked coordinate, or a masked weight, gets weight zero, which removes it from the cost exactly;
for an estimator without weights it is left out of the arrays instead, and the others keep their weights, which must
then be equal (docs/design.md, Sec. 7).
"""

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .errors import InvalidInputError, batch_location
from .moments import Moments

DIRECTION_UNIT_TOLERANCE = 1e-6
"""Direction vectors whose length differs from 1 by more than this are rejected, not silently normalised."""

MAX_BATCH_DIMENSIONS = 31
"""numpy broadcasts arrays of at most 32 dimensions (`np.broadcast`, behind `broadcast_arrays` and
`broadcast_shapes`), and validation broadcasts weights and masks of shape batch + (count,)."""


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
    def moments(self) -> Moments:
        return Moments.of(self)


def _as_float_array(value, name: str, item_dimensions: int) -> tuple[np.ndarray, np.ndarray | None]:
    """The values as float64, and for a masked array its mask (masked values read as 0, then weighted out)."""
    mask = np.ma.getmaskarray(value) if np.ma.isMaskedArray(value) else None
    try:
        array = np.asarray(np.ma.getdata(value) if mask is not None else value)
    except Exception as error:  # ragged lists and the like
        raise InvalidInputError(f"{name} could not be read as an array: {error}") from None
    if array.dtype.kind not in "biuf":
        raise InvalidInputError(f"{name} must hold real numbers; got dtype {array.dtype}")
    if array.ndim - item_dimensions > MAX_BATCH_DIMENSIONS:
        raise InvalidInputError(
            f"{name} has {array.ndim - item_dimensions} batch dimensions; at most {MAX_BATCH_DIMENSIONS} are "
            f"supported: reshape the batch to fewer dimensions"
        )
    array = array.astype(np.float64, copy=mask is not None)
    if mask is not None:
        array[mask] = 0.0
    return array, mask


def _vectors(value, name: str) -> tuple[np.ndarray, np.ndarray | None]:
    array, mask = _as_float_array(value, name, item_dimensions=2)
    if array.ndim < 2 or array.shape[-1] != 3:
        raise InvalidInputError(f"{name} must have shape (..., count, 3); got {array.shape}")
    return array, None if mask is None else mask.any(axis=-1)


def _require_finite(array: np.ndarray, name: str, batch_shape: tuple[int, ...]) -> None:
    """`array` has shape batch_shape + item shape."""
    finite = np.isfinite(array)
    if finite.all():
        return
    bad = ~finite.reshape((*batch_shape, -1)).all(axis=-1)
    raise InvalidInputError(f"{batch_location(bad, batch_shape)}{name} contain NaN or infinite values")


def _weights(
    value, name: str, count: int, batch_shape: tuple[int, ...], masked
) -> tuple[np.ndarray, np.ndarray | None]:
    """Weights broadcast to the batch, zero where a feature is masked (in a coordinate or in the weight itself), and
    which features are masked (None if none can be); InvalidInputError if negative or all zero."""
    if value is None:
        weights, mask = np.broadcast_to(1.0, (*batch_shape, count)), None  # a read-only view: no allocation
    else:
        weights, mask = _as_float_array(value, name, item_dimensions=1)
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
    excluded = [m for m in (masked, mask) if m is not None]
    dropped = np.logical_or.reduce(np.broadcast_arrays(*excluded)) if excluded else None
    if dropped is not None:
        weights = np.where(dropped, 0.0, weights)
    if count and (all_zero := ~(weights > 0).any(axis=-1)).any():
        cause = "all zero or masked" if excluded else "all zero"
        raise InvalidInputError(
            f"{batch_location(all_zero, batch_shape)}{name} are {cause}: give at least one feature a positive weight"
        )
    return weights, dropped


def _mask_of(*masks, batch_shape: tuple[int, ...], count: int) -> np.ndarray | None:
    present = [np.broadcast_to(m, (*batch_shape, count)) for m in masks if m is not None]
    return np.logical_or.reduce(present) if present else None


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
    model, model_mask = _vectors(model_points, "model_points")
    measured, measured_mask = _vectors(measured_points, "measured_points")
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
    arrays = {"model_points": model, "measured_points": measured}
    masks = {"points": [model_mask, measured_mask], "directions": []}
    if has_directions:
        if not supports_directions:
            raise InvalidInputError(f"{estimator} takes points only; it does not accept direction features")
        arrays["model_directions"], model_dir_mask = _vectors(model_directions, "model_directions")
        arrays["measured_directions"], measured_dir_mask = _vectors(measured_directions, "measured_directions")
        if arrays["model_directions"].shape[-2] != arrays["measured_directions"].shape[-2]:
            raise InvalidInputError(
                f"model_directions and measured_directions must pair up: {arrays['model_directions'].shape[-2]} "
                f"model but {arrays['measured_directions'].shape[-2]} measured directions"
            )
        masks["directions"] = [model_dir_mask, measured_dir_mask]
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
    point_mask = _mask_of(*masks["points"], batch_shape=batch_shape, count=n_points)
    direction_mask = _mask_of(*masks["directions"], batch_shape=batch_shape, count=n_directions)
    point_w, point_dropped = _weights(point_weights, "point_weights", n_points, batch_shape, point_mask)
    direction_w, direction_dropped = _weights(
        direction_weights, "direction_weights", n_directions, batch_shape, direction_mask
    )
    if not supports_weights:
        masked = any(dropped is not None and dropped.any() for dropped in (point_dropped, direction_dropped))
        if masked:
            point_w, direction_w = _without_masked(
                arrays, point_w, point_dropped, direction_w, direction_dropped, batch_shape, estimator
            )
        left_out = " once the masked features are left out" if masked else ""
        for name, weights in (("point_weights", point_w), ("direction_weights", direction_w)):
            uneven = (weights != weights[..., :1]).any(axis=-1) if weights.shape[-1] else np.zeros(batch_shape, bool)
            if uneven.any():
                raise InvalidInputError(
                    f"{batch_location(uneven, batch_shape)}{estimator} does not support unequal weights; "
                    f"{name} must be equal within each problem{left_out}"
                )
    if has_directions:
        for name in ("model_directions", "measured_directions"):
            _require_finite(arrays[name], name, batch_shape)
            squared = np.einsum("...i,...i->...", arrays[name], arrays[name])
            used = direction_w > 0  # masked directions, read as zero, are not checked
            off_unit = ((np.abs(np.sqrt(squared) - 1) > DIRECTION_UNIT_TOLERANCE) & used).any(axis=-1)
            if off_unit.any():
                raise InvalidInputError(
                    f"{batch_location(off_unit, batch_shape)}{name} must be unit vectors (|n| within "
                    f"{DIRECTION_UNIT_TOLERANCE:g} of 1); normalise them first"
                )
    return Problem(point_weights=point_w, direction_weights=direction_w, **arrays)


def _without_masked(
    arrays: dict, point_w, point_dropped, direction_w, direction_dropped, batch_shape: tuple[int, ...], estimator: str
) -> tuple[np.ndarray, np.ndarray]:
    """For an estimator without weights: leave the masked features of a single problem out of `arrays` (in place)
    and return the weights of those kept, as given (a batch would have to keep a different number of features per
    problem, which arrays cannot)."""
    if batch_shape:
        raise InvalidInputError(
            f"{estimator} does not support weights, so it cannot leave out masked features within a batch; pass "
            f"the problems one at a time, or only their unmasked features"
        )
    points = slice(None) if point_dropped is None else ~point_dropped
    directions = slice(None) if direction_dropped is None else ~direction_dropped
    for name in arrays:
        arrays[name] = arrays[name][points if "points" in name else directions]
    return point_w[points], direction_w[directions]
