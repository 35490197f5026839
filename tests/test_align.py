"""`rigidbench align`: the bunny against its ground truth, every front-end on a generated pair, and bad input."""

import json
from pathlib import Path

import numpy as np
import pytest

from rigidbench.estimators.geometry import apply, homogeneous, pose_errors, rotation_about
from rigidbench.experiments import cli, datasets, frontends, scenes
from rigidbench.experiments.align import align
from rigidbench.experiments.kinds.registration import VARIANTS

BUNNY_ROTATION_DEG, BUNNY_TRANSLATION = 0.2, 0.001
"""bun.conf's stated accuracy (data README): about 0.1-0.2 degrees and 0.1-0.6 mm."""

EXACT = 1e4 * np.finfo(float).eps
"""Relative error of a pose estimated from pairs that are exact images of each other: each sum over the 3,000 pairs
rounds by at most N eps relative (3,000 eps here)."""


def _bunny_root() -> Path:
    root = datasets.data_dir()
    try:
        datasets.BUNNY.require(root)
    except datasets.MissingDataError as error:
        pytest.skip(str(error))
    return root


def _run(capsys, *argv) -> tuple[int, str, str]:
    status = cli.main(["align", *map(str, argv)])
    out, err = capsys.readouterr()
    return status, out, err


def test_bunny_against_its_truth_in_text_and_json(capsys):
    folder = _bunny_root() / "stanford_bunny"
    scans = (folder / "bun045.ply", folder / "bun000.ply", "--truth", "bunny:bun000:bun045")
    status, text, _ = _run(capsys, *scans)
    assert status == 0
    status, out, _ = _run(capsys, *scans, "--json")
    assert status == 0
    result = json.loads(out)
    assert result["rotation_error_deg"] < BUNNY_ROTATION_DEG and result["translation_error"] < BUNNY_TRANSLATION
    assert (result["estimator"], result["frontend"], result["truth"]) == ("dq", "kdtree", "bunny:bun000:bun045")
    truth = datasets.bunny_pair(folder.parent, "bun000", "bun045").T_target_source
    assert np.allclose(
        pose_errors(np.array(result["transform"]), truth),
        [result["rotation_error_deg"], result["translation_error"]],
        rtol=1e-12,
        atol=0,
    )
    assert 0 < result["fitness"] <= 1 and 0 < result["inlier_rmse"] < result["inlier_distance"]
    # The text shows the same transform (to its 9 decimals) and names every number with its unit.
    rows = np.array([line.split() for line in text.splitlines()[1:5]], float)
    assert np.abs(rows - np.array(result["transform"])).max() <= 5e-10
    for key in ("iterations", "fitness", "inlier_rmse", "rotation_error_deg", "translation_error"):
        assert f"\n{key} " in text
    assert f"{result['rotation_error_deg']:.4g}  angle between the rotation and the truth's, in degrees" in text


@pytest.fixture(scope="module")
def generated(tmp_path_factory) -> tuple[Path, Path, np.ndarray]:
    """A Feeder surface sample as source.npy, and its image under a known motion as a binary PLY: (source, target,
    T_target_source)."""
    folder = tmp_path_factory.mktemp("pair")
    points, _ = scenes.feeder().sample_surface(np.random.default_rng(7), 3000)
    T = homogeneous(rotation_about([1, 2, 3], np.radians(5)), np.array([4.0, -3.0, 2.0]))
    np.save(folder / "source.npy", points)
    _write_ply(folder / "target.ply", apply(T, points))
    return folder / "source.npy", folder / "target.ply", T


def _write_ply(path: Path, points: np.ndarray) -> None:
    header = f"ply\nformat binary_little_endian 1.0\nelement vertex {len(points)}\n"
    header += "".join(f"property double {axis}\n" for axis in "xyz") + "end_header\n"
    path.write_bytes(header.encode() + points.astype("<f8").tobytes())


def _extent(path: Path) -> float:
    return float(np.ptp(np.load(path), axis=0).max())


@pytest.mark.parametrize("frontend", list(VARIANTS))
def test_every_front_end_recovers_a_generated_motion(capsys, generated, tmp_path, frontend):
    source, target, T = generated
    truth = tmp_path / "truth.txt"
    np.savetxt(truth, T)
    status, out, _ = _run(capsys, source, target, "--frontend", frontend, "--truth", truth, "--json")
    assert status == 0
    result = json.loads(out)
    rotation, translation = pose_errors(np.array(result["transform"]), T)
    extent = _extent(source)
    if VARIANTS[frontend].frontend == "kiss-icp":
        # Its pairs are voxel representatives, not images: within a quarter of its default voxel (extent / 100), half
        # the spacing its map keeps points at.
        bound = 0.25 * extent / 100
        assert translation < bound and np.radians(rotation) < bound / (extent / 2), (rotation, translation)
    else:
        assert translation < EXACT * extent and np.radians(rotation) < EXACT, (rotation, translation)
        assert result["fitness"] == 1.0
    own = VARIANTS[frontend].own_registration  # kiss-icp-own reports no iterations, and runs no estimator
    assert result["frontend"] == frontend and result["converged"] is (None if own else True)
    assert result["estimator"] == (own or "dq")
    assert np.isclose(result["rotation_error_deg"], rotation, rtol=1e-9, atol=1e-12)


def test_no_return_markers_are_dropped_and_said(generated, tmp_path):
    source, target, T = generated
    points = np.load(source)
    with_markers = tmp_path / "markers.npy"
    np.save(with_markers, np.vstack([points, np.zeros((40, 3))]))
    result = align(with_markers, target, truth=T)
    assert result.source_points == len(points)
    assert result.notes == ("dropped 40 points at (0, 0, 0) (no-return markers) from SOURCE",)
    assert result.translation_error < EXACT * _extent(source)


