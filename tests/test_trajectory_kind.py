"""The trajectory-alignment experiment on a trimmed config (three pairs, one timed by a KITTI times file; two
estimators): it runs and writes its tables, its APE statistics are evo 1.38.1's, computed here independently, its
report section renders from the written files alone and states the digits of agreement, and missing data skip it."""

import re
import typing

import numpy as np
import pandas as pd
import pytest
from evo.core import metrics, sync
from evo.tools import file_interface

from rigidbench.experiments import config, datasets, runner
from rigidbench.experiments.cli import main
from rigidbench.experiments.datasets import MissingDataError
from rigidbench.experiments.kinds import KINDS
from rigidbench.experiments.kinds.trajectory import NO_FIT, Mode
from rigidbench.experiments.kinds.trajectory import report as trajectory_report
from rigidbench.experiments.report_context import ReportContext
from rigidbench.experiments.trajectories.alignment import MODES

CONFIG = config.CONFIG_DIR / "trajectories.toml"
DATA = datasets.data_dir()
ESTIMATORS = ["dq", "scipy-kabsch"]
PAIRS = [
    {
        "name": "KITTI 00 ORB-SLAM2",
        "reference": "KITTI_00_gt.txt",
        "estimate": "KITTI_00_ORB.txt",
        "format": "kitti",
        "modes": ["none", "se3", "origin"],
    },
    {  # timed by the KITTI times file: associated by time, which pairs these frames one to one
        "name": "KITTI 00 ORB-SLAM2 timed",
        "reference": "KITTI_00_gt.txt",
        "estimate": "KITTI_00_ORB.txt",
        "format": "kitti",
        "times": "KITTI_00_gt_times.txt",
        "modes": ["se3"],
    },
    {
        "name": "fr2/desk ORB-SLAM2 mono",
        "reference": "fr2_desk_groundtruth.txt",
        "estimate": "fr2_desk_ORB_kf_mono.txt",
        "modes": ["sim3", "scale"],
    },
]
TRIMMED = {"estimators": ESTIMATORS, "trajectories": {"pairs": PAIRS, "repeats": 2}}
needs_data = pytest.mark.skipif(
    bool(datasets.absent(["trajectories"], DATA)), reason=f"the trajectories are not in {DATA}"
)


def test_the_kinds_modes_are_the_alignments():
    assert typing.get_args(Mode) == MODES


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("results")
    experiment = config.load(CONFIG, TRIMMED)
    runner.run(experiment, out)
    return experiment, out


def evo_statistics(pair: dict, mode: str) -> dict[str, float]:
    """evo's APE statistics of the translation part, as evo_ape computes them with the mode's options."""
    files = [DATA / "trajectories" / pair[key] for key in ("reference", "estimate")]
    if pair.get("format") == "kitti":
        reference, estimate = (file_interface.read_kitti_poses_file(f) for f in files)
    else:
        reference, estimate = (file_interface.read_tum_trajectory_file(f) for f in files)
        reference, estimate = sync.associate_trajectories(reference, estimate)
    if mode == "origin":
        estimate.align_origin(reference)
    elif mode != "none":
        estimate.align(reference, correct_scale=mode == "sim3", correct_only_scale=mode == "scale")
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((reference, estimate))
    return ape.get_all_statistics()


@needs_data
def test_the_trimmed_experiment_writes_a_row_per_pair_mode_and_estimator(written):
    experiment, out = written
    ape = pd.read_csv(out / experiment.outputs["ape"].file)
    assert list(ape.columns) == list(KINDS["trajectory"].tables["ape"])
    fitted = {(p["name"], m) for p in PAIRS for m in p["modes"] if m in ("se3", "sim3", "scale")}
    expected = {(p, m, e) for p, m in fitted for e in ESTIMATORS}
    expected |= {(p["name"], m, NO_FIT) for p in PAIRS for m in p["modes"] if (p["name"], m) not in fitted}
    assert set(zip(ape.pair, ape["mode"], ape.estimator, strict=True)) == expected and len(ape) == len(expected)
    assert (ape[ape.estimator != NO_FIT].align_s > 0).all() and ape[ape.estimator == NO_FIT].align_s.isna().all()
    assert np.allclose(ape[ape["mode"].isin(["sim3", "scale"])].scale, 2.228, atol=1e-3)  # the monocular scale
    paths = pd.read_csv(out / experiment.outputs["paths"].file)
    drawn = set(zip(paths.pair, paths["mode"], paths.estimator, strict=True))
    assert drawn == {(p["name"], next(m for m in p["modes"] if m != "none"), "dq") for p in PAIRS}
    kitti = paths[paths.pair == "KITTI 00 ORB-SLAM2"]
    assert len(kitti) == 2 * len(range(0, 4541, 5))  # every fifth of 4,541 poses, both trajectories


