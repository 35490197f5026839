"""Running estimators on batches of trials: per-problem fallback when some problems are rejected, and errors."""

import numpy as np

import estimators
from estimators.geometry import rotation_error

SAME_TO_ROUNDING_DEG = 1e-8
"""Two estimates of one problem within this angle are the same answer to double precision. Exact solvers of
one problem differ by about eps times its conditioning (the ratio of the cross-covariance's singular values,
squared for the orthonormal-matrix method, which forms M^T M): measured up to 8e-10 deg over the noise sweep
(N = 4 with noise of 10% of the size), so this bound leaves a factor of 12."""


def estimate_each(name: str, **inputs) -> tuple[np.ndarray, list[str]]:
    """Transforms (trials, 4, 4) for a batch; problems an estimator rejects get NaN and the error's class name.

    The batch is one call; only when it raises is it split, so one rejected problem does not lose the rest.
    """
    estimator = estimators.get(name)
    trials = inputs["model_points"].shape[0]
    try:
        return estimator.estimate(**inputs), [""] * trials
    except ValueError:
        pass
    transforms, outcomes = np.full((trials, 4, 4), np.nan), []
    for i in range(trials):
        try:
            transforms[i] = estimator.estimate(**{k: v[i] for k, v in inputs.items()})
            outcomes.append("")
        except ValueError as error:
            outcomes.append(type(error).__name__)
    return transforms, outcomes


def errors(T: np.ndarray, T_true: np.ndarray, size: float) -> tuple[np.ndarray, np.ndarray]:
    """(rotation error in degrees, translation error as a fraction of the object's size) per trial."""
    rotation = np.degrees(rotation_error(T[..., :3, :3], T_true[..., :3, :3]))
    translation = np.linalg.norm(T[..., :3, 3] - T_true[..., :3, 3], axis=-1) / size
    return rotation, translation


def quantile(values: np.ndarray, q: float) -> float:
    finite = values[np.isfinite(values)]
    return float(np.quantile(finite, q)) if len(finite) else float("nan")
