"""The crossed readings study (experiments/kinds/readings): its first-order model against `estimators.covariance`
and full Monte Carlo, its exact laws at the limit, its sigma interval, Holm, and verdicts that follow the data."""

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from rigidbench import estimators
from rigidbench.experiments import scenes
from rigidbench.experiments.config import CONFIG_DIR, load
from rigidbench.experiments.kinds.readings import AGGREGATIONS, ORIGINS, STATED
from rigidbench.experiments.kinds.readings import report as readings_report
from rigidbench.experiments.kinds.readings import run as readings
from rigidbench.experiments.stats import holm

EXPERIMENT = load(CONFIG_DIR / "table3_readings.toml")
VERTICES = scenes.model_of(EXPERIMENT.settings.scene).vertices
T_TRUE = scenes.true_motion(EXPERIMENT.settings.motion)
SIGMA = EXPERIMENT.settings.noise.sigma


@pytest.mark.parametrize("sampling", ["without", "with"])
def test_the_closed_form_is_the_covariance_of_the_estimators_at_every_origin(sampling):
    rng = np.random.default_rng(0)
    sets = readings.draw_sets(rng, VERTICES, 5, 40, sampling)
    R, axis = (
        T_TRUE[:3, :3],
        np.array(EXPERIMENT.settings.motion.axis) / np.linalg.norm(EXPERIMENT.settings.motion.axis),
    )
    rotation = readings.rotation_covariance(sets, R, SIGMA)
    for origin in readings.origins(VERTICES).values():
        moved = sets - origin
        T = T_TRUE.copy()
        T[:3, 3] += R @ origin  # the same motion with the model's origin at `origin`
        reference = estimators.covariance(moved, T, point_sigma=SIGMA)
        np.testing.assert_allclose(rotation, reference[:, :3, :3], rtol=1e-9, atol=1e-15)
        lever = readings._cross_rows(moved.mean(axis=1) @ R.T)
        translation = SIGMA**2 / 5 * np.eye(3) + lever @ rotation @ np.swapaxes(lever, -1, -2)
        np.testing.assert_allclose(translation, reference[:, 3:, 3:], rtol=1e-9, atol=1e-12)
        theta = np.einsum("i,kij,j->k", axis, rotation, axis)
        sd = estimators.pose_standard_deviations(reference, T)
        np.testing.assert_allclose(np.sqrt(theta), sd[:, 3], rtol=1e-9)


def test_sets_drawn_with_replacement_always_fix_the_rotation():
    rng = np.random.default_rng(1)
    sets = readings.draw_sets(rng, VERTICES[:3], 3, 2000, "with")  # three vertices: most draws repeat one
    assert readings._fixes_rotation(sets).all()
    assert {len(np.unique(s, axis=0)) for s in sets} == {3}
    distinct = readings.draw_sets(rng, VERTICES, 10, 200, "without")
    assert all(len(np.unique(s, axis=0)) == 10 for s in distinct)


def test_the_origins_are_the_box_corners_centre_and_centroid():
    at = readings.origins(VERTICES)
    assert list(at) == list(ORIGINS)
    low, high = VERTICES.min(axis=0), VERTICES.max(axis=0)
    corners = {tuple(at[o]) for o in ORIGINS if o.startswith("corner")}
    assert corners == {tuple(np.where(pick, high, low)) for pick in np.ndindex(2, 2, 2)}
    np.testing.assert_array_equal(at["corner_xz"], [high[0], low[1], high[2]])
    np.testing.assert_allclose(at["centroid"], VERTICES.mean(axis=0))


@pytest.mark.slow
@pytest.mark.parametrize(("n", "sampling"), [(5, "with"), (30, "without")])
def test_the_first_order_model_matches_full_monte_carlo(n, sampling):
    """Every reading's distribution from the model against replications with real estimates (the exact check of
    the results, smaller): a two-sample KS test per cell, with the rejections a 1% test allows by chance."""
    experiment = load(
        CONFIG_DIR / "table3_readings.toml", overrides={"readings": {"replications": 4000, "exact_replications": 300}}
    )
    model = readings.first_order_aggregates(experiment, n, sampling)
    exact = readings.exact_aggregates(experiment, n, sampling)
    p = np.array([stats.ks_2samp(exact[key][:, i], model[key][:, i]).pvalue for key in model for i in range(4)])
    assert len(p) == len(AGGREGATIONS) * len(ORIGINS) * 4
    assert (p < 0.01).sum() <= stats.binom.ppf(0.999, len(p), 0.01)  # cells share draws: a generous bound
    for key in model:
        ratio = np.median(exact[key], axis=0) / np.median(model[key], axis=0)
        assert np.abs(ratio - 1).max() < 0.1, key


