"""The Table 3 intervals cover: over replications of the whole protocol (real `dq` estimates through the kind's own
functions, each replication from its own stream), the 95% interval of the stated aggregate holds the aggregate's
expectation in 95% of replications, within binomial error."""

import numpy as np
import pytest

import estimators
from experiments.config import CONFIG_DIR, load
from experiments.kinds.montecarlo import run, statistics

REPLICATIONS = 1000
COVERAGE_STREAM = 90  # (seed, N, 90, r): apart from every stream the kind itself draws from
BINOMIAL_SES = 3


def _replicated_set_sds(experiment, n: int) -> np.ndarray:
    """(replications, sets, 4): each replication's per-set sds of the `dq` estimates."""
    out = []
    for start in range(0, REPLICATIONS, run.SPREAD_CHUNK):
        draws = [run.protocol_draws(experiment, n, COVERAGE_STREAM, r)
                 for r in range(start, min(start + run.SPREAD_CHUNK, REPLICATIONS))]  # fmt: skip
        model_points, measured = np.stack([d[0] for d in draws]), np.stack([d[1] for d in draws])
        parameters = statistics.estimated_parameters(estimators.get("dq").estimate(model_points[:, :, None], measured))
        out.append(statistics.set_sd(parameters, experiment.settings.aggregation.ddof))
    return np.concatenate(out)


@pytest.mark.slow
@pytest.mark.parametrize(
    "n",
    [
        # At N = 5 a few of the possible point sets are nearly collinear (the per-set sd's skewness over the sets the
        # protocol can draw is 6-8): 25 sets rarely hold one, so no interval from them reaches 95% (measured
        # 0.88-0.93 here). Strict: an interval that comes to cover there must say so.
        pytest.param(5, marks=pytest.mark.xfail(strict=True, reason="heavy-tailed set sds at N = 5")),
        10,
        20,
        30,
    ],
)
def test_the_table3_interval_covers_the_expected_aggregate(n):
    experiment = load(CONFIG_DIR / "table3.toml")
    set_sds = _replicated_set_sds(experiment, n)
    # The target: the aggregate's expectation, the grand mean of the replications (each weighs 1/1000 in it, and
    # its own error, 3% of the aggregate's sd, moves the coverage by far less than the band below).
    target = set_sds.mean(axis=1).mean(axis=0)
    rng = np.random.default_rng([experiment.seed, n, COVERAGE_STREAM])
    covered = np.zeros(4, dtype=int)
    for values in set_sds:
        chosen = statistics.resampled_sets(len(values), rng)
        low, high = statistics.studentized_interval(statistics.mean_and_se, (values,), chosen)
        covered += (low <= target) & (target <= high)
    coverage = covered / REPLICATIONS
    band = BINOMIAL_SES * np.sqrt(statistics.CONFIDENCE * (1 - statistics.CONFIDENCE) / REPLICATIONS)
    assert (np.abs(coverage - statistics.CONFIDENCE) <= band).all(), dict(zip(run.PARAMETERS, coverage, strict=True))
