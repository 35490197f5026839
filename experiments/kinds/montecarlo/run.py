"""Running a monte-carlo experiment (the paper's Table 3): point sets x noise draws, every estimator, per size."""

import numpy as np

import estimators
from estimators import dualquat
from estimators.geometry import rotation_error_deg

from ... import scenes
from ...config import Experiment

PARAMETERS = ("x", "y", "z", "theta_deg")
AGREEMENT_REFERENCE = "arun-svd"


def estimated_parameters(T: np.ndarray) -> np.ndarray:
    """(..., 4): the translation x, y, z and the rotation angle theta in degrees (from the quaternion)."""
    r = dualquat.rotation_to_quaternion(T[..., :3, :3])
    theta = 2 * np.arctan2(np.linalg.norm(r[..., :3], axis=-1), r[..., 3])
    return np.concatenate([T[..., :3, 3], np.degrees(theta)[..., None]], axis=-1)


def aggregate(parameters: np.ndarray, ddof: int) -> dict[str, float]:
    """parameters (sets, draws, 4): sd over the draws of each set, averaged over sets; and the pooled sd."""
    per_set = parameters.std(axis=1, ddof=ddof).mean(axis=0)
    pooled = parameters.reshape(-1, parameters.shape[-1]).std(axis=0, ddof=ddof)
    row = {f"sd_{p}": float(v) for p, v in zip(PARAMETERS, per_set, strict=True)}
    row |= {f"pooled_sd_{p}": float(v) for p, v in zip(PARAMETERS, pooled, strict=True)}
    return row


def cells(experiment: Experiment, names: list[str]) -> list[tuple]:
    """One cell per number of points, with its own random stream."""
    return [(n,) for n in experiment.settings.sizes]


def run_cell(experiment: Experiment, names: list[str], key: tuple, data_dir=None) -> dict[str, list[dict]]:
    """The sd rows per estimator at one size, and each estimator's largest difference from the reference."""
    (n,) = key
    settings = experiment.settings
    model = scenes.model_of(settings.scene)
    T_true = scenes.true_motion(settings.motion)
    rng = scenes.rng_for(experiment, n)
    model_points = scenes.vertex_sets(rng, model, n, settings.trials.point_sets)
    measured = scenes.measure_points(rng, T_true, model_points, settings.noise.sigma, settings.trials.noise_draws)
    results = {name: estimators.get(name).estimate(model_points[:, None], measured) for name in names}
    reference_name = AGREEMENT_REFERENCE if AGREEMENT_REFERENCE in results else names[0]
    reference = results[reference_name]
    rows, agreement = [], []
    for name, T in results.items():
        rows.append({"estimator": name, "n_points": n} | aggregate(estimated_parameters(T), settings.aggregation.ddof))
        agreement.append({
            "estimator": name, "n_points": n, "reference": reference_name,
            "max_translation_difference": float(np.abs(T[..., :3, 3] - reference[..., :3, 3]).max()),
            "max_rotation_difference_deg": float(rotation_error_deg(T[..., :3, :3], reference[..., :3, :3]).max()),
        })  # fmt: skip
    return {"sd": rows, "agreement": agreement}
