"""Points plus unit directions, the paper's own setting: how much directions help, and joint against separate.

Points are Feeder vertices (Table 3's motion and point noise); directions are Feeder face normals and edge
directions, measured with Gaussian noise per component and renormalised. Every estimator that takes
directions runs with them at each direction weight a (point weights b = 1), and with points only, on the same
draws. E is the negative log-likelihood when a / b = sigma_p^2 / sigma_d^2 (`MixedStudy.likelihood_weight`); at
every other weight the first-order prediction is the sandwich covariance of that weighting (`estimators.covariance`).
"""

import numpy as np
from scipy import stats

from rigidbench import estimators
from rigidbench.estimators.geometry import rotation_error_deg

from ... import scenes, trials
from ...experiment import Experiment
from ...first_order import prediction
from ...stats import SAME_TO_ROUNDING_DEG, paired_difference
from . import MixedStudy

JOINT, SEPARATE = "dq", "faugeras-hebert"
SAME_COST = "same cost, another solver"


def _directions(rng: np.random.Generator, count: int, draws: int) -> np.ndarray:
    """(draws, count, 3) distinct direction features each: face normals and edge directions of the Feeder."""
    model = scenes.feeder()
    features = np.vstack([model.face_normals, model.edge_directions])
    chosen = np.array([rng.choice(len(features), size=count, replace=False) for _ in range(draws)])
    return features[chosen]


def _solve(names: list[str], inputs: dict, T_true: np.ndarray) -> dict[str, tuple]:
    """Per estimator: ((rotation, translation) errors, rotations, outcomes) on the batch of `inputs`."""
    out = {}
    for name in names:
        T, outcomes = trials.estimate_each(name, **inputs)
        out[name] = trials.errors(T, T_true, 1.0), T[:, :3, :3], outcomes
    return out


def _rows(
    cell: dict, features: str, weight: float, solved: dict[str, tuple], study: MixedStudy, predicted: tuple
) -> list[dict]:
    """The errors rows of one feature set and weight (`_solve`): the measured statistics, their medians'
    intervals, and first order for the same trials."""
    measured = {name: errors[0] for name, (errors, _, _) in solved.items()}
    first_order = prediction.prediction_statistics(features == "both", predicted, measured)
    return [
        cell
        | {"direction_weight": weight, "estimator": name, "features": features}
        | trials.error_statistics(*errors, outcomes)
        | prediction.median_intervals(*errors, study.confidence)
        | first_order[name]
        for name, (errors, _, outcomes) in solved.items()
    ]


def wilcoxon_p(difference: np.ndarray) -> float:
    """Two-sided Wilcoxon signed-rank p-value of paired differences (ties to rounding already 0, and dropped as
    the test does); 1 when no difference is left, as nothing then speaks against zero."""
    if not (difference != 0).any():
        return 1.0
    return float(stats.wilcoxon(difference).pvalue)


def _paired_row(
    cell: dict,
    comparison: str,
    metric: str,
    name: str,
    other: tuple,
    mine: np.ndarray,
    theirs: np.ndarray,
    same: np.ndarray,
    confidence: float,
) -> dict:
    """One comparison on the draws both returned: a draw either side refused is left out, and counted."""
    difference = paired_difference(mine, theirs, confidence, same)
    kept = np.isfinite(mine) & np.isfinite(theirs)
    return cell | {
        "comparison": comparison,
        "metric": metric,
        "estimator": name,
        "other": f"{other[0]} ({other[1]})",
        "trials": difference.trials,
        "excluded": int((~kept).sum()),
        "same_to_rounding": int(same[kept].sum()),
        "median_difference": difference.median,
        "ci_low": difference.low,
        "ci_high": difference.high,
        "differs": difference.differs,
        "wilcoxon_p": wilcoxon_p(np.where(same, 0.0, mine - theirs)[kept]),
        "median": trials.quantile(mine, 0.5),
        "other_median": trials.quantile(theirs, 0.5),
    }


def cells(experiment: Experiment, names: list[str]) -> list[tuple]:
    """One cell per number of points and number of directions."""
    return [(n, m) for n in experiment.settings.sizes for m in experiment.settings.mixed_study.direction_counts]


def run_cell(experiment: Experiment, names: list[str], key: tuple, data_dir=None) -> dict[str, list[dict]]:
    n, m = key
    settings = experiment.settings
    study = settings.mixed_study
    T_true = scenes.true_motion(settings.motion)
    with_directions = [name for name in names if estimators.get(name).supports_directions]
    rng = scenes.rng_for(experiment, n, m)
    points = scenes.vertex_sets(rng, scenes.model_of(settings.scene), n, study.trials)
    measured = scenes.measure_points(rng, T_true, points, settings.noise.sigma, 1)[:, 0]
    directions = _directions(rng, m, study.trials)
    measured_directions = scenes.measure_directions(rng, T_true, directions, study.direction_sigma)
    # One set of draws for every prediction of the cell, so that they differ by the covariance only.
    normals = prediction.normals(
        scenes.rng_for(experiment, n, m, prediction.PREDICTION_STREAM), study.trials, study.prediction_draws
    )
    sigmas = {"point_sigma": settings.noise.sigma, "direction_sigma": study.direction_sigma}
    cell = {"n_points": n, "n_directions": m}
    points_only = _solve(names, {"model_points": points, "measured_points": measured}, T_true)
    predicted = prediction.predicted_errors(prediction.trial_covariances(points, T_true, **sigmas), normals)
    rows, paired = _rows(cell, "points", 0.0, points_only, study, predicted), []
    for weight in study.direction_weights:
        weights = np.full((study.trials, m), weight)
        inputs = {
            "model_points": points,
            "measured_points": measured,
            "model_directions": directions,
            "measured_directions": measured_directions,
            "direction_weights": weights,
        }
        both = _solve(with_directions, inputs, T_true)
        covariances = prediction.trial_covariances(
            points, T_true, model_directions=directions, direction_weights=weights, **sigmas
        )
        rows += _rows(cell, "both", weight, both, study, prediction.predicted_errors(covariances, normals))
        paired += _comparisons(cell | {"direction_weight": weight}, both, points_only, study.confidence)
    return {"errors": rows, "paired": paired}


def _comparisons(cell: dict, both: dict[str, tuple], points_only: dict[str, tuple], confidence: float) -> list[dict]:
    """The paired rows at one weight: dq with directions against dq with points alone, against the separate solve,
    and every other solver of the joint cost against dq."""
    same_cost = [name for name in both if name != JOINT and estimators.get(name).joint_optimum]
    comparisons = [
        ("directions against points only", JOINT, (JOINT, "points"), points_only.get(JOINT)),
        ("joint against separate", JOINT, (SEPARATE, "both"), both.get(SEPARATE)),
        *((SAME_COST, name, (JOINT, "both"), both[JOINT]) for name in same_cost),
    ]
    rows = []
    for comparison, name, other, theirs in comparisons:
        if name not in both or theirs is None:
            continue
        (mine_errors, mine_rotations, _), (their_errors, their_rotations, _) = both[name], theirs
        same = rotation_error_deg(mine_rotations, their_rotations) <= SAME_TO_ROUNDING_DEG
        for metric, k in (("rotation_deg", 0), ("translation", 1)):
            rows.append(
                _paired_row(cell, comparison, metric, name, other, mine_errors[k], their_errors[k], same, confidence)
            )
    return rows