def test_a_model_that_is_wrong_fails_that_check():
    """The same check has power: the model at 10% more noise is rejected in most cells."""
    experiment = load(
        CONFIG_DIR / "table3_readings.toml", overrides={"readings": {"replications": 2000, "exact_replications": 200}}
    )
    louder = load(
        CONFIG_DIR / "table3_readings.toml",
        overrides={"readings": {"replications": 2000, "exact_replications": 200}, "noise": {"sigma": 0.55}},
    )
    model = readings.first_order_aggregates(louder, 10, "without")
    exact = readings.exact_aggregates(experiment, 10, "without")
    key = ("mean_sd_ddof1", "corner")
    assert all(stats.ks_2samp(exact[key][:, i], model[key][:, i]).pvalue < 1e-3 for i in range(4))


@pytest.mark.parametrize("aggregation", AGGREGATIONS)
def test_the_laws_at_the_limit_are_those_of_simulated_protocols(aggregation):
    """Every set at the limit: unit-sd Gaussian draws, aggregated, against the exact probability."""
    rng = np.random.default_rng(2)
    sets, draws = 25, 20
    trials = rng.standard_normal((20_000, sets, draws, 1))
    means = trials.mean(axis=2)
    squares = ((trials - means[:, :, None]) ** 2).sum(axis=2)
    simulated = readings.aggregates(squares, means, draws)[aggregation][:, 0]
    for ratio in np.quantile(simulated, [0.01, 0.2, 0.5, 0.9]):
        exact = readings.probability_at_most(aggregation, float(ratio), sets, draws)
        observed = (simulated <= ratio).mean()
        assert abs(exact - observed) < 4 * np.sqrt(observed * (1 - observed) / len(simulated)) + 6e-3, ratio


def test_holm_adjusts_step_down_and_keeps_order():
    np.testing.assert_allclose(holm([0.01, 0.04, 0.03, 0.005]), [0.03, 0.06, 0.06, 0.02])
    np.testing.assert_allclose(holm([0.5, 0.9]), [1.0, 1.0])  # made monotone: 0.9 may not fall below 1.0
    p = np.random.default_rng(3).random(28)
    adjusted = holm(p)
    assert (adjusted >= p).all() and (np.diff(adjusted[np.argsort(p)]) >= 0).all()


def _column(published: np.ndarray, replicated: np.ndarray) -> dict:
    rows = [
        {"N": n, "parameter": p, "published": float(v), "reproduced": True}
        for (n, p), v in zip([(10, "x"), (10, "theta_deg"), (30, "x"), (30, "theta_deg")], published, strict=True)
    ]
    values = {10: replicated[0], 30: replicated[1]}
    return readings.column_statistics(rows, values, EXPERIMENT)


def test_the_sigma_interval_holds_exactly_the_sigmas_where_the_column_fits():
    rng = np.random.default_rng(4)
    replicated = np.exp(rng.normal(0, 0.1, (2, 5000, 4))) * np.array([0.2, 0.2, 0.2, 0.05])  # (sizes, R, 4)
    centre = np.median(replicated, axis=1)
    published = np.array([centre[0, 0], centre[0, 3], centre[1, 0], centre[1, 3]]) * 1.3
    out = _column(published, replicated)
    assert out["sigma_best"] == pytest.approx(SIGMA * 1.3, rel=0.02)  # a column 1.3x higher: 1.3x the noise
    assert out["sigma_low"] < out["sigma_best"] < out["sigma_high"]
    for sigma, fits in [
        (out["sigma_low"] * 0.99, False),
        (out["sigma_low"] * 1.01, True),
        (out["sigma_high"] * 0.99, True),
        (out["sigma_high"] * 1.01, False),
    ]:
        shifted = _column(published * SIGMA / sigma, replicated)
        assert (shifted["column_p"] >= 0.05) == fits, sigma
    # A column whose shape no sigma fixes: one cell far low, one far high.
    misfit = _column(published * np.array([0.3, 1.0, 3.0, 1.0]), replicated)
    assert np.isnan(misfit["sigma_low"]) and misfit["column_p"] < 0.05


