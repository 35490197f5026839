"""The noise sweep and the mixed study: the first-order prediction, the paired tests and refusals, and verdicts
computed from the data (each flipped in a copy of the result tables, to see its sentence change)."""

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from rigidbench import estimators
from rigidbench.experiments import runner
from rigidbench.experiments.config import CONFIG_DIR, Experiment, load
from rigidbench.experiments.figures import svg_text
from rigidbench.experiments.first_order import PREDICTED_STATISTICS, prediction
from rigidbench.experiments.kinds import KINDS
from rigidbench.experiments.kinds.mixed import report as mixed_report
from rigidbench.experiments.kinds.mixed.run import _paired_row, wilcoxon_p
from rigidbench.experiments.kinds.noise.run import run_cell
from rigidbench.experiments.report_context import ReportContext

SMALL = {
    "noise": {"sizes": [4, 100], "noise_study": {"levels": [0.0, 1e-6, 1e-2], "trials": 20}},
    # Four cells per weight, so that a departure from first order can be told from chance.
    "mixed": {
        "sizes": [3, 10],
        "mixed_study": {"direction_counts": [3, 12], "direction_weights": [0.01, 10000.0], "trials": 40},
    },
}


def small(name: str) -> Experiment:
    return load(CONFIG_DIR / f"{name}.toml", overrides=SMALL[name])


