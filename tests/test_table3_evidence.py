"""Table 3's evidence: the protocol's limits and the aggregate's distribution, and the report's verdicts, which must
follow the data (flip the data, the sentence changes)."""

import itertools

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from rigidbench import estimators
from rigidbench.estimators.geometry import homogeneous, rotation_about
from rigidbench.experiments import runner
from rigidbench.experiments.config import CONFIG_DIR, load
from rigidbench.experiments.kinds.historical import report as historical_report
from rigidbench.experiments.kinds.montecarlo import report as table3_report
from rigidbench.experiments.kinds.montecarlo import run as table3_run
from rigidbench.experiments.kinds.sensitivity import report as sensitivity_report
from rigidbench.experiments.stats import holm
from rigidbench.experiments.table3 import draws as table3_draws
from rigidbench.experiments.table3 import limits as table3_limits
from rigidbench.experiments.table3 import prediction, statistics
from rigidbench.experiments.table3.protocol import PARAMETERS

SIGMA, EXTENTS, AXIS = 0.5, (322.0, 84.0, 151.0), (3.0, 4.0, 6.0)
T_TRUE = homogeneous(rotation_about(AXIS, np.radians(36.0)), np.array([7.0, 8.0, 13.0]))


def _binomial_band(p: float, trials: int, alpha: float = 1e-6) -> float:
    """Half-width of the acceptance band of a Monte Carlo frequency of probability p (normal approximation, with
    a floor for p near 0 or 1): the frequency misses it with probability below alpha."""
    return stats.norm.isf(alpha / 2) * np.sqrt(max(p * (1 - p), 1 / trials) / trials)


@pytest.mark.parametrize("value", [0.90, 0.95, 0.9869, 1.02])
def test_the_aggregate_distribution_matches_simulation(value):
    rng = np.random.default_rng(7)
    trials = 200_000
    simulated = np.sqrt(rng.chisquare(19, (trials, 25)) / 19).mean(axis=1)
    p = table3_limits.probability_mean_sd_at_most(value, 1.0, sets=25, draws=20)
    assert abs((simulated <= value).mean() - p) <= _binomial_band(p, trials)


def test_the_aggregate_distribution_scales_with_the_sd_and_reaches_the_tails():
    p = table3_limits.probability_mean_sd_at_most(0.133, 0.158, sets=25, draws=20)
    assert p == table3_limits.probability_mean_sd_at_most(0.133 / 0.158, 1.0, sets=25, draws=20)
    assert 0 < p < 1e-4  # deep in the tail, where 200,000 simulations would see nothing
    assert table3_limits.probability_mean_sd_at_most(0.0, 1.0, 25, 20) == 0.0
    assert table3_limits.probability_mean_sd_at_most(3.0, 1.0, 25, 20) == pytest.approx(1.0, abs=1e-12)


def test_c4_is_the_mean_of_the_sample_sd():
    rng = np.random.default_rng(3)
    draws = rng.standard_normal((200_000, 20))
    sd = draws.std(axis=1, ddof=1)
    assert abs(sd.mean() - prediction.c4(20)) <= 6 * sd.std() / np.sqrt(len(sd))


@pytest.mark.parametrize(
    ("points", "radius"),
    [
        ([[0, 0], [2, 0], [1, 0.1]], 1.0),  # obtuse: the long side's circle
        ([[1, 0], [-1, 0], [0, 1], [0, -1]], 1.0),
        ([[0, 0], [1, 0], [0.5, np.sqrt(3) / 2]], 1 / np.sqrt(3)),  # equilateral: the circumcircle
        ([[0, 0], [1, 0], [2, 0]], 1.0),  # collinear
    ],
)
def test_smallest_enclosing_circle(points, radius):
    assert table3_limits._enclosing_radius(np.array(points, dtype=float)) == pytest.approx(radius, rel=1e-12)


