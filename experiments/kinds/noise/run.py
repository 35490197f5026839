"""The noise sweep (after Eggert, Lorusso & Fisher 1997): error against noise for every estimator.

Noise is Gaussian with a standard deviation given as a fraction of the object's size, isotropic or with
per-axis multipliers in the measured frame (normalised to the same total power). Every estimator sees the
same draws, so differences between them are compared pairwise.
"""

import numpy as np

from rigidbench.estimators.geometry import apply, rotation_error_deg

from ... import scenes, trials
from ...experiment import Experiment
from ...first_order import prediction
from ...stats import SAME_TO_ROUNDING_DEG, paired_difference


def noise_multipliers(kind: str, anisotropy: tuple[float, float, float]) -> np.ndarray:
    """Per-axis multipliers of sigma: ones, or the anisotropy scaled to a root mean square of one."""
    if kind == "isotropic":
        return np.ones(3)
    m = np.asarray(anisotropy, dtype=float)
    return m / np.sqrt(np.mean(m**2))


def cells(experiment: Experiment, names: list[str]) -> list[tuple]:
    """One cell per scene, noise kind, size and noise level."""
    study = experiment.settings.noise_study
    return [
        (scene, kind, n, level)
        for scene in study.scenes
        for kind in study.noise_kinds
        for n in experiment.settings.sizes
        for level in study.levels
    ]


def _predicted_errors(
    experiment: Experiment, stream: tuple, model: np.ndarray, T_true: np.ndarray, sigma: np.ndarray, size: float
) -> tuple[np.ndarray, np.ndarray]:
    """First-order (rotation, translation / size) errors of each trial's own problem, for every estimator that
    minimises the cost of points; noise 0 has a zero covariance and predicts errors of exactly 0."""
    covariances = prediction.trial_covariances(model, T_true, point_sigma=sigma)
    rng = scenes.rng_for(experiment, *stream, prediction.PREDICTION_STREAM)
    rotation, translation = prediction.predicted_errors(
        covariances, prediction.normals(rng, len(model), experiment.settings.noise_study.prediction_draws)
    )
    return rotation, translation / size


def run_cell(experiment: Experiment, names: list[str], key: tuple, data_dir=None) -> dict[str, list[dict]]:
    scene, kind, n, level = key
    study = experiment.settings.noise_study
    reference = study.reference if study.reference in names else names[0]
    rows, paired = [], []
    stream = (study.scenes.index(scene), study.noise_kinds.index(kind), n, study.levels.index(level))
    rng = scenes.rng_for(experiment, *stream)
    count = min(study.trials, max(2, study.points_budget // n))
    model, size = scenes.random_point_sets(rng, scene, n, count)
    T_true = scenes.random_motions(rng, count, size)
    sigma = level * size * noise_multipliers(kind, study.anisotropy)
    measured = apply(T_true, model) + sigma * rng.standard_normal(model.shape)
    predicted = _predicted_errors(experiment, stream, model, T_true, sigma, size)
    results = {name: trials.estimate_each(name, model_points=model, measured_points=measured) for name in names}
    estimates = {name: T for name, (T, _) in results.items()}
    cell = {"scene": scene, "noise_kind": kind, "n_points": n, "noise": level}
    rotation, translation = {}, {}
    for name, T in estimates.items():
        rotation[name], translation[name] = trials.errors(T, T_true, size)
    first_order = prediction.prediction_statistics(False, predicted, rotation)
    for name in estimates:
        rows.append(
            cell
            | {"estimator": name}
            | trials.error_statistics(rotation[name], translation[name], results[name][1])
            | prediction.median_intervals(rotation[name], translation[name], study.confidence)
            | first_order[name]
        )
    for name, T in estimates.items():
        if name == reference:
            continue
        spread = rotation_error_deg(T[:, :3, :3], estimates[reference][:, :3, :3])
        same = spread <= SAME_TO_ROUNDING_DEG
        difference = paired_difference(rotation[name], rotation[reference], study.confidence, same)
        margin = study.equivalence_margin * trials.quantile(rotation[reference], 0.5)
        returned = np.isfinite(spread)
        paired.append(
            cell
            | {
                "estimator": name,
                "reference": reference,
                "trials": difference.trials,
                "same_to_rounding": int(same.sum()),
                "median_rotation_difference_deg": difference.median,
                "ci_low_deg": difference.low,
                "ci_high_deg": difference.high,
                "differs": difference.differs,
                "equivalent": bool(same[returned].all()) or difference.equivalent(margin),
                "max_estimate_difference_deg": trials.quantile(spread, 1.0),
            }
        )
    return {"errors": rows, "paired": paired}
