"""Running a monte-carlo experiment (the paper's Table 3): point sets x noise draws per size, every estimator,
each aggregate with its bootstrap interval and first-order prediction, and the limits of the protocol."""

import numpy as np

import estimators
from estimators.geometry import rotation_error_deg

from ... import published, scenes
from ...config import Experiment
from . import PARAMETERS
from .statistics import (
    AGGREGATIONS,
    bootstrap_aggregates,
    estimated_parameters,
    expected_mean_of_set_sd,
    expected_sample_sd,
    percentile_interval,
    predicted_set_sd,
    probability_mean_sd_at_most,
    rotation_limit_deg,
    translation_limit,
)

AGREEMENT_REFERENCE = "arun-svd"
BOOTSTRAP_STREAM = 1  # the bootstrap's generator: (seed, N, 1), apart from the draws' (seed, N)


def protocol_draws(experiment: Experiment, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(model points (sets, n, 3), measured points (sets, draws, n, 3), true transform) of one size: the same
    draws for every experiment that follows the protocol with this seed."""
    settings = experiment.settings
    T_true = scenes.true_motion(settings.motion)
    rng = scenes.rng_for(experiment, n)
    model_points = scenes.vertex_sets(rng, scenes.model_of(settings.scene), n, settings.trials.point_sets)
    measured = scenes.measure_points(rng, T_true, model_points, settings.noise.sigma, settings.trials.noise_draws)
    return model_points, measured, T_true


def bootstrap_rng(experiment: Experiment, n: int) -> np.random.Generator:
    return scenes.rng_for(experiment, n, BOOTSTRAP_STREAM)


def aggregate(parameters: np.ndarray, ddof: int) -> dict[str, float]:
    """parameters (sets, draws, 4): sd over the draws of each set, averaged over sets; and the pooled sd."""
    per_set = AGGREGATIONS["mean-of-set-sd"](parameters, ddof)
    pooled = AGGREGATIONS["pooled-sd"](parameters, ddof)
    row = {f"sd_{p}": float(v) for p, v in zip(PARAMETERS, per_set, strict=True)}
    row |= {f"pooled_sd_{p}": float(v) for p, v in zip(PARAMETERS, pooled, strict=True)}
    return row


def cells(experiment: Experiment, names: list[str]) -> list[tuple]:
    """One cell per number of points, with its own random stream."""
    return [(n,) for n in experiment.settings.sizes]


def run_cell(experiment: Experiment, names: list[str], key: tuple, data_dir=None) -> dict[str, list[dict]]:
    """The sd rows per estimator at one size with intervals and the prediction, each estimator's largest
    difference from the reference, and the protocol's limits against the published values."""
    (n,) = key
    settings = experiment.settings
    ddof, draws = settings.aggregation.ddof, settings.trials.noise_draws
    model_points, measured, T_true = protocol_draws(experiment, n)
    predicted = expected_mean_of_set_sd(predicted_set_sd(model_points, T_true, settings.noise.sigma), draws, ddof)
    results = {name: estimators.get(name).estimate(model_points[:, None], measured) for name in names}
    reference_name = AGREEMENT_REFERENCE if AGREEMENT_REFERENCE in results else names[0]
    reference = results[reference_name]
    rows, agreement = [], []
    for name, T in results.items():
        parameters = estimated_parameters(T)
        # The same resamplings for every estimator: their intervals are paired, like their draws.
        low, high = percentile_interval(bootstrap_aggregates(parameters, ddof, bootstrap_rng(experiment, n)))
        row = {"estimator": name, "n_points": n} | aggregate(parameters, ddof)
        for i, p in enumerate(PARAMETERS):
            row |= {f"sd_{p}_low": float(low[i]), f"sd_{p}_high": float(high[i])}
            row[f"predicted_sd_{p}"] = float(predicted[i])
        rows.append(row)
        agreement.append({
            "estimator": name, "n_points": n, "reference": reference_name,
            "max_translation_difference": float(np.abs(T[..., :3, 3] - reference[..., :3, 3]).max()),
            "max_rotation_difference_deg": float(rotation_error_deg(T[..., :3, :3], reference[..., :3, :3]).max()),
        })  # fmt: skip
    return {"sd": rows, "agreement": agreement, "limits": limit_rows(experiment, n)}


def limit_rows(experiment: Experiment, n: int) -> list[dict]:
    """Per published cell of this size: the lowest sd any geometry and origin allow under the protocol (first
    order), and the probability that the stated aggregation falls as low as the published value even there."""
    settings = experiment.settings
    sigma, sets, draws = settings.noise.sigma, settings.trials.point_sets, settings.trials.noise_draws
    extents = np.ptp(scenes.model_of(settings.scene).vertices, axis=0)
    limits = {p: translation_limit(sigma, n) for p in "xyz"}
    limits["theta_deg"] = rotation_limit_deg(sigma, n, extents, settings.motion.axis)
    table = published.table3()
    rows = []
    for method in ("SVD", "DQ"):
        cell = table[(table.method == method) & (table.n_points == n)]
        if cell.empty:
            continue  # a size the paper did not publish
        for p in PARAMETERS:
            value = float(cell[f"sd_{p}"].iloc[0])
            rows.append({
                "method": method, "n_points": n, "parameter": p, "published": value, "limit": limits[p],
                "expected_at_limit": float(expected_sample_sd(limits[p], draws, settings.aggregation.ddof)),
                "probability_at_most": probability_mean_sd_at_most(value, limits[p], sets, draws,
                                                                   settings.aggregation.ddof),
            })  # fmt: skip
    return rows
