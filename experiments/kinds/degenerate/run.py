"""Degenerate and near-degenerate point sets: what each estimator returns at and near the limit.

Every estimator runs twice on each trial: guarded (through `estimate`, which rejects features that do not
determine the transform) and raw (its solver called on the validated problem with the degeneracy check
skipped), so the study shows both what a user gets and what the method itself does at the limit.

Outcome of one trial:
- correct: rotation within `correct_rotation_deg` of the truth (noise-free data) or, with noise, a cost within
  `optimal_cost_rtol` of the lowest cost any estimator reached on that draw;
- optimal: not correct against the truth, but no estimator found a lower cost (beyond the cost that the
  rounding of the coordinates alone produces): the data, as doubles, do not determine the rotation better;
- reflection: det R < 0; wrong: anything else that returned; DegenerateInputError; other error (raised by a
  raw solver, or a non-finite result; `other_errors` names them).
"""

import warnings

import numpy as np
import pandas as pd

from rigidbench import estimators
from rigidbench.estimators import EstimatorError
from rigidbench.estimators.conditioning import MAX_IMPRECISION
from rigidbench.estimators.geometry import apply, cost, rotation_error_deg

from ... import scenes
from ...experiment import Experiment
from ...paper_values import PUBLISHED_DIR

OUTCOMES = ("correct", "optimal", "reflection", "wrong", "DegenerateInputError", "other error")


def cloudcompare_sets(issue: int) -> tuple[np.ndarray, np.ndarray]:
    """(set 1, set 2) of a CloudCompare issue, as posted (experiments/published/cloudcompare.csv)."""
    table = pd.read_csv(PUBLISHED_DIR / "cloudcompare.csv")
    table = table[table.issue == issue]
    return tuple(table[table.set == s].sort_values("point")[["x", "y", "z"]].to_numpy() for s in (1, 2))


def case_points(rng: np.random.Generator, case: str, closeness: float, n: int, trials: int) -> np.ndarray:
    """Model points (trials, n, 3) of one case; `closeness` is the distance to the degenerate limit."""
    if case.startswith("cloudcompare"):
        shape = cloudcompare_sets(int(case.split("-")[1]))[0]
        return np.broadcast_to(shape, (trials, *shape.shape)).copy()
    if case == "planar":
        points = rng.uniform(-0.5, 0.5, (trials, n, 3))
        points[..., 2] = 0
        return points
    direction = rng.standard_normal((trials, 1, 3))
    direction /= np.linalg.norm(direction, axis=-1, keepdims=True)
    along = rng.uniform(-0.5, 0.5, (trials, n, 1)) * direction
    offsets = rng.uniform(-1, 1, (trials, n, 3))
    if case == "collinear":
        return along + 0.3
    if case == "nearly-collinear":
        # Offsets of up to `closeness` perpendicular to the line.
        perpendicular = offsets - np.sum(offsets * direction, axis=-1, keepdims=True) * direction
        return along + closeness * perpendicular + 0.3
    if case == "nearly-coincident":
        # The shape is a random cloud; its size shrinks to `closeness` around a point at distance ~1.
        return closeness * offsets + rng.uniform(-1, 1, (trials, 1, 3))
    raise ValueError(f"unknown degenerate case {case!r}")


def _size(points: np.ndarray) -> float:
    return float(np.ptp(points, axis=-2).max(axis=-1).max())


def _solve_each(name: str, guarded: bool, model: np.ndarray, measured: np.ndarray) -> tuple[np.ndarray, list[str]]:
    estimator = estimators.get(name)

    def once(m, p):
        if guarded:
            return estimator.estimate(m, p)
        return estimator.solve(estimators.validate(m, p, supports_directions=False, supports_weights=True))

    transforms, errors = np.full((len(model), 4, 4), np.nan), []
    for i in range(len(model)):
        try:
            with np.errstate(all="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore")  # scipy warns on degenerate sets; the outcome records it
                transforms[i] = once(model[i], measured[i])
            errors.append("" if np.isfinite(transforms[i]).all() else "non-finite result")
        except Exception as error:  # a raw solver may fail any way it likes; the study records how
            cause = error.__cause__ if isinstance(error, EstimatorError) and error.__cause__ else error
            errors.append(type(cause).__name__)
    return transforms, errors


def rounding_tolerance(model: np.ndarray, measured: np.ndarray, best: np.ndarray) -> np.ndarray:
    """How much the best cost could grow if every residual moved by the rounding of the coordinates,
    delta = 64 eps max|p|: (sqrt(best) + sqrt(N) delta)^2 - best. Costs closer than that cannot rank
    estimators, because the coordinates themselves are not known more precisely."""
    scale = np.maximum(np.abs(model).max(axis=(-2, -1)), np.abs(measured).max(axis=(-2, -1)))
    spread = np.sqrt(model.shape[-2]) * 64 * np.finfo(float).eps * scale
    return 2 * np.sqrt(best) * spread + spread**2


