"""The first-order prediction of a cell's errors, from the covariance of each trial's own problem, and the measured
medians' intervals it is compared with.

The covariance (`estimators.covariance`, docs/design.md Sec. 15) gives each trial's error as a Gaussian to first
order; the cell's predicted error distribution is the mixture over its trials, each trial equally weighted as in
the measured statistics. Its quantiles have no closed form, so they are taken from `draws` seeded Gaussian draws
pooled over the trials: the prediction's Monte Carlo error, about 1 / sqrt(draws) relative, is kept well below the
width of the measured median's interval.
"""

import contextlib
import math

import numpy as np

from rigidbench import estimators
from rigidbench.estimators import DegenerateInputError

from ..stats import median_interval
from . import MEDIAN_INTERVALS, PREDICTED_STATISTICS

PREDICTION_STREAM = 1
"""Appended to a cell's stream for the prediction's draws, so that they leave the measurement's draws as they were."""
UNPREDICTED = dict.fromkeys(PREDICTED_STATISTICS, float("nan"))
"""The prediction's columns where first order has nothing to say: an estimator that does not minimise the cost the
covariance is of, or a trial without a finite covariance."""


def trial_covariances(
    model_points: np.ndarray,
    transforms: np.ndarray,
    *,
    model_directions: np.ndarray | None = None,
    direction_weights: np.ndarray | None = None,
    point_sigma: float | np.ndarray = 1.0,
    direction_sigma: float = 0.0,
) -> np.ndarray:
    """(trials, 6, 6) covariances of the joint minimiser, one per trial; NaN for a trial whose features do not
    determine the pose. One batched call; split only when some trial is degenerate, as `trials.estimate_each`."""
    count = model_points.shape[0]
    transforms = np.broadcast_to(transforms, (count, 4, 4))
    per_trial = {"model_directions": model_directions, "direction_weights": direction_weights}
    sigmas = {"point_sigma": point_sigma, "direction_sigma": direction_sigma}
    try:
        return estimators.covariance(model_points, transforms, **per_trial, **sigmas)
    except DegenerateInputError:
        pass
    out = np.full((count, 6, 6), np.nan)
    for i in range(count):
        one = {k: None if v is None else v[i] for k, v in per_trial.items()}
        with contextlib.suppress(DegenerateInputError):  # a degenerate trial stays NaN
            out[i] = estimators.covariance(model_points[i], transforms[i], **one, **sigmas)
    return out


def normals(rng: np.random.Generator, count: int, draws: int) -> np.ndarray:
    """(count, k, 6) standard normal draws, k * count about `draws`: k per trial. A cell draws them once, so that
    its predictions (points alone, each direction weight) share them and differ by the covariance only."""
    return rng.standard_normal((count, math.ceil(draws / count), 6))


def predicted_errors(covariances: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(rotation errors in degrees, translation errors), each (trials, k): the norms of the rotation vector and of
    the translation error of the `normals` mapped into N(0, cov), NaN for a trial without a covariance.

    The map is D^-1 sqrt(D cov D), D = diag(cov)^-1/2: the symmetric square root of the correlation matrix, so that
    the rotation's radians and the translation's units do not add their ratio to the conditioning, and unique
    (unlike an eigenvector basis, whose signs rounding may flip) and defined for a singular one (zero, without
    noise), so that a draw moves with rounding only."""
    finite = np.nan_to_num(covariances)  # NaN trials are masked below
    deviation = np.sqrt(np.diagonal(finite, axis1=-2, axis2=-1))
    scale = np.where(deviation > 0, deviation, 1.0)
    correlation = finite / scale[..., :, None] / scale[..., None, :]
    values, vectors = np.linalg.eigh(correlation)
    root = (vectors * np.sqrt(np.maximum(values, 0.0))[..., None, :]) @ np.swapaxes(vectors, -1, -2)
    sample = (normals @ root) * scale[:, None, :]
    invalid = np.isnan(covariances).any(axis=(-2, -1))[:, None]
    rotation = np.where(invalid, np.nan, np.degrees(np.linalg.norm(sample[..., :3], axis=-1)))
    return rotation, np.where(invalid, np.nan, np.linalg.norm(sample[..., 3:], axis=-1))


def predicts(name: str, directions: bool) -> bool:
    """Whether the covariance of the one cost's minimiser is the estimator's: every estimator minimises the cost of
    points (the contract, Sec. 7), but with directions the separate solve does not (`joint_optimum`), and a
    historical variant is defective on purpose."""
    estimator = estimators.get(name)
    return not estimator.historical and (estimator.joint_optimum or not directions)


def prediction_statistics(
    directions: bool, predicted: tuple[np.ndarray, np.ndarray], measured_rotations: dict[str, np.ndarray]
) -> dict[str, dict[str, float]]:
    """Per estimator, the predicted medians and 95th percentiles over the trials it returned (finite measured
    rotation errors; refused trials are NaN, `trials.estimate_each`), pooling their draws of `predicted`
    (`predicted_errors`); UNPREDICTED where the covariance is not the estimator's (`predicts`) or first order
    cannot predict one of those trials (no finite covariance). Estimators that returned the same trials share
    one computation."""
    by_trials, out = {}, {}
    for name, measured in measured_rotations.items():
        returned = np.isfinite(measured)
        key = returned.tobytes()
        if key not in by_trials:
            by_trials[key] = _quantiles(*(p[returned].ravel() for p in predicted))
        out[name] = by_trials[key] if predicts(name, directions) else UNPREDICTED
    return out


def _quantiles(rotation: np.ndarray, translation: np.ndarray) -> dict[str, float]:
    if np.isnan(rotation).any() or not len(rotation):
        return UNPREDICTED
    values = [float(v) for errors in (rotation, translation) for v in np.quantile(errors, [0.5, 0.95])]
    return dict(zip(PREDICTED_STATISTICS, values, strict=True))


def median_intervals(rotation: np.ndarray, translation: np.ndarray, confidence: float) -> dict[str, float]:
    """The distribution-free intervals of the measured medians, over the trials that returned."""
    out = {}
    for names, values in zip((MEDIAN_INTERVALS[:2], MEDIAN_INTERVALS[2:]), (rotation, translation), strict=True):
        _, low, high = median_interval(values[np.isfinite(values)], confidence)
        out |= dict(zip(names, (low, high), strict=True))
    return out
