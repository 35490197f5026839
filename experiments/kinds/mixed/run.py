"""Points plus unit directions, the paper's own setting: how much directions help, and joint against separate.

Points are Feeder vertices (Table 3's motion and point noise); directions are Feeder face normals and edge
directions, measured with Gaussian noise per component and renormalised. Every estimator that takes
directions runs with them at each direction weight a (point weights b = 1), and with points only, on the same
draws. E is the negative log-likelihood when a / b = sigma_p^2 / sigma_d^2 (`MixedStudy.likelihood_weight`).
"""

import numpy as np

import estimators
from estimators.geometry import rotation_error_deg

from ... import scenes, trials
from ...config import Experiment
from ...stats import SAME_TO_ROUNDING_DEG, paired_difference

JOINT, SEPARATE = "dq", "faugeras-hebert"


def _directions(rng: np.random.Generator, count: int, draws: int) -> np.ndarray:
    """(draws, count, 3) distinct direction features each: face normals and edge directions of the Feeder."""
    model = scenes.feeder()
    features = np.vstack([model.face_normals, model.edge_directions])
    chosen = np.array([rng.choice(len(features), size=count, replace=False) for _ in range(draws)])
    return features[chosen]


def _row(cell: dict, name: str, features: str, weight: float, errors: tuple, outcomes: list[str]) -> dict:
    row = {"direction_weight": weight, "estimator": name, "features": features}
    return cell | row | trials.error_statistics(*errors, outcomes)


def cells(experiment: Experiment, names: list[str]) -> list[tuple]:
    """One cell per number of points and number of directions."""
    return [(n, m) for n in experiment.settings.sizes for m in experiment.settings.mixed_study.direction_counts]


def run_cell(experiment: Experiment, names: list[str], key: tuple, data_dir=None) -> dict[str, list[dict]]:
    n, m = key
    settings = experiment.settings
    study = settings.mixed_study
    model = scenes.model_of(settings.scene)
    T_true = scenes.true_motion(settings.motion)
    with_directions = [name for name in names if estimators.get(name).supports_directions]
    rows, paired = [], []
    rng = scenes.rng_for(experiment, n, m)
    points = scenes.vertex_sets(rng, model, n, study.trials)
    measured = scenes.measure_points(rng, T_true, points, settings.noise.sigma, 1)[:, 0]
    directions = _directions(rng, m, study.trials)
    measured_directions = scenes.measure_directions(rng, T_true, directions, study.direction_sigma)
    cell = {"n_points": n, "n_directions": m}
    errors, rotations = {}, {}
    for name in names:
        T, outcomes = trials.estimate_each(name, model_points=points, measured_points=measured)
        errors[name, "points", 0.0], rotations[name, "points", 0.0] = trials.errors(T, T_true, 1.0), T[:, :3, :3]
        rows.append(_row(cell, name, "points", 0.0, errors[name, "points", 0.0], outcomes))
    for weight in study.direction_weights:
        inputs = {"model_points": points, "measured_points": measured, "model_directions": directions,
                  "measured_directions": measured_directions,
                  "direction_weights": np.full((study.trials, m), weight)}  # fmt: skip
        for name in with_directions:
            T, outcomes = trials.estimate_each(name, **inputs)
            errors[name, "both", weight], rotations[name, "both", weight] = trials.errors(T, T_true, 1.0), T[:, :3, :3]
            rows.append(_row(cell, name, "both", weight, errors[name, "both", weight], outcomes))
        comparisons = [("directions against points only", JOINT, (JOINT, "points", 0.0)),
                       ("joint against separate", JOINT, (SEPARATE, "both", weight))]  # fmt: skip
        for comparison, name, other in comparisons:
            if (name, "both", weight) not in errors or other not in errors:
                continue
            spread = rotation_error_deg(rotations[name, "both", weight], rotations[other])
            same = spread <= SAME_TO_ROUNDING_DEG
            for metric, k in (("rotation_deg", 0), ("translation", 1)):
                mine, theirs = errors[name, "both", weight][k], errors[other][k]
                difference = paired_difference(mine, theirs, study.confidence, same)
                paired.append(cell | {
                    "direction_weight": weight, "comparison": comparison, "metric": metric,
                    "estimator": name, "other": f"{other[0]} ({other[1]})", "trials": difference.trials,
                    "median_difference": difference.median, "ci_low": difference.low, "ci_high": difference.high,
                    "differs": difference.differs, "median": trials.quantile(mine, 0.5),
                    "other_median": trials.quantile(theirs, 0.5),
                })  # fmt: skip
    return {"errors": rows, "paired": paired}
