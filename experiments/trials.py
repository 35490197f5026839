"""Running estimators on batches of trials: per-problem fallback when some problems are rejected, and errors."""

from collections import Counter

import numpy as np

from rigidbench import estimators
from rigidbench.estimators import EstimatorError
from rigidbench.estimators.geometry import pose_errors


def estimate_each(name: str, **inputs) -> tuple[np.ndarray, list[str]]:
    """Transforms (trials, 4, 4) for a batch, and per trial '' or why it failed; failed trials get NaN.

    The batch is one call; only when it raises is it split, so one rejected problem does not lose the rest. A
    refusal (InvalidInputError, DegenerateInputError) is recorded by its class; an estimator's own failure
    (`estimators.EstimatorError`) with its message, which names the estimator and its package.
    """
    estimator = estimators.get(name)
    trials = inputs["model_points"].shape[0]
    try:
        return estimator.estimate(**inputs), [""] * trials
    except (ValueError, EstimatorError):
        pass
    transforms, outcomes = np.full((trials, 4, 4), np.nan), []
    for i in range(trials):
        try:
            transforms[i] = estimator.estimate(**{k: v[i] for k, v in inputs.items()})
            outcomes.append("")
        except ValueError as error:
            outcomes.append(type(error).__name__)
        except EstimatorError as error:
            outcomes.append(f"{type(error).__name__}: {error}")
    return transforms, outcomes


def failure_summary(outcomes: list[str]) -> str:
    """'DegenerateInputError x 3; EstimatorError: ... x 1': each distinct failure of a set of trials, with its count."""
    counts = Counter(o for o in outcomes if o)
    return "; ".join(f"{what} x {count}" for what, count in sorted(counts.items()))


def errors(T: np.ndarray, T_true: np.ndarray, size: float) -> tuple[np.ndarray, np.ndarray]:
    """(rotation error in degrees, translation error as a fraction of the object's size) per trial."""
    rotation, translation = pose_errors(T, T_true)
    return rotation, translation / size


def quantile(values: np.ndarray, q: float) -> float:
    finite = values[np.isfinite(values)]
    return float(np.quantile(finite, q)) if len(finite) else float("nan")


def error_statistics(
    rotation: np.ndarray, translation: np.ndarray, outcomes: list[str]
) -> dict[str, float | int | str]:
    """The accuracy tables' summary of one set of trials (shared_settings.ERROR_STATISTICS); failed trials are NaN, and
    `outcomes` (from `estimate_each`) says why."""
    return {
        "trials": len(rotation),
        "failed": int(np.isnan(rotation).sum()),
        "failures": failure_summary(outcomes),
        "median_rotation_deg": quantile(rotation, 0.5),
        "p95_rotation_deg": quantile(rotation, 0.95),
        "median_translation": quantile(translation, 0.5),
        "p95_translation": quantile(translation, 0.95),
    }
