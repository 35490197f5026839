"""The experiment pipeline end to end on small configs: Table 3, Fig. 4, determinism, diff and the report."""

import json
import re
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from copies import rewrite_table

from rigidbench import estimators
from rigidbench.estimators.registry import builtin_names, bundled_names
from rigidbench.experiments import diff, runner
from rigidbench.experiments.cli import main
from rigidbench.experiments.config import CONFIG_DIR, Experiment, Output, all_configs, load

# Every shipped config but the ICP ones, shrunk through the loader: the committed configs with fewer cells.
SMALL = {
    "table3": {"sizes": [5, 30], "trials": {"point_sets": 10, "noise_draws": 4}},  # 10 sets: intervals
    "table3_geometry": {
        "sizes": [10, 30],
        "trials": {"point_sets": 3, "noise_draws": 4},
        "sensitivity": {"random_shapes": 1, "surface_shapes": 1, "replications": 100},
    },
    "table3_readings": {
        "sizes": [10, 30],
        "trials": {"point_sets": 3, "noise_draws": 4},
        "readings": {"replications": 1000, "exact_replications": 20},
    },
    "table3_svd_variants": {"sizes": [5, 30], "trials": {"point_sets": 3, "noise_draws": 4}},
    "fig4": {"sizes": [3, 6, 30, 2000], "timing": {"blocks": 6, "calls": 2}},
    "noise": {"sizes": [4, 100], "noise_study": {"levels": [0.0, 1e-6, 1e-2], "trials": 20}},
    "degenerate": {"degenerate_study": {"closeness": [1e-2, 1e-8], "trials": 5}},
    "mixed": {
        "sizes": [5],
        "mixed_study": {"direction_counts": [6], "direction_weights": [1.0, 10000.0], "trials": 60},
    },
}


def small(name: str, **more) -> Experiment:
    return load(CONFIG_DIR / f"{name}.toml", overrides={**SMALL[name], **more})


@pytest.fixture(scope="module")
def small_experiments() -> list[Experiment]:
    return [small(name) for name in SMALL]


