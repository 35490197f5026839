"""Running a historical-svd experiment: the Table 3 draws through each variant and the reference, each aggregate
with its interval and its ratio to the reference's on paired resamplings."""

import numpy as np

from ...experiment import Experiment
from ...table3.draws import bootstrap_rng, protocol_draws
from ...table3.protocol import PARAMETERS
from ...table3.statistics import (
    estimated_parameters,
    mean_and_se,
    mean_of_set_sd_of_valid,
    ratio_and_se,
    resampled_sets,
    set_sd,
    studentized_interval,
)
from ...trials import estimate_each, failure_summary


def cells(experiment: Experiment, names: list[str]) -> list[tuple]:
    return [(n,) for n in experiment.settings.sizes]


def run_cell(experiment: Experiment, names: list[str], key: tuple, data_dir=None) -> dict[str, list[dict]]:
    """Every estimator on the draws of one size; a refused trial (a variant that returns no rotation) is NaN and
    counted, and the aggregates use the valid trials."""
    (n,) = key
    settings = experiment.settings
    ddof = settings.aggregation.ddof
    model_points, measured, _ = protocol_draws(experiment, n)
    sets, draws = measured.shape[:2]
    flat_model = np.broadcast_to(model_points[:, None], measured.shape).reshape(-1, n, 3)
    reference = settings.historical.reference
    order = [reference, *(name for name in names if name != reference)]
    results = {}
    for name in order:
        T, outcomes = estimate_each(name, model_points=flat_model, measured_points=measured.reshape(-1, n, 3))
        results[name] = (estimated_parameters(T).reshape(sets, draws, 4), outcomes)
    # One resampling of the point sets for every estimator: the intervals and ratios are paired, like the draws.
    chosen = resampled_sets(sets, bootstrap_rng(experiment, n))
    reference_sd = set_sd(results[reference][0], ddof)
    reference_value = mean_of_set_sd_of_valid(results[reference][0], ddof)
    rows = []
    for name in names:
        parameters, outcomes = results[name]
        value = mean_of_set_sd_of_valid(parameters, ddof)
        low, high = studentized_interval(mean_and_se, (set_sd(parameters, ddof),), chosen)
        ratio = value / reference_value
        ratio_low, ratio_high = studentized_interval(ratio_and_se, (set_sd(parameters, ddof), reference_sd), chosen)
        row = {
            "estimator": name,
            "n_points": n,
            "trials": len(outcomes),
            "failed": sum(bool(o) for o in outcomes),
            "failures": failure_summary(outcomes),
        }
        for i, p in enumerate(PARAMETERS):
            row |= {
                f"sd_{p}": float(value[i]),
                f"sd_{p}_low": float(low[i]),
                f"sd_{p}_high": float(high[i]),
                f"ratio_{p}": float(ratio[i]),
                f"ratio_{p}_low": float(ratio_low[i]),
                f"ratio_{p}_high": float(ratio_high[i]),
            }
        rows.append(row)
    return {"sd": rows}