@needs_data
@pytest.mark.parametrize("pair", PAIRS, ids=[p["name"] for p in PAIRS])
def test_every_row_is_evos_ape_to_1e9(written, pair):
    experiment, out = written
    ape = pd.read_csv(out / experiment.outputs["ape"].file)
    for mode in pair["modes"]:
        evo = evo_statistics(pair, mode)
        rows = ape[(ape.pair == pair["name"]) & (ape["mode"] == mode)]
        assert len(rows)
        for _, row in rows.iterrows():
            for statistic in ("rmse", "mean", "median", "std", "max", "sse"):
                assert row[statistic] == pytest.approx(evo[statistic], rel=1e-9), (mode, row.estimator, statistic)
            # The origin mode's first error is rounding (evo's and ours differ there), so min is compared absolutely.
            assert row["min"] == pytest.approx(evo["min"], rel=1e-9, abs=1e-9), (mode, row.estimator)
            assert row.evo_rmse == pytest.approx(evo["rmse"], rel=1e-12)  # the run's own evo call


@needs_data
def test_the_report_renders_from_the_written_files_and_states_the_digits(written, tmp_path):
    experiment, out = written
    ctx = ReportContext(out, tmp_path / "paper")
    text = trajectory_report.section(ctx, experiment)
    assert text.startswith("## Trajectory alignment")
    assert "Every estimator agrees, as the aligner, with evo's rmse to " in text
    fewest = int(text.split("with evo's rmse to ")[1].split()[0])
    assert 12 <= fewest <= trajectory_report.MAX_DIGITS
    assert "| pair | mode | `dq` | `scipy-kabsch` | no fit |" in text
    (row,) = trajectory_report.summary(ctx, experiment)
    assert row[0].startswith("aligning a trajectory") and "digits" in row[2]
    drawn = trajectory_report.figure(ctx, experiment)
    assert len([ax for ax in drawn.axes if ax.get_visible()]) == len(PAIRS)


def test_digits_count_the_shared_digits():
    assert trajectory_report.digits(1.0, 1.0) == trajectory_report.MAX_DIGITS
    assert trajectory_report.digits(1 + 2e-13, 1.0) == 12
    assert trajectory_report.digits(3.0, 2.0) == 0
    assert np.isnan(trajectory_report.digits(1.0, float("nan")))


def test_without_its_data_the_experiment_is_skipped(tmp_path, capsys):
    empty = tmp_path / "data"
    empty.mkdir()
    code = main(["run", str(CONFIG), "--estimators", "dq", "--data-dir", str(empty), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 0, err
    (warning,) = [line for line in err.splitlines() if line.startswith("rigidbench: warning: skipped")]
    assert "trajectories" in warning and str(empty) in warning
    assert not (tmp_path / "out").exists()


@needs_data
def test_a_pair_naming_a_file_the_folder_lacks_is_missing_data(tmp_path):
    pair = PAIRS[-1] | {"estimate": "fr2_desk_ORB_kf_stereo.txt"}
    experiment = config.load(CONFIG, {"estimators": ["dq"], "trajectories": {"pairs": [pair]}})
    with pytest.raises(MissingDataError, match=re.escape("fr2_desk_ORB_kf_stereo.txt")):
        runner.run(experiment, tmp_path / "out")


@pytest.mark.parametrize("name", ["../../etc/passwd", "/etc/passwd", "sub/KITTI_00_gt.txt", ".."])
def test_a_pair_names_a_file_of_the_data_folder_not_a_path(name):
    pairs = [PAIRS[0] | {"reference": name}]
    with pytest.raises(config.ConfigError, match=r"pairs\[0\]\.reference.*plain file names"):
        config.load(CONFIG, overrides={"trajectories": {"pairs": pairs}})