@pytest.fixture(scope="module")
def reproduced(small_experiments, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("results")
    runner.reproduce(out, out / "paper", experiments=small_experiments)
    return out


def test_table3_has_a_row_per_estimator_and_size(reproduced):
    table = pd.read_csv(reproduced / "table3.csv")
    assert list(table.columns[:6]) == ["estimator", "n_points", "sd_x", "sd_y", "sd_z", "sd_theta_deg"]
    assert {"pooled_sd_x", "pooled_sd_theta_deg"} <= set(table.columns)
    assert set(zip(table.estimator, table.n_points, strict=True)) == {(e, n) for e in bundled_names() for n in (5, 30)}
    assert (table.filter(like="sd_") > 0).all().all()


def test_table3_statistics_are_the_documented_aggregation():
    # Recompute sd_x for one estimator from the same draws by hand.
    from rigidbench.experiments import scenes

    experiment = small("table3")
    sets = experiment.settings.trials.point_sets
    rng = scenes.rng_for(experiment, 5)
    model_points = scenes.vertex_sets(rng, scenes.model_of(experiment.settings.scene), 5, sets)
    measured = scenes.measure_points(rng, scenes.true_motion(experiment.settings.motion), model_points, 0.5, 4)
    x = np.array(
        [[estimators.get("dq").estimate(model_points[i], measured[i, j])[0, 3] for j in range(4)] for i in range(sets)]
    )
    row = runner.tables(experiment, ["dq"])["sd"].iloc[0]
    assert row.sd_x == pytest.approx(x.std(axis=1, ddof=1).mean(), rel=1e-12)
    assert row.pooled_sd_x == pytest.approx(x.std(ddof=1), rel=1e-12)


def test_points_are_distinct_vertices():
    from rigidbench.experiments import scenes

    experiment = small("table3")
    sets = scenes.vertex_sets(scenes.rng_for(experiment, 30), scenes.model_of(experiment.settings.scene), 30, 25)
    assert all(len(np.unique(s, axis=0)) == 30 for s in sets)


def test_estimators_agree_on_the_paper_protocol(reproduced):
    agreement = pd.read_csv(reproduced / "table3_agreement.csv")
    assert (agreement.max_translation_difference < 1e-8).all()
    assert (agreement.max_rotation_difference_deg < 1e-8).all()


def test_accuracy_results_are_bit_for_bit_reproducible(reproduced, tmp_path):
    runner.run(small("table3"), tmp_path)
    for name in ("table3.csv", "table3_agreement.csv"):
        assert (tmp_path / name).read_bytes() == (reproduced / name).read_bytes()


def test_fig4_rows_split_samples_as_the_paper(reproduced):
    table = pd.read_csv(reproduced / "fig4.csv")
    from rigidbench.experiments.kinds.timing import KIND

    assert tuple(table.columns) == KIND.tables["timing"]
    blocks = pd.read_csv(reproduced / "fig4_blocks.csv")
    assert (blocks.groupby(["estimator", "n_samples"]).size() == 6).all()  # the test config's blocks
    assert (table.low_s <= table.median_s).all() and (table.median_s <= table.high_s).all()
    assert (table.ratio_low <= table.ratio).all() and (table.ratio <= table.ratio_high).all()
    three = table[table.n_samples == 3]
    assert (three.n_points == 3).all() and (three.n_directions == 0).all()
    thirty = table[table.n_samples == 30].set_index("estimator")
    for name, row in thirty.iterrows():
        expected = (15, 15) if estimators.get(name).supports_directions else (30, 0)  # points-only: all points
        assert (row.n_points, row.n_directions) == expected, name
    assert (table.median_s > 0).all() and (table.clock == "thread CPU").all()
    # A batch holds what single calls solve in batch_seconds: none for a slow peer at a large size, always for the
    # built-ins here (they reach max_batch or batch_elements first).
    assert ((table.per_problem_batched_s > 0) == (table.batch_size > 0)).all()
    assert (table[table.estimator.isin(builtin_names())].batch_size > 0).all()
    conditions = pd.read_csv(reproduced / "fig4_conditions.csv")
    assert list(conditions.condition) == ["fig4", "points", "points, all threads", "points alone"]
    assert (conditions.estimator == "dq").all() and (conditions.n_samples == 2000).all()
    assert list(conditions.n_directions) == [1000, 0, 0, 0] and (conditions.median_s > 0).all()
    svg = (reproduced / "paper" / "fig4.svg").read_text()
    assert svg.startswith("<?xml") and "1.0 ms per sample" in svg


def _preempted(blocks: pd.DataFrame, table: pd.DataFrame, rng: np.random.Generator, whole_block: bool) -> tuple:
    """The timing tables of a run beside a busy process: a few blocks of every size (fewer than a quarter) slowed
    1.5-3x, or one whole block (every size, every column) slowed 3x; summaries recomputed from the blocks."""
    from rigidbench.experiments.kinds.timing.run import intervals

    factor = np.ones(len(blocks))
    if whole_block:
        factor[(blocks.block == rng.integers(blocks.block.max() + 1)).to_numpy()] = 3.0
    else:
        for _, rows in blocks.groupby(["estimator", "n_samples"]):
            hit = rng.choice(rows.index.to_numpy(), size=rng.integers((len(rows) - 1) // 4 + 1), replace=False)
            factor[blocks.index.get_indexer(hit)] = rng.uniform(1.5, 3.0, len(hit))
    moved = blocks.assign(**{c: blocks[c] * factor for c in ("single_s", "reference_s", "per_problem_batched_s")})
    summary = table.set_index(["estimator", "n_samples"])
    rows = [
        {**summary.loc[key].to_dict(), "estimator": key[0], "n_samples": key[1], **intervals(group)}
        for key, group in moved.groupby(["estimator", "n_samples"])
    ]
    return moved, pd.DataFrame(rows)[table.columns]


class _Tables:
    """A report context over in-memory tables."""

    def __init__(self, tables: dict[str, pd.DataFrame]):
        self.tables = tables

    def csv(self, name: str) -> pd.DataFrame:
        return self.tables[name]

    def link(self, name: str) -> str:
        return name


def _without_numbers(text: str) -> list[str]:
    bullets = [line for line in text.splitlines() if line.startswith("- ")]
    return [re.sub(r"-?[\d,]*\.?\d+%?(?:-[\d.]+%)?", "#", line) for line in bullets]


def _committed_fig4() -> tuple[Experiment, dict[str, pd.DataFrame]]:
    """The shipped fig4 config and its committed tables (the conditions table empty where a set predates it)."""
    from rigidbench.experiments.kinds.timing import KIND
    from rigidbench.experiments.paths import RESULTS_DIR

    experiment = next(e for e in all_configs(CONFIG_DIR) if e.name == "fig4")
    files = {}
    for role, output in experiment.outputs.items():
        path = RESULTS_DIR / output.file
        files[output.file] = pd.read_csv(path) if path.is_file() else pd.DataFrame(columns=KIND.tables[role])
    return experiment, files


@pytest.mark.parametrize("whole_block", [False, True])
def test_fig4_verdicts_hold_under_preemption(whole_block):
    """The guarantee (docs/design.md, Sec. 13): a busy neighbour that slows a few blocks, or one whole block, moves
    no verdict and no sentence of the section, numbers aside."""
    from rigidbench.experiments.kinds.timing import report as timing_report

    experiment, files = _committed_fig4()
    table, blocks = files["fig4.csv"], files["fig4_blocks.csv"]
    sizes = sorted(table.n_samples.unique())
    judged = timing_report.verdicts(table, blocks, sizes, experiment.seed)
    sentences = _without_numbers(timing_report.section(_Tables(files), experiment))
    assert judged["dq_slope"] == "linear" and "the paper's claim for DQ: reproduces" in sentences[0]
    assert set(judged["paper_range"].values()) == {"flat"}
    rng = np.random.default_rng(23)
    for _ in range(5):
        moved_blocks, moved_table = _preempted(blocks, table, rng, whole_block)
        assert timing_report.verdicts(moved_table, moved_blocks, sizes, experiment.seed) == judged
        moved = {**files, "fig4.csv": moved_table, "fig4_blocks.csv": moved_blocks}
        assert _without_numbers(timing_report.section(_Tables(moved), experiment)) == sentences


def _law_blocks(name: str, seconds: np.ndarray, sizes: list[int], spread: float) -> pd.DataFrame:
    """9 blocks per size, slowed by 0 to `spread` in equal steps (interference only adds time)."""
    return pd.DataFrame(
        [
            {
                "estimator": name,
                "n_samples": n,
                "block": b,
                "single_s": t * (1 + spread * b / 8),
                "reference_s": 1e-6,
                "per_problem_batched_s": t / 10,
            }
            for n, t in zip(sizes, seconds, strict=True)
            for b in range(9)
        ]
    )


def _law_table(blocks: pd.DataFrame) -> pd.DataFrame:
    from rigidbench.experiments.kinds.timing.run import intervals

    return pd.DataFrame(
        [
            {"estimator": name, "n_samples": n, **intervals(group)}
            for (name, n), group in blocks.groupby(["estimator", "n_samples"])
        ]
    )


FIG4_SIZES = [3, 10, 30, 1000, 10_000, 100_000, 1_000_000]


@pytest.mark.parametrize(
    ("law", "spread", "slope", "paper_range"),
    [
        (lambda n: 6e-6 + 25e-9 * n, 0.01, "linear", "flat"),  # a fixed cost and a linear per-sample cost
        (lambda n: 6e-6 + 2.5e-9 * n * np.log(n), 0.01, "superlinear", "flat"),  # n log n, 1.09 over 1e4-1e6
        (lambda n: 6e-6 + 80e-9 * n**0.9, 0.01, "sublinear", "flat"),
        (lambda n: 6e-6 + 25e-9 * n * np.where(n == 1e6, 1.26, 1.0), 0.4, "not decided", "flat"),  # bent, spread
        (lambda n: 1e-7 * n, 0.01, "linear", "grows"),  # no fixed cost: t(30) / t(3) = 10
        (lambda n: 3e-6 + 1e-7 * n, 0.4, "linear", "not decided"),  # t(30) / t(3) = 1.82, the threshold, spread
    ],
)
def test_fig4_verdicts_flip_with_the_data(law, spread, slope, paper_range):
    """Each verdict follows data that really differ: the slope's band tells n from n log n, n^0.9 and a bent or
    noisy line; the paper's range tells a fixed cost from a per-sample one."""
    from rigidbench.experiments.kinds.timing import report as timing_report

    samples = np.array(FIG4_SIZES, float)
    blocks = _law_blocks("dq", law(samples), FIG4_SIZES, spread)
    if spread > 0.1:  # a large spread only at the sizes the verdict under test reads
        quiet = _law_blocks("dq", law(samples), FIG4_SIZES, 0.01)
        at = blocks.n_samples >= 1000 if slope == "not decided" else blocks.n_samples <= 30
        blocks = pd.concat([blocks[at], quiet[~at]])
    judged = timing_report.verdicts(_law_table(blocks), blocks, FIG4_SIZES, seed=0)
    assert judged["dq_slope"] == slope
    assert judged["paper_range"] == {"dq": paper_range}


def test_fig4_band_and_orderings_follow_their_inputs():
    from rigidbench.experiments.kinds.timing import report as timing_report

    # n log n's slope over 1e4-1e6 is 1.088, beyond the band; over 1e9-1e10 it is 1.044, inside: not told apart.
    assert timing_report.tells_n_from_n_log_n([10_000, 100_000, 1_000_000])
    assert not timing_report.tells_n_from_n_log_n([10**9, 10**10])
    assert timing_report.model_slope([10_000, 1_000_000], lambda n: n * np.log(n)) == pytest.approx(1.088, abs=1e-3)
    # The slope's sizes: where the fitted per-sample part is at least 90% of the call.
    assert timing_report.per_sample_sizes(FIG4_SIZES, 6e-6, 25e-9) == [10_000, 100_000, 1_000_000]
    assert timing_report.per_sample_sizes(FIG4_SIZES, 6e-6, -1e-9) == []
    rows = pd.DataFrame(
        {"ratio": [5.0, 5.5, 20.0], "ratio_low": [4.5, 5.0, 18], "ratio_high": [5.5, 6.0, 22]}, index=["a", "b", "c"]
    )
    assert timing_report.indistinguishable_from_fastest(rows, "ratio", "ratio_low", "ratio_high") == ["a", "b"]
    rows.loc["b", "ratio_low"] = 9.0
    assert timing_report.indistinguishable_from_fastest(rows, "ratio", "ratio_low", "ratio_high") == ["a"]


def test_fig4_conditions_sentence_reads_the_conditions_table():
    from rigidbench.experiments.kinds.timing import report as timing_report

    rows = [
        ("fig4", 500_000, 500_000, 1, 0.025),
        ("points", 1_000_000, 0, 1, 0.007),
        ("points, all threads", 1_000_000, 0, 2, 0.0035),
        ("points alone", 500_000, 0, 1, 0.0035),
    ]
    conditions = pd.DataFrame(
        [
            {
                "estimator": "dq",
                "n_samples": 1_000_000,
                "condition": c,
                "n_points": p,
                "n_directions": d,
                "threads": t,
                "median_s": s,
            }
            for c, p, d, t, s in rows
        ]
    )
    sentence = timing_report.conditions_sentence(conditions)
    assert "25.0 ms here" in sentence and "7.0 ms on one" in sentence and "a factor 3.6 less" in sentence
    assert (
        "7.0 ns each), its unit directions 43.0 ns each" in sentence
        and "on 2 threads the points took 3.5 ms" in sentence
    )
    assert "not explained" in timing_report.conditions_sentence(None)


def test_points_only_estimators_get_points_only():
    from rigidbench.experiments.kinds.timing.run import split_samples

    assert split_samples(30, supports_directions=False) == (30, 0)
    assert split_samples(30, supports_directions=True) == (15, 15)
    assert split_samples(7, supports_directions=True) == (4, 3)


def test_provenance_records_config_code_and_machine(reproduced):
    import json

    record = json.loads((reproduced / "table3.provenance.json").read_text())
    assert len(record["config_sha256"]) == 64 and record["config"]["name"] == "table3"
    assert record["packages"]["numpy"] == np.__version__
    assert record["backend"] == "compiled" and record["packages"]["numba"] != "not installed"
    assert {"python", "platform", "cpu_count"} <= set(record["machine"])


def test_report_shows_published_and_regenerated_values(reproduced):
    report = (reproduced / "paper" / "report.md").read_text()
    # N, parameter, regenerated, expected (interval), first order (range), p, protocol range, limit, published DQ
    interval = r"[0-9.]+ \([0-9.]+-[0-9.]+\)"
    cells = (
        rf"\| 5 \| x \| [0-9.]+ \| {interval} \| {interval}, p = [0-9.e-]+ \| [0-9.]+-[0-9.]+ \| 0\.224 "
        r"\| 0\.461 \| "
    )  # regenerated, expected (95%), first order (95%), p, protocol range, limit, DQ
    assert re.search(cells, report)
    assert "| 1.434 |" in report and "| 3.013 |" in report
    assert "does not reproduce" in report and "reconstruction" in report
    assert "![Table 3 regenerated](table3.svg)" in report
    assert "![Fig. 4 regenerated](fig4.svg)" in report
    assert "mean of" not in report.lower() or "averaged over" in report


def test_report_says_in_one_line_which_results_are_missing(tmp_path):
    from rigidbench.experiments.report import write_report

    write_report(tmp_path, tmp_path / "paper")
    text = (tmp_path / "paper" / "report.md").read_text()
    (line,) = [line for line in text.splitlines() if "Left out" in line]
    for name in ("table3", "fig4", "noise", "degenerate", "mixed", "icp_bunny"):
        assert f"`{name}`" in line
    assert "speed benchmarks" in line and "## Speed against peers" not in text


def test_the_report_is_rebuilt_from_the_result_files_alone(reproduced, tmp_path):
    from rigidbench.experiments.report import write_report

    paper = reproduced / "paper"
    write_report(reproduced, tmp_path)
    for name in ("report.md", "fig4.svg", "noise.svg", "degenerate.svg", "mixed.svg"):
        assert (tmp_path / name).read_bytes() == (paper / name).read_bytes(), name


def test_a_new_config_of_an_existing_kind_needs_no_code(tmp_path):
    # A copy of table3.toml under another name, with fewer sizes: reproduce runs it, the report shows it, diff
    # compares it, with nothing registered anywhere.
    configs = tmp_path / "configs"
    configs.mkdir()
    text = (CONFIG_DIR / "table3.toml").read_text().replace('name = "table3"', 'name = "table3_small"')
    text = text.replace('file = "table3.csv"', 'file = "small.csv"').replace('"table3_agreement.csv"', '"small_a.csv"')
    text = text.replace('"table3_limits.csv"', '"small_l.csv"').replace('"table3.svg"', '"small.svg"')
    (configs / "table3_small.toml").write_text(text)
    out = tmp_path / "results"
    overrides = {"sizes": [5], "trials": {"point_sets": 2, "noise_draws": 3}, "estimators": ["dq", "arun-svd"]}
    experiment = load(configs / "table3_small.toml", overrides=overrides)
    runner.reproduce(out, out / "paper", config_dir=configs, experiments=[experiment])
    report = (out / "paper" / "report.md").read_text()
    assert "(`table3_small`)" in report and "| 5 | theta (deg) |" in report
    copy = tmp_path / "copy"
    shutil.copytree(out, copy)
    assert diff.diff_results(out, copy, [experiment]) == []
    table = pd.read_csv(copy / "small.csv")
    table.loc[0, "sd_x"] *= 2
    rewrite_table(copy, "small.csv", table)
    assert [d.column for d in diff.diff_results(out, copy, [experiment])] == ["sd_x"]


# --- diff -------------------------------------------------------------------------------------------------


def _copy(reproduced: Path, tmp_path: Path) -> Path:
    copy = tmp_path / "copy"
    shutil.copytree(reproduced, copy)
    return copy


def _diff(expected: Path, actual: Path, capsys, configs: Path | None = None, *more: str) -> tuple[int, str]:
    where = ["--configs", str(configs)] if configs else ["--configs-from-results"]
    code = main(["diff", str(expected), str(actual), *where, *more])
    captured = capsys.readouterr()
    return code, captured.out + captured.err


def test_diff_identical_results_exit_0(reproduced, tmp_path, capsys):
    code, out = _diff(reproduced, _copy(reproduced, tmp_path), capsys)
    assert code == 0 and "results agree" in out


def test_diff_names_the_drifting_cell(reproduced, tmp_path, capsys):
    copy = _copy(reproduced, tmp_path)
    table = pd.read_csv(copy / "table3.csv")
    row = table.index[(table.estimator == "dq") & (table.n_points == 30)][0]
    table.loc[row, "sd_y"] *= 1 + 1e-6
    rewrite_table(copy, "table3.csv", table)
    code, out = _diff(reproduced, copy, capsys)
    assert code == 1
    assert f"DRIFT table3.csv row (estimator=dq, n_points=30) (line {row + 2}) column sd_y" in out
    assert out.count("DRIFT") == 1 and "1 cell(s) drifted" in out


def test_diff_within_tolerance_passes(reproduced, tmp_path, capsys):
    copy = _copy(reproduced, tmp_path)
    table = pd.read_csv(copy / "table3.csv")
    table["sd_x"] *= 1 + 1e-12
    rewrite_table(copy, "table3.csv", table)
    assert _diff(reproduced, copy, capsys)[0] == 0


def test_diff_timing_drift_is_loose(reproduced, tmp_path, capsys):
    copy = _copy(reproduced, tmp_path)
    table = pd.read_csv(copy / "fig4.csv")
    table["median_s"] *= 5
    rewrite_table(copy, "fig4.csv", table)
    code, out = _diff(reproduced, copy, capsys)
    loose = len(table)  # every row's median_s moved 5x, beyond its relative 1.0
    assert code == 0 and f"{loose} loose (timing) difference(s)" in out and "loose (not a failure)" not in out
    code, out = _diff(reproduced, copy, capsys, None, "--details")
    assert code == 0 and out.count("loose (not a failure) fig4.csv") == loose


def test_diff_missing_rows_and_files(reproduced, tmp_path, capsys):
    copy = _copy(reproduced, tmp_path)
    table = pd.read_csv(copy / "table3.csv")
    rewrite_table(copy, "table3.csv", table[table.estimator != "dq"])
    code, out = _diff(reproduced, copy, capsys)
    assert code == 1 and "row (estimator=dq, n_points=5)" in out and "expected present, actual absent" in out
    (copy / "fig4.csv").unlink()
    code, out = _diff(reproduced, copy, capsys)
    assert code == 2 and "fig4.csv is missing" in out
    code, out = _diff(copy, reproduced, capsys)
    assert code == 2 and "fig4.csv is missing" in out


def test_diff_refuses_a_table_edited_after_it_was_written(reproduced, tmp_path, capsys):
    copy = _copy(reproduced, tmp_path)
    table = pd.read_csv(copy / "table3.csv")
    table.to_csv(copy / "table3.csv", index=False, float_format="%.6g")
    code, out = _diff(reproduced, copy, capsys)
    assert code == 2 and "table3.csv is not the file its provenance table3.provenance.json records" in out


def test_diff_refuses_a_set_mixed_from_two_runs(reproduced, tmp_path, capsys):
    other = tmp_path / "other"
    runner.run(small("table3", seed=7), other)
    copy = _copy(reproduced, tmp_path)
    shutil.copy(other / "table3_agreement.csv", copy / "table3_agreement.csv")
    code, out = _diff(reproduced, copy, capsys)
    assert code == 2 and "table3_agreement.csv is not the file its provenance" in out


def test_diff_refuses_results_of_another_config(reproduced, tmp_path, capsys):
    other = tmp_path / "other"
    runner.run(small("table3", seed=1992), other)
    copy = _copy(reproduced, tmp_path)
    for name in ("table3.csv", "table3_agreement.csv", "table3.provenance.json"):
        shutil.copy(other / name, copy / name)
    code, out = _diff(reproduced, copy, capsys)
    assert code == 2 and "were made from another table3 config" in out
    code, out = _diff(reproduced, reproduced, capsys, configs=CONFIG_DIR)  # the shipped, full-size configs
    assert code == 2 and "were made from another" in out


@pytest.mark.parametrize("side", ["expected", "actual"])
def test_diff_of_a_missing_folder_is_an_error(reproduced, tmp_path, capsys, side):
    missing = tmp_path / "no-such-folder"
    folders = (missing, reproduced) if side == "expected" else (reproduced, missing)
    code, out = _diff(*folders, capsys)
    assert code == 2 and f"{missing} is not a results folder" in out and "agree" not in out


def test_diff_without_configs_is_an_error(reproduced, tmp_path, capsys):
    code, out = _diff(reproduced, reproduced, capsys, configs=tmp_path / "typo")
    assert code == 2 and "typo" in out and "a folder holding experiment configs" in out
    (tmp_path / "empty").mkdir()
    code, out = _diff(reproduced, reproduced, capsys, configs=tmp_path / "empty")
    assert code == 2 and "agree" not in out


@pytest.mark.parametrize("damage", ["binary", "empty", "folder"])
def test_diff_of_an_unreadable_table_names_it(reproduced, tmp_path, capsys, damage):
    copy = _copy(reproduced, tmp_path)
    path = copy / "table3.csv"
    path.unlink()
    if damage == "binary":
        path.write_bytes(b"\xff\xfe\x00garbage")
    elif damage == "empty":
        path.write_text("")
    else:
        path.mkdir()
    code, out = _diff(reproduced, copy, capsys)
    assert code == 2 and str(path) in out


PROVENANCE_DAMAGE = {
    "not JSON": lambda record: "{not json",
    "a JSON list": lambda record: [],
    "files a list": lambda record: {**record, "files": []},
    "no files": lambda record: {k: v for k, v in record.items() if k != "files"},
    "a file hash that is a number": lambda record: {**record, "files": {**record["files"], "table3.csv": 5}},
    "no config hash": lambda record: {k: v for k, v in record.items() if k != "config_sha256"},
    "a config hash that is a number": lambda record: {**record, "config_sha256": 5},
    "no config": lambda record: {k: v for k, v in record.items() if k != "config"},
    "a config that is a list": lambda record: {**record, "config": []},
}
# Only the expected side's recorded config is read (it says what to compare); the actual side is checked against it.
READ_ON_BOTH_SIDES = [damage for damage in PROVENANCE_DAMAGE if damage not in ("no config", "a config that is a list")]


@pytest.mark.parametrize(
    ("damage", "side"),
    [(damage, "expected") for damage in PROVENANCE_DAMAGE] + [(damage, "actual") for damage in READ_ON_BOTH_SIDES],
)
def test_diff_of_a_malformed_provenance_names_it(damage, side, reproduced, tmp_path, capsys):
    copy = _copy(reproduced, tmp_path)
    path = copy / "table3.provenance.json"
    damaged = PROVENANCE_DAMAGE[damage](json.loads(path.read_text()))
    path.write_text(damaged if isinstance(damaged, str) else json.dumps(damaged))
    code, out = _diff(*((copy, reproduced) if side == "expected" else (reproduced, copy)), capsys)
    assert code == 2 and f"{path} is not a readable provenance record" in out and "Traceback" not in out


def test_diff_matches_nan_identifiers(tmp_path):
    # NaN != NaN, so rows keyed by a NaN never matched: byte-identical sets drifted.
    text = "case,level,value\nplanar,,1.5\nplanar,0.001,2.0\n"
    (tmp_path / "a.csv").write_text(text)
    (tmp_path / "b.csv").write_text(text)
    output = Output("t.csv", ["case", "level"])
    assert diff.diff_table(tmp_path / "a.csv", tmp_path / "b.csv", output) == []
    (tmp_path / "b.csv").write_text(text.replace("1.5", "1.6"))
    drifts = diff.diff_table(tmp_path / "a.csv", tmp_path / "b.csv", output)
    assert [(d.row, d.column) for d in drifts] == [("row (case=planar, level=nan) (line 2)", "value")]


def test_committed_results_cover_every_config():
    root = Path(__file__).resolve().parents[1] / "results"
    for experiment in all_configs():
        for output in experiment.outputs.values():
            assert (root / output.file).is_file(), f"results/{output.file} is not committed; run make reproduce"


# --- the comparative study ----------------------------------------------------------------------------------


def test_noise_sweep_covers_every_estimator_and_cell(reproduced):
    errors = pd.read_csv(reproduced / "noise.csv")
    cells = errors.groupby(["scene", "noise_kind", "n_points", "noise"]).estimator.apply(set)
    assert len(cells) == 2 * 2 * 2 * 3 and all(names == set(bundled_names()) for names in cells)
    assert (errors[errors.noise == 0].median_rotation_deg < 1e-11).all()
    noisy = errors[errors.noise == 1e-2].groupby(["scene", "noise_kind", "n_points"]).median_rotation_deg
    assert (noisy.agg(lambda v: v.max() / v.min() - 1) < 1e-6).all()  # same answers on the same draws


def test_noise_paired_comparisons(reproduced):
    paired = pd.read_csv(reproduced / "noise_paired.csv")
    assert set(paired.estimator) == set(bundled_names()) - {"arun-svd"} and (paired.reference == "arun-svd").all()
    assert (paired.ci_low_deg <= paired.median_rotation_difference_deg).all()
    assert (paired.median_rotation_difference_deg <= paired.ci_high_deg).all()
    assert paired[paired.noise == 1e-2].equivalent.all()
    # Exact solvers of one problem agree to rounding, so no comparison differs and none is a coin toss.
    assert (paired.same_to_rounding == paired.trials).all() and not paired.differs.any()


def test_degenerate_guarded_never_returns_a_wrong_answer(reproduced):
    outcomes = pd.read_csv(reproduced / "degenerate.csv")
    guarded = outcomes[outcomes["mode"] == "guarded"]
    assert (guarded.wrong == 0).all() and (guarded.reflection == 0).all()
    collinear = guarded[guarded.case == "collinear"]
    assert (collinear.DegenerateInputError == collinear.trials).all()
    near = guarded[(guarded.case == "nearly-collinear") & (guarded.closeness == 1e-8)]
    assert (near.DegenerateInputError == near.trials).all()
    columns = ["correct", "optimal", "reflection", "wrong", "DegenerateInputError", "other error"]
    assert (outcomes[columns].sum(axis=1) == outcomes.trials).all()


def test_degenerate_raw_solvers_show_the_limit(reproduced):
    outcomes = pd.read_csv(reproduced / "degenerate.csv")
    raw = outcomes[(outcomes["mode"] == "raw") & (outcomes.case == "collinear") & (outcomes.noise == 0)]
    assert raw[raw.estimator == "dq"].DegenerateInputError.iloc[0] == 0  # the solver itself does not check
    posted = outcomes[outcomes.case.str.endswith("as-posted")]
    assert (posted.correct == 1).all()


def test_classification_of_outcomes():
    from types import SimpleNamespace

    from rigidbench.experiments.kinds.degenerate.run import classify

    study = SimpleNamespace(correct_rotation_deg=1e-4, optimal_cost_rtol=1e-6)
    eye = np.eye(4)
    flipped = np.diag([1.0, 1, -1, 1])
    off = eye.copy()
    off[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    T = np.stack([eye, flipped, off, off, np.full((4, 4), np.nan)])
    truth = np.stack([eye] * 5)
    errors = ["", "", "", "", "DegenerateInputError"]
    costs, best = np.array([1.0, 1.0, 1.0, 5.0, np.nan]), np.full(5, 1.0)
    assert classify(T, truth, errors, costs, best, 0.0, study) == [
        "correct",
        "reflection",
        "optimal",
        "wrong",
        "DegenerateInputError",
    ]


def test_mixed_features_rows_and_comparisons(reproduced):
    errors = pd.read_csv(reproduced / "mixed.csv")
    with_directions = {n for n in bundled_names() if estimators.get(n).supports_directions}
    both = errors[errors.features == "both"]
    assert set(both.estimator) == with_directions and set(both.direction_weight) == {1.0, 10000.0}
    assert set(errors[errors.features == "points"].estimator) == set(bundled_names())
    paired = pd.read_csv(reproduced / "mixed_paired.csv")
    assert set(paired.comparison) == {
        "directions against points only",
        "joint against separate",
        "same cost, another solver",
    }
    at_likelihood = paired[(paired.direction_weight == 10000.0) & (paired.metric == "rotation_deg")]
    gain = at_likelihood[at_likelihood.comparison == "directions against points only"].iloc[0]
    assert gain.ci_high < 0  # directions help at the likelihood weight on these draws


def test_report_has_the_study_sections(reproduced):
    report = (reproduced / "paper" / "report.md").read_text()
    for heading in (
        "## Noise sweep",
        "## Degenerate and near-degenerate data",
        "## Points and directions",
        "## Which estimator when",
    ):
        assert heading in report
    assert "CloudCompare" in report and "likelihood" in report