def test_the_translation_limit_is_reached_at_the_centroid_and_only_there():
    rng = np.random.default_rng(11)
    for n in (5, 10, 30):
        points = rng.uniform(0, EXTENTS, (n, 3))
        centred = points - points.mean(axis=0)
        at_centroid = estimators.pose_standard_deviations(
            estimators.covariance(centred, T_TRUE, point_sigma=SIGMA), T_TRUE
        )
        elsewhere = estimators.pose_standard_deviations(
            estimators.covariance(points, T_TRUE, point_sigma=SIGMA), T_TRUE
        )
        limit = table3_limits.translation_limit(SIGMA, n)
        assert np.allclose(at_centroid[:3], limit, rtol=1e-12)
        assert (elsewhere[:3] > limit).all()


def test_no_point_set_in_the_box_beats_the_rotation_limit():
    # Random sets, sets on the box's corners (where the inertia is largest) and every side order: the first-order
    # theta sd never falls below the limit, and the corners come within a factor 2 of it (the bound is not loose).
    rng = np.random.default_rng(5)
    corners = np.array(list(itertools.product([0, 1], repeat=3)), dtype=float)
    for n in (5, 10, 30):
        limit = table3_limits.rotation_limit_deg(SIGMA, n, EXTENTS, AXIS)
        closest = np.inf
        for order in itertools.permutations(EXTENTS):
            random_sets = rng.uniform(0, order, (500, n, 3))
            picks = rng.integers(0, 8, (500, n))
            picks[:, :3] = [0, 3, 5]  # three corners off one line: every set fixes the rotation
            corner_sets = corners[picks] * order
            corner_sets += rng.normal(0, 1e-3, corner_sets.shape)  # distinct points
            sets = np.concatenate([random_sets, corner_sets])
            sd = estimators.pose_standard_deviations(estimators.covariance(sets, T_TRUE, point_sigma=SIGMA), T_TRUE)
            theta = np.degrees(sd[:, 3])
            assert (theta >= limit * (1 - 1e-12)).all(), (n, order)
            closest = min(closest, theta.min() / limit)
        assert closest <= 2


def test_the_set_bootstrap_interval_covers_the_expected_aggregate():
    # Gaussian estimates with a known sd per set: the 95% interval of the mean-of-set-sd over resampled sets covers
    # its expectation in about 95% of replications (at least 85% of 200, a binomial bound at 1e-6). The protocol's
    # own replications are in tests/test_table3_coverage.py.
    rng = np.random.default_rng(2)
    sets, draws, replications = 10, 10, 200
    set_sd = rng.uniform(0.5, 2.0, (sets, 1, 4))
    expected = prediction.expected_mean_of_set_sd(set_sd[:, 0], draws, ddof=1)
    covered = np.zeros(4, dtype=int)
    for _ in range(replications):
        values = statistics.set_sd(set_sd * rng.standard_normal((sets, draws, 4)), 1)
        chosen = statistics.resampled_sets(sets, rng)
        low, high = statistics.studentized_interval(statistics.mean_and_se, (values,), chosen)
        covered += (low <= expected) & (expected <= high)
    assert covered.min() >= stats.binom.ppf(1e-6, replications, 0.95), covered


def test_the_paired_ratio_interval_of_identical_columns_is_one():
    rng = np.random.default_rng(4)
    values = rng.uniform(0.5, 2.0, (25, 4))
    chosen = statistics.resampled_sets(25, rng)
    low, high = statistics.studentized_interval(statistics.ratio_and_se, (values, values), chosen)
    assert (low == 1).all() and (high == 1).all()


@pytest.mark.parametrize("value", [0.9, 1.0, 1.1])
def test_the_conditional_distribution_matches_simulation(value):
    rng = np.random.default_rng(8)
    set_sd = rng.lognormal(0.0, 0.6, 25)  # unequal sets, as at N = 5
    trials = 200_000
    simulated = (set_sd * np.sqrt(rng.chisquare(19, (trials, 25)) / 19)).mean(axis=1)
    scaled = value * float(np.median(simulated))
    p, low, high = prediction.conditional_p_and_range(np.array([scaled]), set_sd, draws=20, ddof=1)
    tail = min((simulated <= scaled).mean(), (simulated >= scaled).mean())
    assert abs(p[0] - 2 * tail) <= 2 * _binomial_band(tail, trials)
    assert np.quantile(simulated, 0.025) == pytest.approx(low, rel=2e-3)
    assert np.quantile(simulated, 0.975) == pytest.approx(high, rel=2e-3)