def classify(T, T_true, errors, costs, best_costs, noise: float, study) -> list[str]:
    """One outcome per trial (see the module notes)."""
    with np.errstate(invalid="ignore"):
        rotation = rotation_error_deg(T[:, :3, :3], T_true[:, :3, :3])
        det = np.linalg.det(np.nan_to_num(T[:, :3, :3]))
        optimal = costs <= best_costs * (1 + study.optimal_cost_rtol)
    correct = rotation <= study.correct_rotation_deg if noise == 0 else optimal
    outcomes = []
    for i, error in enumerate(errors):
        if error:
            outcomes.append(error if error == "DegenerateInputError" else "other error")
        elif det[i] < 0:
            outcomes.append("reflection")
        else:
            outcomes.append("correct" if correct[i] else "optimal" if optimal[i] else "wrong")
    return outcomes


ROUNDING_SHARE = 1e-7
"""Statistics of noisy rows are diffed to a relative 1e-6; a row whose data carry rounding of more than this
share of the noise (eps / (closeness x noise): coordinates rounded at distance ~1 from a set of size
`closeness`, or a rotation about a line from points `closeness` off it) is rounding-level instead."""


def regime(case: str, closeness: float, noise: float, guarded: bool) -> str:
    """How a row's numbers behave across platforms, from the case alone (never from the results):
    'undetermined' (a raw solve of model features that do not fix the rotation to double precision: rounding
    picks the answer), 'rounding' (errors are the rounding of the data: noise-free, or noise too small against
    it) or 'statistical' (Monte Carlo statistics of the noise)."""
    # Points `closeness` off a line give the cross-covariance s2 / s1 ~ closeness^2, so the rounding of a
    # 10-point sum, ~18 eps, fixes the rotation only to 18 eps / closeness^2 (estimators.conditioning).
    limit = 18 * np.finfo(float).eps / MAX_IMPRECISION
    undetermined = case == "collinear" or (case == "nearly-collinear" and closeness**2 <= limit)
    if undetermined and not guarded:
        return "undetermined"
    scale = closeness if case.startswith("nearly") else 1.0
    if noise == 0 or np.finfo(float).eps / (scale * noise) > ROUNDING_SHARE:
        return "rounding"
    return "statistical"


def cells(experiment: Experiment, names: list[str]) -> list[tuple]:
    """One cell per case, closeness and noise level (and each CloudCompare set as posted)."""
    study = experiment.settings.degenerate_study
    cells = []
    for case in study.cases:
        for closeness in study.closeness if case.startswith("nearly") else [0.0]:
            cells += [(case, closeness, noise) for noise in study.noise_levels]
        if case.startswith("cloudcompare"):
            cells.append((f"{case}-as-posted", 0.0, 0.0))
    return cells


def run_cell(experiment: Experiment, names: list[str], key: tuple, data_dir=None) -> dict[str, list[dict]]:
    case, closeness, noise = key
    study = experiment.settings.degenerate_study
    rows = []
    rng = scenes.rng_for(experiment, cells(experiment, names).index(key))  # the stream of the cell's position
    if case.endswith("-as-posted"):
        model, measured = (points[None] for points in cloudcompare_sets(int(case.split("-")[1])))
    else:
        model = case_points(rng, case, closeness, study.n_points, study.trials)
        T_true = scenes.random_motions(rng, len(model), max(_size(model), 1.0))
        measured = apply(T_true, model) + noise * _size(model) * rng.standard_normal(model.shape)
    results = {
        (name, guarded): _solve_each(name, guarded, model, measured) for name in names for guarded in (True, False)
    }
    with np.errstate(all="ignore"):
        costs = {key: cost(T, model, measured) for key, (T, _) in results.items()}
    all_costs = np.nan_to_num(np.stack(list(costs.values())), nan=np.inf)
    best = all_costs.min(axis=0)
    best = best + rounding_tolerance(model, measured, best)
    if case.endswith("-as-posted"):  # the truth is unknown: the lowest-cost answer stands in for it
        all_transforms = np.stack([T for T, _ in results.values()])
        T_true = all_transforms[np.argmin(all_costs, axis=0), np.arange(len(model))]
    for (name, guarded), (T, errors) in results.items():
        outcomes = classify(T, T_true, errors, costs[name, guarded], best, noise, study)
        with np.errstate(invalid="ignore"):
            rotation = rotation_error_deg(T[:, :3, :3], T_true[:, :3, :3])
            rms = np.sqrt(costs[name, guarded] / model.shape[1]) / _size(model)
        returned = np.isfinite(rotation)
        rows.append(
            {
                "case": case,
                "closeness": closeness,
                "noise": noise,
                "estimator": name,
                "mode": "guarded" if guarded else "raw",
                "regime": regime(case, closeness, noise, guarded),
                "trials": len(model),
                **{outcome: outcomes.count(outcome) for outcome in OUTCOMES},
                "median_rotation_deg": float(np.median(rotation[returned])) if returned.any() else float("nan"),
                "max_rotation_deg": float(rotation[returned].max()) if returned.any() else float("nan"),
                "median_rms": float(np.median(rms[returned])) if returned.any() else float("nan"),
                "other_errors": " ".join(sorted({e for e in errors if e and e != "DegenerateInputError"})),
            }
        )
    return {"outcomes": rows}