def _frames():
    rows, columns = [], []
    for aggregation in AGGREGATIONS:
        for origin in ORIGINS:
            for sampling in ("without", "with"):
                for method in ("SVD", "DQ"):
                    rows.append(
                        {
                            "aggregation": aggregation,
                            "origin": origin,
                            "sampling": sampling,
                            "N": 10,
                            "parameter": "x",
                            "method": method,
                            "published": 0.133,
                            "median": 0.25,
                            "low": 0.23,
                            "high": 0.28,
                            "range_relative_se": 0.001,
                            "p_value": 1e-4,
                            "reproduced": aggregation == "single_set" and origin == "centroid",
                        }
                    )
                    columns.append(
                        {
                            "aggregation": aggregation,
                            "origin": origin,
                            "sampling": sampling,
                            "method": method,
                            "cells": 16,
                            "reproduced_cells": 3,
                            "column_distance": 5.0,
                            "column_p": 1e-4,
                            "theta_ratio_published": 1.24,
                            "theta_ratio_median": 1.7,
                            "theta_ratio_low": 1.5,
                            "theta_ratio_high": 2.0,
                            "theta_ratio_reproduced": False,
                            "sigma_best": 0.35,
                            "sigma_low": np.nan,
                            "sigma_high": np.nan,
                            "sigma_best_p": 1e-4,
                        }
                    )
    limits = pd.DataFrame(
        [
            {
                "aggregation": a,
                "methods": "DQ",
                "N": 10,
                "parameter": "x",
                "published": 0.133,
                "limit": 0.158,
                "probability_at_most": 1e-6,
                "probability_holm": 3e-5,
            }
            for a in AGGREGATIONS
        ]
    )
    return pd.DataFrame(rows), pd.DataFrame(columns), limits


def test_the_verdicts_name_the_readings_a_cell_reproduces_under():
    cells, columns, limits = _frames()
    text = "\n".join(readings_report.verdicts(cells, columns, limits, 1e-4))
    assert "DQ N = 10 x = 0.133 is in range under 2 of 120 readings (the stated reading not among them)" in text
    assert "`single_set` `without` (`centroid`); `single_set` `with` (`centroid`); it is not under" in text
    assert "`pooled` (every origin and sampling)" in text
    assert "No reading gives p >= 0.05" in text
    assert "at no sigma is its p at least 0.05" in text
    # Make the stated reading reproduce it, the column fit there and its sigma interval exist: the sentences follow.
    stated = (cells.aggregation == STATED[0]) & (cells.origin == STATED[1]) & (cells.sampling == STATED[2])
    cells.loc[stated, "reproduced"] = True
    at = (columns.aggregation == STATED[0]) & (columns.origin == STATED[1]) & (columns.sampling == STATED[2])
    columns.loc[at, ["column_p", "sigma_low", "sigma_high"]] = [0.4, 0.45, 0.6]
    text = "\n".join(readings_report.verdicts(cells, columns, limits, 1e-4))
    assert "(the stated reading among them)" in text
    assert "most likely under `mean_sd_ddof1` / `corner` / `without`** (whole-column p 0.4" in text
    assert "are 0.45-0.6" in text
    limits["probability_holm"] = 0.5
    assert "Not attainable" not in "\n".join(readings_report.verdicts(cells, columns, limits, 1e-4))


@pytest.mark.parametrize("draws", [3, 20])
def test_the_drawn_scatter_has_the_law_of_the_draws_scatter(draws):
    """Bartlett's Wishart draw (and the direct draw below seven draws) against the scatter of real Gaussian draws
    of the same covariance: the mean scatter is (draws - 1) x the covariance."""
    rng = np.random.default_rng(5)
    sets = np.broadcast_to(VERTICES[:6], (20_000, 6, 3))
    scatter, mean = readings.set_statistics(rng, sets, T_TRUE[:3, :3], SIGMA, draws)
    rotation = readings.rotation_covariance(sets[:1], T_TRUE[:3, :3], SIGMA)[0]
    np.testing.assert_allclose(
        scatter[:, :3, :3].mean(axis=0) / (draws - 1), rotation, rtol=0.05, atol=1e-3 * rotation.max()
    )
    np.testing.assert_allclose(np.cov(mean[:, :3].T) * draws, rotation, rtol=0.05, atol=1e-3 * rotation.max())
    # The variance of one diagonal entry of a Wishart(d, S) scatter is 2 d S_ii^2.
    np.testing.assert_allclose(
        scatter[:, 3, 3].var() / (2 * (draws - 1) * (scatter[:, 3, 3].mean() / (draws - 1)) ** 2), 1, rtol=0.05
    )