# --- verdicts follow the data --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def table3_tables():
    experiment = load(
        CONFIG_DIR / "table3.toml", overrides={"sizes": [5, 10, 20, 30], "estimators": ["dq", "arun-svd"]}
    )
    return experiment, runner.tables(experiment, ["dq", "arun-svd"])


def _joined(lines: list[str]) -> str:
    return "\n".join(lines)


def _verdicts(tables, experiment, **replaced) -> str:
    """The verdict text with some tables replaced (sd, agreement, limits, ranges)."""
    ranges = replaced.get("ranges", table3_report.protocol_ranges(tables["seeds"], None)[0])
    sd, agreement, limits = (replaced.get(role, tables[role]) for role in ("sd", "agreement", "limits"))
    return _joined(table3_report.verdicts(sd, agreement, limits, ranges, experiment))


def test_table3_verdicts_follow_the_data(table3_tables):
    experiment, tables = table3_tables
    sd, agreement, limits = tables["sd"], tables["agreement"], tables["limits"]
    before = _verdicts(tables, experiment)
    assert "give the same answer" in before and "does not reproduce" in before

    apart = agreement.copy()
    apart.loc[apart.estimator == "dq", "max_rotation_difference_deg"] = 1e-3
    assert "give different answers" in _verdicts(tables, experiment, agreement=apart)

    advantage = sd.copy()
    svd = advantage.estimator == "arun-svd"
    for p in "xyz":
        for column in (f"sd_{p}", f"sd_{p}_low", f"sd_{p}_high"):
            advantage.loc[svd, column] *= 10
    assert "translation advantage reproduces" in _verdicts(tables, experiment, sd=advantage)

    possible = limits.assign(probability_at_most=1.0, probability_holm=1.0)
    text = _verdicts(tables, experiment, limits=possible)
    assert "Every published value is attainable** under the stated reading" in text and "no geometry" not in text
    impossible = limits.assign(probability_at_most=1e-9, probability_holm=1e-8)
    assert f"**{len(limits)} published values no geometry or origin can produce** under the stated reading" in (
        _verdicts(tables, experiment, limits=impossible)
    )
    # The raw P alone does not make a cell unattainable: the verdict is on the Holm-adjusted one.
    raw_only = limits.assign(probability_at_most=1e-9, probability_holm=0.5)
    assert "Every published value is attainable" in _verdicts(tables, experiment, limits=raw_only)


def _rescaled(experiment, sd: pd.DataFrame, scale: float) -> pd.DataFrame:
    """The sd table with every aggregate scaled and its conditional p recomputed from the same point sets."""
    settings = experiment.settings
    out = sd.copy()
    for n in settings.sizes:
        model_points, _, T_true = table3_draws.protocol_draws(experiment, n)
        sigma_k = prediction.predicted_set_sd(model_points, T_true, settings.noise.sigma)
        rows = out.n_points == n
        for i, p in enumerate(PARAMETERS):
            values = out.loc[rows, f"sd_{p}"].to_numpy() * scale
            out.loc[rows, f"sd_{p}"] = values
            out.loc[rows, f"first_order_p_{p}"] = prediction.conditional_p_and_range(
                values, sigma_k[:, i], settings.trials.noise_draws, settings.aggregation.ddof
            )[0]
    return out


def test_the_first_order_check_has_power(table3_tables):
    # Given the drawn point sets, a regenerated column 6% off its first-order distribution fails the whole-table
    # test (Holm over the 16 cells), in either direction; the values as regenerated pass it.
    experiment, tables = table3_tables
    assert "first-order prediction holds" in _verdicts(tables, experiment)
    for scale in (0.94, 1.06):
        scaled = _rescaled(experiment, tables["sd"], scale)
        assert "first-order prediction does not hold" in _verdicts(tables, experiment, sd=scaled), scale


