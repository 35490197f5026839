"""Running an aggregation experiment: replications of the Table 3 protocol, each hypothesis's aggregate of each,
and where the published column falls among them."""

import numpy as np

import estimators

from ... import published, scenes
from ...config import Experiment
from ..montecarlo import PARAMETERS
from ..montecarlo.statistics import AGGREGATIONS, CONFIDENCE, estimated_parameters
from . import HYPOTHESES

REPLICATION_STREAM = 2  # replication r of size N draws from (seed, N, 2, r), apart from table3's (seed, N)


def cells(experiment: Experiment, names: list[str]) -> list[tuple]:
    return [(hypothesis,) for hypothesis in HYPOTHESES]


def replications(experiment: Experiment, n: int) -> np.ndarray:
    """(replications, sets, draws, 4): the estimated parameters of every replication of the protocol at N = n."""
    settings = experiment.settings
    study, trials = settings.aggregation_study, settings.trials
    model, T_true = scenes.model_of(settings.scene), scenes.true_motion(settings.motion)
    model_points, measured = [], []
    for r in range(study.replications):
        rng = scenes.rng_for(experiment, n, REPLICATION_STREAM, r)
        sets = scenes.vertex_sets(rng, model, n, trials.point_sets)
        model_points.append(sets)
        measured.append(scenes.measure_points(rng, T_true, sets, settings.noise.sigma, trials.noise_draws))
    model_points, measured = np.stack(model_points), np.stack(measured)
    T = estimators.get(study.estimator).estimate(model_points[:, :, None], measured)
    return estimated_parameters(T)


def p_value(values: np.ndarray, observed: float) -> float:
    """Two-sided Monte Carlo p-value of `observed` among `values` (the +1 counts the observation itself)."""
    below, above = int((values <= observed).sum()), int((values >= observed).sum())
    return min(1.0, 2 * (min(below, above) + 1) / (len(values) + 1))


def run_cell(experiment: Experiment, names: list[str], key: tuple, data_dir=None) -> dict[str, list[dict]]:
    """One hypothesis: its aggregate over the replications at every size, and the published column among them."""
    (hypothesis,) = key
    settings = experiment.settings
    paper = published.table3()
    column = paper[paper.method == settings.aggregation_study.published_method].set_index("n_points")
    sizes = [n for n in settings.sizes if n in column.index]
    alpha = 1 - CONFIDENCE
    rows, logs, observed = [], [], []
    for n in sizes:
        values = AGGREGATIONS[hypothesis](replications(experiment, n), settings.aggregation.ddof)  # (reps, 4)
        for i, p in enumerate(PARAMETERS):
            value = float(column.loc[n, f"sd_{p}"])
            rows.append({
                "hypothesis": hypothesis, "n_points": n, "parameter": p, "published": value,
                "median": float(np.median(values[:, i])), "low": float(np.quantile(values[:, i], alpha / 2)),
                "high": float(np.quantile(values[:, i], 1 - alpha / 2)), "p_value": p_value(values[:, i], value),
            })  # fmt: skip
            logs.append(np.log(values[:, i]))
            observed.append(np.log(value))
    logs, observed = np.array(logs), np.array(observed)  # (cells, replications), (cells,)
    # The whole column at once: the root mean square over the cells of the distance from each cell's mean, in
    # standard units of that cell's log-aggregate, against the same statistic of every replication (the cells
    # share draws, so they are not independent tests; many moderate misses count, not only the worst).
    mean, sd = logs.mean(axis=1, keepdims=True), logs.std(axis=1, ddof=1, keepdims=True)
    distance = float(np.sqrt((((observed[:, None] - mean) / sd) ** 2).mean()))
    replicated = np.sqrt((((logs - mean) / sd) ** 2).mean(axis=0))
    summary = {
        "hypothesis": hypothesis, "cells": len(rows),
        "consistent_cells": sum(r["p_value"] >= alpha for r in rows),
        "smallest_p": min(r["p_value"] for r in rows), "column_distance": distance,
        "column_p": float((int((replicated >= distance).sum()) + 1) / (len(replicated) + 1)),
    }  # fmt: skip
    return {"aggregates": rows, "columns": [summary]}
