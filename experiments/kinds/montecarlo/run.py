"""Running a monte-carlo experiment (the paper's Table 3): point sets x noise draws per size, every estimator,
each aggregate with its bootstrap interval and its first-order distribution given the drawn point sets, every
cell's spread over independent replications of the protocol, and the limits of the protocol."""

import numpy as np

from rigidbench import estimators
from rigidbench.estimators.geometry import rotation_error_deg

from ... import paper_values, scenes
from ...experiment import Experiment
from ...table3.draws import bootstrap_rng, protocol_draws
from ...table3.limits import probability_mean_sd_at_most, protocol_limits, with_holm
from ...table3.prediction import (
    conditional_p_and_range,
    expected_mean_of_set_sd,
    expected_sample_sd,
    population_set_sd,
    predicted_set_sd,
)
from ...table3.protocol import PARAMETERS
from ...table3.statistics import AGGREGATIONS, estimated_parameters, expected_aggregate_interval, resampled_sets, set_sd

AGREEMENT_REFERENCE = "arun-svd"
POPULATION_STREAM = 4  # the sets whose first-order sds stand for all possible sets: (seed, N, 4)
SEED_SPREAD_STREAM = 3  # replication r: (seed, N, 3, r), apart from the aggregation study's (seed, N, 2, r)
SPREAD_CHUNK = 50  # replications estimated at once: at N = 30, 50 x 500 problems hold 18 MB of points
LIMITS = ("limits",)
"""The cell of the protocol's limits: every size at once, so their P values are adjusted as one family."""
SHARED = "SVD and DQ"
"""The method of a published value both columns give (the paper prints one theta for both)."""


def aggregate(parameters: np.ndarray, ddof: int) -> dict[str, float]:
    """parameters (sets, draws, 4): sd over the draws of each set, averaged over sets; and the pooled sd."""
    per_set = AGGREGATIONS["mean-of-set-sd"](parameters, ddof)
    pooled = AGGREGATIONS["pooled-sd"](parameters, ddof)
    row = {f"sd_{p}": float(v) for p, v in zip(PARAMETERS, per_set, strict=True)}
    row |= {f"pooled_sd_{p}": float(v) for p, v in zip(PARAMETERS, pooled, strict=True)}
    return row


def cells(experiment: Experiment, names: list[str]) -> list[tuple]:
    """One cell per number of points, with its own random stream, and one of the limits of every size."""
    return [(n,) for n in experiment.settings.sizes] + [LIMITS]


def run_cell(experiment: Experiment, names: list[str], key: tuple, data_dir=None) -> dict[str, list[dict]]:
    """At one size: the sd rows per estimator with intervals, the prediction and where each aggregate falls in
    its first-order distribution; each estimator's largest difference from the reference; every cell's spread
    over replications of the protocol. The limits cell: the protocol's limits against the published values."""
    if key == LIMITS:
        return {"limits": limit_rows(experiment)}
    (n,) = key
    settings = experiment.settings
    ddof, draws = settings.aggregation.ddof, settings.trials.noise_draws
    model_points, measured, T_true = protocol_draws(experiment, n)
    sigma_k = predicted_set_sd(model_points, T_true, settings.noise.sigma)
    predicted = expected_mean_of_set_sd(sigma_k, draws, ddof)
    results = {name: estimators.get(name).estimate(model_points[:, None], measured) for name in names}
    parameters = {name: estimated_parameters(T) for name, T in results.items()}
    chosen = resampled_sets(len(model_points), bootstrap_rng(experiment, n))
    population = population_set_sd(
        scenes.rng_for(experiment, n, POPULATION_STREAM),
        scenes.model_of(settings.scene).vertices,
        n,
        T_true,
        settings.noise.sigma,
    )
    rows = _sd_rows(n, parameters, (sigma_k, population), predicted, (ddof, draws), chosen)
    reference_name = AGREEMENT_REFERENCE if AGREEMENT_REFERENCE in results else names[0]
    reference = results[reference_name]
    agreement = [
        {
            "estimator": name,
            "n_points": n,
            "reference": reference_name,
            "max_translation_difference": float(np.abs(T[..., :3, 3] - reference[..., :3, 3]).max()),
            "max_rotation_difference_deg": float(rotation_error_deg(T[..., :3, :3], reference[..., :3, :3]).max()),
        }
        for name, T in results.items()
    ]
    spread_name = settings.seed_spread.estimator
    stated = parameters.get(spread_name)
    if stated is None:
        stated = estimated_parameters(estimators.get(spread_name).estimate(model_points[:, None], measured))
    return {"sd": rows, "agreement": agreement, "seeds": seed_spread_rows(experiment, n, stated)}


