"""The Table 3 intervals cover: over replications of the whole protocol (real `dq` estimates through the kind's own
functions, each replication from its own stream), the 95% interval of the stated aggregate holds the aggregate's
expectation in 95% of replications, within binomial error."""

import numpy as np
import pytest

from rigidbench import estimators
from rigidbench.experiments import scenes
from rigidbench.experiments.config import CONFIG_DIR, load
from rigidbench.experiments.kinds.montecarlo import run
from rigidbench.experiments.table3 import draws as table3_draws
from rigidbench.experiments.table3 import prediction, statistics
from rigidbench.experiments.table3.protocol import PARAMETERS

REPLICATIONS = 1000
COVERAGE_STREAM = 90  # (seed, N, 90, r): apart from every stream the kind itself draws from
BINOMIAL_SES = 3


def _replicated_set_sds(experiment, n: int) -> tuple[np.ndarray, np.ndarray]:
    """(replications, sets, 4) twice: each replication's per-set sds of the `dq` estimates, and its sets'
    first-order sds."""
    out, first_order = [], []
    for start in range(0, REPLICATIONS, run.SPREAD_CHUNK):
        draws = [
            table3_draws.protocol_draws(experiment, n, COVERAGE_STREAM, r)
            for r in range(start, min(start + run.SPREAD_CHUNK, REPLICATIONS))
        ]
        model_points, measured = np.stack([d[0] for d in draws]), np.stack([d[1] for d in draws])
        parameters = statistics.estimated_parameters(estimators.get("dq").estimate(model_points[:, :, None], measured))
        out.append(statistics.set_sd(parameters, experiment.settings.aggregation.ddof))
        first_order.append(prediction.predicted_set_sd(model_points, draws[0][2], experiment.settings.noise.sigma))
    return np.concatenate(out), np.concatenate(first_order)


@pytest.mark.slow
@pytest.mark.parametrize("n", [5, 10, 20, 30])
def test_the_table3_interval_covers_the_expected_aggregate(n):
    experiment = load(CONFIG_DIR / "table3.toml")
    set_sds, first_order = _replicated_set_sds(experiment, n)
    settings = experiment.settings
    population = prediction.population_set_sd(
        scenes.rng_for(experiment, n, run.POPULATION_STREAM),
        scenes.model_of(settings.scene).vertices,
        n,
        scenes.true_motion(settings.motion),
        settings.noise.sigma,
    )
    # The target: the aggregate's expectation, the grand mean of the replications (each weighs 1/1000 in it, and
    # its own error, 3% of the aggregate's sd, moves the coverage by far less than the band below).
    target = set_sds.mean(axis=1).mean(axis=0)
    rng = np.random.default_rng([experiment.seed, n, COVERAGE_STREAM])
    covered = np.zeros(4, dtype=int)
    for values, sigma_k in zip(set_sds, first_order, strict=True):
        chosen = statistics.resampled_sets(len(values), rng)
        _, low, high = statistics.expected_aggregate_interval(values, sigma_k, population, chosen)
        covered += (low <= target) & (target <= high)
    coverage = covered / REPLICATIONS
    band = BINOMIAL_SES * np.sqrt(statistics.CONFIDENCE * (1 - statistics.CONFIDENCE) / REPLICATIONS)
    assert (np.abs(coverage - statistics.CONFIDENCE) <= band).all(), dict(zip(PARAMETERS, coverage, strict=True))
