"""Running a historical-svd experiment: the Table 3 draws through each variant and the reference, each aggregate
with its interval and its ratio to the reference's on paired resamplings."""

import numpy as np

from ...config import Experiment
from ...trials import estimate_each, failure_summary
from ..montecarlo import PARAMETERS
from ..montecarlo.run import bootstrap_rng, protocol_draws
from ..montecarlo.statistics import (
    bootstrap_aggregates,
    estimated_parameters,
    mean_of_set_sd_of_valid,
    percentile_interval,
)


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
    results, resampled = {}, {}
    for name in order:
        T, outcomes = estimate_each(name, model_points=flat_model, measured_points=measured.reshape(-1, n, 3))
        parameters = estimated_parameters(T).reshape(sets, draws, 4)
        results[name] = (parameters, outcomes)
        resampled[name] = bootstrap_aggregates(parameters, ddof, bootstrap_rng(experiment, n), mean_of_set_sd_of_valid)
    reference_value = mean_of_set_sd_of_valid(results[reference][0], ddof)
    rows = []
    for name in names:
        parameters, outcomes = results[name]
        value = mean_of_set_sd_of_valid(parameters, ddof)
        low, high = percentile_interval(resampled[name])
        ratio = value / reference_value
        ratio_low, ratio_high = percentile_interval(resampled[name] / resampled[reference])
        row = {"estimator": name, "n_points": n, "trials": len(outcomes), "failed": sum(bool(o) for o in outcomes),
               "failures": failure_summary(outcomes)}  # fmt: skip
        for i, p in enumerate(PARAMETERS):
            row |= {f"sd_{p}": float(value[i]), f"sd_{p}_low": float(low[i]), f"sd_{p}_high": float(high[i]),
                    f"ratio_{p}": float(ratio[i]), f"ratio_{p}_low": float(ratio_low[i]),
                    f"ratio_{p}_high": float(ratio_high[i])}  # fmt: skip
        rows.append(row)
    return {"sd": rows}