def _sd_rows(n: int, parameters: dict, first_order, predicted, protocol: tuple[int, int], chosen) -> list[dict]:
    """Per estimator: the aggregates, the expected aggregate with its 95% interval over the point sets (the same
    resamplings for every estimator, so paired like their draws), the prediction and each aggregate's conditional
    p and range."""
    ddof, draws = protocol
    sigma_k, population = first_order
    values = {name: AGGREGATIONS["mean-of-set-sd"](p, ddof) for name, p in parameters.items()}
    conditional = [
        conditional_p_and_range(np.array([v[i] for v in values.values()]), sigma_k[:, i], draws, ddof)
        for i in range(len(PARAMETERS))
    ]
    rows = []
    for j, (name, p) in enumerate(parameters.items()):
        expected, low, high = expected_aggregate_interval(set_sd(p, ddof), sigma_k, population, chosen)
        row = {"estimator": name, "n_points": n} | aggregate(p, ddof)
        for i, q in enumerate(PARAMETERS):
            row |= {
                f"expected_sd_{q}": float(expected[i]),
                f"sd_{q}_low": float(low[i]),
                f"sd_{q}_high": float(high[i]),
                f"predicted_sd_{q}": float(predicted[i]),
                f"first_order_p_{q}": float(conditional[i][0][j]),
                f"first_order_low_{q}": conditional[i][1],
                f"first_order_high_{q}": conditional[i][2],
            }
        rows.append(row)
    return rows


def seed_spread(experiment: Experiment, n: int) -> np.ndarray:
    """(seeds, 4): the stated aggregate of `seed_spread.estimator` over independent replications of the whole
    protocol at N = n, each from its own stream (none shares the config seed's draws)."""
    settings = experiment.settings
    spread = settings.seed_spread
    estimator = estimators.get(spread.estimator)
    out = []
    for start in range(0, spread.seeds, SPREAD_CHUNK):
        draws = [
            protocol_draws(experiment, n, SEED_SPREAD_STREAM, r)
            for r in range(start, min(start + SPREAD_CHUNK, spread.seeds))
        ]
        model_points = np.stack([d[0] for d in draws])
        measured = np.stack([d[1] for d in draws])
        parameters = estimated_parameters(estimator.estimate(model_points[:, :, None], measured))
        out.append(AGGREGATIONS["mean-of-set-sd"](parameters, settings.aggregation.ddof))
    return np.concatenate(out)


def seed_spread_rows(experiment: Experiment, n: int, stated: np.ndarray) -> list[dict]:
    """Per parameter: the config seed's aggregate (`stated`, (sets, draws, 4)) beside its mean, sd and central
    95% range over the replications."""
    settings = experiment.settings
    values = seed_spread(experiment, n)
    value = AGGREGATIONS["mean-of-set-sd"](stated, settings.aggregation.ddof)
    low, high = np.quantile(values, [0.025, 0.975], axis=0)
    return [
        {
            "n_points": n,
            "parameter": p,
            "estimator": settings.seed_spread.estimator,
            "seeds": len(values),
            "value": float(value[i]),
            "mean": float(values[:, i].mean()),
            "sd": float(values[:, i].std(ddof=1)),
            "low": float(low[i]),
            "high": float(high[i]),
        }
        for i, p in enumerate(PARAMETERS)
    ]


def limit_rows(experiment: Experiment) -> list[dict]:
    """Per distinct published value (one row for a value both methods give): the lowest sd any geometry and
    origin allow under the protocol (first order), the probability that the stated aggregation falls as low as
    the published value even there, and that probability Holm-adjusted over every row (every size at once)."""
    settings = experiment.settings
    sets, draws, ddof = settings.trials.point_sets, settings.trials.noise_draws, settings.aggregation.ddof
    table = paper_values.table3()
    rows = []
    for n in settings.sizes:
        limits = protocol_limits(settings, n)
        cells = table[table.n_points == n].set_index("method")
        for p in PARAMETERS:
            values = {method: float(cells.loc[method, f"sd_{p}"]) for method in ("SVD", "DQ") if method in cells.index}
            shared = len(values) == 2 and len(set(values.values())) == 1
            for method, value in ({SHARED: values["DQ"]} if shared else values).items():
                rows.append(
                    {
                        "method": method,
                        "n_points": n,
                        "parameter": p,
                        "published": value,
                        "limit": limits[p],
                        "expected_at_limit": float(expected_sample_sd(limits[p], draws, ddof)),
                        "probability_at_most": probability_mean_sd_at_most(value, limits[p], sets, draws, ddof),
                    }
                )
    return with_holm(rows)