def test_the_reproduce_verdicts_follow_the_ranges(table3_tables):
    experiment, tables = table3_tables
    ranges, source = table3_report.protocol_ranges(tables["seeds"], None)
    assert "seed spread" in source and set(ranges.method) == {"DQ", "SVD"} and len(ranges) == 32
    svd = int(ranges[ranges.method == "SVD"].reproduced.sum())
    assert f"Published SVD column: {svd} of 16 cells reproduce" in _verdicts(tables, experiment, ranges=ranges)
    text = _verdicts(tables, experiment, ranges=ranges.assign(reproduced=True))
    assert "Published SVD column: 16 of 16 cells reproduce" in text and "range at every N" in text


def test_the_readings_study_replaces_the_seed_spread_when_present(table3_tables):
    _, tables = table3_tables
    sizes = sorted(set(tables["seeds"].n_points))
    readings = pd.DataFrame(
        [
            {
                "aggregation": aggregation,
                "origin": "corner",
                "sampling": "without",
                "N": n,
                "parameter": "x",
                "method": "DQ",
                "published": 0.133,
                "median": 0.25,
                "low": low,
                "high": 0.3,
                "p_value": 0.5,
                "reproduced": reproduced,
            }
            for n in sizes
            for aggregation, low, reproduced in (("mean_sd_ddof1", 0.1, True), ("median_sd", 0.2, False))
        ]
    )
    ranges, source = table3_report.protocol_ranges(tables["seeds"], readings)
    assert "table3_readings.csv" in source
    assert len(ranges) == len(sizes) and (ranges.low == 0.1).all() and ranges.reproduced.all()
    # A readings study that misses one of this experiment's sizes does not stand in for it: the seed spread does.
    _, source = table3_report.protocol_ranges(tables["seeds"], readings[readings["N"] != sizes[0]])
    assert "seed spread" in source


def test_the_seed_spread_is_apart_from_the_config_seed(table3_tables):
    experiment, tables = table3_tables
    seeds = tables["seeds"]
    assert (seeds.seeds == experiment.settings.seed_spread.seeds).all() and len(seeds) == 16
    dq = tables["sd"][tables["sd"].estimator == "dq"].set_index("n_points")
    for row in seeds.itertuples():
        assert row.value == dq.loc[row.n_points, f"sd_{row.parameter}"]  # the config seed's own value
        assert row.low < row.mean < row.high and row.sd > 0
    first = table3_draws.protocol_draws(experiment, 10, table3_run.SEED_SPREAD_STREAM, 0)[1]
    assert not np.array_equal(first, table3_draws.protocol_draws(experiment, 10)[1])


def test_the_report_tables_follow_the_paper(table3_tables):
    experiment, tables = table3_tables
    layout = table3_report._paper_layout(tables["sd"], experiment.settings.sizes)
    assert list(layout.columns[1:5]) == ["SVD x", "SVD y", "SVD z", "SVD theta (deg)"]
    assert layout.loc[layout.N == 10, "DQ x"].iloc[0].startswith("0.133 / ")
    collapsed = table3_report._estimators_table(tables["sd"], "dq", experiment.settings.sizes)
    assert list(collapsed.N) == experiment.settings.sizes and (collapsed.estimator == "`arun-svd`").all()


def test_table3_feasibility_is_the_probability_at_the_limit(table3_tables):
    _, tables = table3_tables
    limits = tables["limits"]
    # The published DQ x at N = 10 (0.133) lies below sigma / sqrt(10) = 0.158: not attainable.
    cell = limits[(limits.method == "DQ") & (limits.n_points == 10) & (limits.parameter == "x")].iloc[0]
    assert cell.limit == pytest.approx(0.5 / np.sqrt(10), rel=1e-15) and cell.probability_holm < 1e-3
    assert "not attainable" in table3_report.feasibility(cell)
    # Probabilities grow with the published value, at a fixed limit.
    for _, group in limits.groupby(["n_points", "parameter"]):
        ordered = group.sort_values("published")
        assert ordered.probability_at_most.is_monotonic_increasing