def test_a_truth_file_written_with_few_digits_is_projected_onto_a_rotation(generated, tmp_path):
    source, target, T = generated
    truth = tmp_path / "truth.txt"
    np.savetxt(truth, T, fmt="%.6f")  # R^T R is off by 7.5e-9: not rigid to check_pose, fine as written
    result = align(source, target, truth=truth)
    rotation = result.truth[:3, :3]
    # The SVD of the projection and the products U V^T and R^T R each round by a few eps per entry.
    assert np.allclose(rotation.T @ rotation, np.eye(3), rtol=0, atol=100 * np.finfo(float).eps)
    # The estimate is exact; the truth's translation as written is, each of its 3 entries within 5e-7.
    assert result.translation_error < np.sqrt(3) * 5e-7 + EXACT * _extent(source)


def test_scans_other_than_the_truths_are_noted():
    root = datasets.data_dir()
    try:
        folder = datasets.THREEDMATCH.require(root)
    except datasets.MissingDataError as error:
        pytest.skip(str(error))
    # One iteration: the note is about the files, not the fit.
    result = align(folder / "ref.npy", folder / "src.npy", truth="3dmatch:ref:src", max_iterations=1)
    assert result.notes == (
        "SOURCE and TARGET are 3dmatch:ref:src's target and source, swapped: a truth spec is DATASET:TARGET:SOURCE",
    )
    assert align(folder / "src.npy", folder / "ref.npy", truth="3dmatch", max_iterations=1).notes == ()
    other = align(folder / "src.npy", folder / "src.npy", truth="3dmatch", max_iterations=1).notes
    assert other == ("TARGET is not 3dmatch's own: the errors compare with that pair's truth",)


def test_a_result_prints_its_outcome_not_its_history(generated):
    source, _, T = generated
    result = frontends.align(np.load(source), apply(T, np.load(source)))
    last = result.history[-1]
    assert (
        repr(result)
        == str(result)
        == (
            f"AlignResult(iterations={result.iterations}, converged=True, pairs={last.pairs}, "
            f"residual={last.residual:.4g})"
        )
    )
    assert result.iterations > 1 and len(result.history) == result.iterations  # what it stores is unchanged


def _matrix(tmp_path: Path, name: str, text: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _scaled(tmp_path):
    return ("--truth", _matrix(tmp_path, "scaled.txt", "1.01 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n"))


def _reflection(tmp_path):
    return ("--init", _matrix(tmp_path, "mirror.txt", "-1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 0 1\n"))


def _three_by_four(tmp_path):
    return ("--truth", _matrix(tmp_path, "kitti.txt", "1 0 0 0\n0 1 0 0\n0 0 1 0\n"))


def _words(tmp_path):
    return ("--truth", _matrix(tmp_path, "words.txt", "one two three four\n"))


def _bottom_row(tmp_path):
    return ("--init", _matrix(tmp_path, "bottom.txt", "1 0 0 0\n0 1 0 0\n0 0 1 0\n0 0 1 1\n"))


ERRORS = {
    "unknown dataset": (lambda _: ("--truth", "bunnyy:bun000:bun045"), "no dataset 'bunnyy' (did you mean 'bunny'?)"),
    "missing truth file": (lambda p: ("--truth", p / "none.txt"), "truth: no file"),
    "bunny without scans": (lambda _: ("--truth", "bunny"), "bunny:TARGET:SOURCE"),
    "one-pair names": (lambda _: ("--truth", "small_gicp:a:b"), "small_gicp has one pair, small_gicp:target:source"),
    "scaled truth": (_scaled, "is not a rigid transform: R^T R differs from the identity by 0.02"),
    "reflected init": (_reflection, "a reflection, not a rotation"),
    "3x4 truth": (_three_by_four, "must be a 4x4 homogeneous transform; got shape (3, 4)"),
    "words": (_words, "is not a 4x4 matrix of numbers"),
    "bottom row": (_bottom_row, "must have the bottom row (0, 0, 0, 1) exactly"),
    "unknown front-end": (lambda _: ("--frontend", "kdtre"), "no front-end 'kdtre' (did you mean 'kdtree'?)"),
    "unknown estimator": (lambda _: ("--estimator", "dqq"), "did you mean 'dq'?"),
    "inlier distance": (lambda _: ("--inlier-distance", "-1"), "inlier_distance must be a finite number > 0"),
}


@pytest.mark.parametrize("case", ERRORS)
def test_bad_options_exit_2_with_a_message(capsys, generated, tmp_path, case):
    source, target, _ = generated
    options, message = ERRORS[case]
    status, out, err = _run(capsys, source, target, *options(tmp_path))
    assert (status, out) == (2, "") and message in err, err


def test_bad_scan_files_exit_2_naming_the_file(capsys, generated, tmp_path):
    source, target, _ = generated
    status, _, err = _run(capsys, tmp_path / "none.ply", target)
    assert status == 2 and f"SOURCE: no scan at {tmp_path / 'none.ply'}" in err
    garbage = _matrix(tmp_path, "garbage.ply", "not a scan\n")
    status, _, err = _run(capsys, source, garbage)
    assert status == 2 and f"{garbage}: not a PLY file" in err


def test_unknown_bunny_scan_lists_the_scans(capsys, generated):
    _bunny_root()
    source, target, _ = generated
    status, _, err = _run(capsys, source, target, "--truth", "bunny:bun000:bun999")
    assert status == 2 and "no scan 'bun999'" in err and "available: bun000, bun045" in err