@pytest.fixture(scope="module")
def results(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("results")
    for name in SMALL:
        runner.run(small(name), out)
    return out


def section_of(folder: Path, name: str, edit=None) -> str:
    """The kind's report section from a copy of the result folder, its tables changed by edit(role, frame)."""
    experiment = small(name)
    if edit is not None:
        copy = folder.parent / f"{folder.name}-{name}-edited"
        shutil.rmtree(copy, ignore_errors=True)
        shutil.copytree(folder, copy)
        for role, output in experiment.outputs.items():
            table = pd.read_csv(copy / output.file)
            edit(role, table)
            table.to_csv(copy / output.file, index=False)
        folder = copy
    module = KINDS[experiment.kind].report_module()
    ctx = ReportContext(folder, folder / "paper")
    assert svg_text(module.figure(ctx, experiment)).startswith("<?xml")  # draws from the same tables
    return module.section(ctx, experiment)


# --- the prediction ----------------------------------------------------------------------------------------------


def test_predicted_errors_have_the_covariance_they_are_drawn_from(rng):
    # Radians and units six decades apart, correlated within and across the blocks: the norms' moments are those of
    # N(0, cov). E|x|^2 = tr C and E|x|^4 = (tr C)^2 + 2 tr C^2 for a Gaussian x ~ N(0, C).
    sd = np.array([1e-6, 2e-6, 3e-6, 1.0, 1.0, 1.0])
    correlation = np.eye(6)
    correlation[0, 3] = correlation[3, 0] = 0.3
    correlation[3, 4] = correlation[4, 3] = 0.9
    cov = correlation * np.outer(sd, sd)
    rotation, translation = prediction.predicted_errors(cov[None], prediction.normals(rng, 1, 400_000))
    radians = np.radians(rotation[0])
    assert np.mean(radians**2) == pytest.approx(np.trace(cov[:3, :3]), rel=0.01)
    block = cov[3:, 3:]
    assert np.mean(translation[0] ** 2) == pytest.approx(np.trace(block), rel=0.01)
    assert np.mean(translation[0] ** 4) == pytest.approx(np.trace(block) ** 2 + 2 * np.trace(block @ block), rel=0.02)


def test_isotropic_prediction_is_the_chi_distribution(rng):
    # An isotropic Gaussian rotation vector of sd s per axis: |delta| is s times a chi with three degrees of freedom.
    s = 1e-3
    cov = np.diag([s**2] * 3 + [1.0] * 3)[None].repeat(4, axis=0)
    predicted = prediction.predicted_errors(cov, prediction.normals(rng, 4, 200_000))
    first_order = prediction.prediction_statistics(False, predicted, {"dq": np.zeros(4)})["dq"]
    chi_median = np.degrees(s * np.sqrt(stats.chi2.ppf(0.5, 3)))
    assert first_order["predicted_median_rotation_deg"] == pytest.approx(chi_median, rel=0.01)
    assert first_order["predicted_p95_translation"] == pytest.approx(np.sqrt(stats.chi2.ppf(0.95, 3)), rel=0.01)


def test_no_noise_predicts_zero_and_a_degenerate_trial_nothing(rng):
    zero = prediction.predicted_errors(np.zeros((2, 6, 6)), prediction.normals(rng, 2, 10))
    assert not np.any(zero[0]) and not np.any(zero[1])
    points = rng.uniform(-1, 1, (3, 5, 3))
    points[1] = np.linspace(0, 1, 5)[:, None] * [1.0, 2.0, 3.0]  # collinear: no finite covariance
    covariances = prediction.trial_covariances(points, np.eye(4), point_sigma=0.1)
    assert np.isnan(covariances[1]).all() and np.isfinite(covariances[[0, 2]]).all()
    assert covariances[2] == pytest.approx(estimators.covariance(points[2], np.eye(4), point_sigma=0.1))
    predicted = prediction.predicted_errors(covariances, prediction.normals(rng, 3, 300))
    measured = {"dq": np.array([0.1, 0.2, 0.3]), "arun-svd": np.array([0.1, np.nan, 0.3])}  # arun-svd refused it
    first_order = prediction.prediction_statistics(False, predicted, measured)
    assert first_order["dq"] == prediction.UNPREDICTED
    assert all(np.isfinite(first_order["arun-svd"][c]) for c in PREDICTED_STATISTICS)


def test_the_separate_solve_has_no_joint_prediction():
    assert prediction.predicts("faugeras-hebert", False) and not prediction.predicts("faugeras-hebert", True)
    assert prediction.predicts("dq", True)


def test_noise_prediction_is_zero_without_noise_and_reproducible(results):
    errors = pd.read_csv(results / "noise.csv")
    assert (errors.loc[errors.noise == 0, list(PREDICTED_STATISTICS)] == 0).all(axis=None)
    noisy = errors[errors.noise > 0]
    ratio = noisy.median_rotation_deg / noisy.predicted_median_rotation_deg
    assert ratio.between(0.5, 2).all()  # 20 trials a cell
    experiment = small("noise")
    key = ("feeder", "anisotropic", 4, 1e-2)
    assert run_cell(experiment, ["dq"], key)["errors"] == run_cell(experiment, ["dq"], key)["errors"]


def test_mixed_predicts_every_joint_solve_and_points_alone(results):
    errors = pd.read_csv(results / "mixed.csv")
    unpredicted = errors[errors.predicted_median_rotation_deg.isna()]
    assert set(zip(unpredicted.estimator, unpredicted.features, strict=True)) == {("faugeras-hebert", "both")}
    dq = errors[errors.estimator == "dq"]
    assert (dq.median_rotation_deg / dq.predicted_median_rotation_deg).between(0.7, 1.4).all()


# --- paired tests and refusals -----------------------------------------------------------------------------------


def test_wilcoxon_on_ties_and_on_a_shift(rng):
    assert wilcoxon_p(np.zeros(10)) == 1.0
    assert wilcoxon_p(rng.normal(1.0, 0.1, 50)) < 1e-6


def test_a_refused_draw_is_left_out_of_the_pair_and_counted():
    mine = np.array([1.0, 2.0, np.nan, 4.0, 5.0, 6.0, 7.0])
    theirs = np.array([2.0, np.nan, 3.0, 5.0, 6.0, 7.0, 8.0])
    same = np.zeros(7, dtype=bool)
    row = _paired_row({}, "c", "rotation_deg", "dq", ("dq", "points"), mine, theirs, same, 0.5)
    assert (row["trials"], row["excluded"], row["median_difference"]) == (5, 2, -1.0)


def test_mixed_paired_table_counts_what_it_compares(results):
    paired = pd.read_csv(results / "mixed_paired.csv")
    assert (paired.trials + paired.excluded == 40).all()
    same_cost = paired[paired.comparison == "same cost, another solver"]
    assert (same_cost.same_to_rounding == same_cost.trials).all() and (same_cost.wilcoxon_p == 1).all()


# --- verdicts from the data --------------------------------------------------------------------------------------


def test_noise_verdicts_follow_the_paired_table(results):
    before = section_of(results, "noise")
    assert "**Every estimate is `arun-svd`'s to rounding:**" in before
    assert "0 of 168 comparisons have an interval that excludes zero." in before

    def differs(role, table):
        if role == "paired":
            row = (table.estimator == "dq") & (table.noise == 1e-2)
            table.loc[row, ["same_to_rounding", "differs", "equivalent"]] = [0, True, False]
            table.loc[row, ["ci_low_deg", "median_rotation_difference_deg", "ci_high_deg"]] = [0.01, 0.02, 0.03]

    after = section_of(results, "noise", differs)
    assert "Every estimate is" not in after and "The estimates are `arun-svd`'s to rounding" in after
    assert "8 of 168 comparisons have an interval that excludes zero: `dq` at noise 0.01, N = 100" in after
    assert "No noise level makes every comparison equivalent" in after
    assert "indistinguishable" not in after


def test_noise_verdicts_follow_the_prediction_and_the_rounding(results):
    before = section_of(results, "noise")
    assert "first order holds over the whole sweep" in before
    assert "Noise-free, first order predicts 0 and what is left is each method's rounding" in before

    def far_from_first_order(role, table):
        if role == "errors":
            at = table.noise == 1e-2
            table.loc[at, "predicted_median_rotation_deg"] *= 3
            table.loc[table.noise == 0, "median_rotation_deg"] = 1.0  # no longer rounding
            table.loc[(table.estimator == "dq") & ~at, "predicted_median_translation"] *= 5

    after = section_of(results, "noise", far_from_first_order)
    assert "first order holds over the whole sweep" not in after
    assert "It departs at noise 0.01 (8 of 8 cells outside)" in after
    assert "not below every median at the smallest noise" in after
    assert "Other estimators differ: `dq`" in after


def test_mixed_verdicts_follow_the_comparisons(results):
    gain = "directions against points only"

    def directions_help(role, table):
        if role == "paired":
            table.loc[table.comparison == gain, ["ci_low", "ci_high"]] = [-0.02, -0.01]

    assert "**Directions improve DQ over points alone in every cell** at a = 10000" in section_of(
        results, "mixed", directions_help
    )
    before = section_of(results, "mixed")
    assert "**Every other solver of the joint cost" in before

    def directions_do_not_help(role, table):
        if role == "paired":
            table.loc[table.comparison == gain, ["ci_low", "ci_high"]] = [-0.01, 0.01]
            other = (table.comparison == "same cost, another solver") & (table.estimator == "arun-svd")
            table.loc[other, "same_to_rounding"] = table.loc[other, "trials"] - 1

    after = section_of(results, "mixed", directions_do_not_help)
    assert "Directions improve DQ" not in after
    assert "**Directions against points alone, for DQ** at a = 10000: rotation 0 of 4 cells better" in after
    assert "give `dq`'s estimate to rounding on every draw in 24 of 32 comparisons" in after
    assert "`arun-svd` at N = 3, M = 3, a = 0.01 (1 of" in after


def test_mixed_verdicts_follow_refusals_and_the_prediction(results):
    before = section_of(results, "mixed")
    assert "No weight has more cells outside than chance allows" in before
    assert "No first-order prediction for `faugeras-hebert` with directions" in before

    def refused_and_off(role, table):
        if role == "errors":
            horn = (table.estimator == "horn-orthonormal") & (table.features == "both")
            table.loc[horn, ["failed", "failures"]] = [3, "DegenerateInputError x 3"]
            dq = (table.estimator == "dq") & (table.direction_weight == 1e4)
            table.loc[dq, "predicted_median_rotation_deg"] /= 2
            separate = table.estimator == "faugeras-hebert"
            table.loc[separate, "predicted_median_rotation_deg"] = table.loc[separate, "median_rotation_deg"]
        if role == "paired":
            table.loc[table.estimator == "horn-orthonormal", "excluded"] = 3

    after = section_of(results, "mixed", refused_and_off)
    assert "`horn-orthonormal` 24 of 320 with directions" in after
    assert "No estimator refused a draw" not in after
    assert "It departs at a = 10000 (4 of 4 cells outside)" in after
    assert "No first-order prediction for `faugeras-hebert`" not in after


def test_the_likelihood_weight_is_drawn(results):
    experiment = small("mixed")
    figure = KINDS[experiment.kind].report_module().figure(ReportContext(results, results / "paper"), experiment)
    labels = [text.get_text() for text in figure.axes[0].get_legend().get_texts()]
    svg_text(figure)  # closes it
    assert "likelihood weight 10000" in labels
    assert mixed_report.MixedStudy.likelihood_weight(0.5, 0.005) == pytest.approx(1e4)