def test_table3_limits_state_each_distinct_published_value_once(table3_tables):
    # 28 distinct values (the methods share their theta) in one family: Holm over all of them, every size at once.
    _, tables = table3_tables
    limits = tables["limits"]
    assert len(limits) == len(set(zip(limits.n_points, limits.parameter, limits.published, strict=True))) == 28
    assert (limits[limits.parameter == "theta_deg"].method == "SVD and DQ").all()
    assert limits.probability_holm.to_numpy() == pytest.approx(holm(limits.probability_at_most))
    assert (limits.probability_holm >= limits.probability_at_most).all()
    for method in ("SVD", "DQ"):
        assert table3_report._limit_of(limits, method, 10, "theta_deg").method == "SVD and DQ"


def test_sensitivity_verdicts_follow_the_data():
    features = pd.DataFrame(
        {
            "group": ["stand-in", "origin"],
            "variant": ["the stand-in", "origin at the centroid"],
            "levels_reproduced": [3, 5],
            "cells": [16, 16],
            "theta_ratio": [1.86, 1.85],
            "theta_ratio_low": [1.7, 1.7],
            "theta_ratio_high": [2.0, 2.0],
            "published_theta_ratio": [1.24, 1.24],
            "scaling_reproduced": [False, False],
            "orderings_reproduced": [2, 1],
            "sizes": [4, 4],
        }
    )
    levels = pd.DataFrame(
        {
            "group": ["stand-in", "origin"],
            "variant": ["the stand-in", "origin at the centroid"],
            "n_points": [10, 10],
            "parameter": ["x", "x"],
            "expected": [0.25, 0.16],
            "low": [0.2, 0.15],
            "high": [0.3, 0.17],
            "published": [0.133, 0.133],
            "consistent": [False, False],
        }
    )
    text = _joined(sensitivity_report.verdicts(features, levels))
    assert "No geometry tried reproduces theta's fall" in text and "N = 10 x 0.133" in text
    reproduced = features.assign(scaling_reproduced=[False, True], levels_reproduced=[3, 16])
    text = _joined(sensitivity_report.verdicts(reproduced, levels.assign(consistent=[False, True])))
    assert "No geometry tried reproduces theta's fall" not in text and "reproduced by 1 of 2 variants" in text
    assert "outside every variant's range" not in text


def test_historical_verdicts_follow_the_data():
    sizes = [5, 10, 20, 30]
    paper = pd.read_csv(CONFIG_DIR.parent / "published" / "table3.csv")
    svd, dq = (paper[paper.method == m].set_index("n_points") for m in ("SVD", "DQ"))
    rows = []
    for n in sizes:
        row = {"estimator": "historical-x", "n_points": n}
        for p in ("x", "y", "z", "theta_deg"):
            ratio = float(svd.loc[n, f"sd_{p}"] / dq.loc[n, f"sd_{p}"])
            row |= {
                f"sd_{p}": float(svd.loc[n, f"sd_{p}"]),
                f"ratio_{p}": ratio,
                f"ratio_{p}_low": ratio * 0.9,
                f"ratio_{p}_high": ratio * 1.1,
            }
        rows.append(row)
    matching = pd.DataFrame(rows)
    found = historical_report.pattern(matching, "historical-x", sizes)
    assert found["reproduces"]
    assert "reproduce(s) the published SVD column" in _joined(historical_report.verdicts({"historical-x": found}))
    off = matching.assign(ratio_x_low=matching.ratio_x * 2, ratio_x_high=matching.ratio_x * 3)
    missed = historical_report.pattern(off, "historical-x", sizes)
    assert not missed["reproduces"] and missed["ratios_inside"] == 8
    assert "No candidate defect reproduces" in _joined(historical_report.verdicts({"historical-x": missed}))
