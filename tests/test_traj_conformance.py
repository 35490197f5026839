"""Trajectory metrics against evo 1.38.1, computed live, and against evo's stored results (docs/design.md, Sec. 19):
on every shared trajectory pair, in every alignment mode, with every joint estimator as the aligner.

evo is the oracle here only: the library re-implements its definitions and never imports it (evo is GPL-3.0)."""

import copy
import functools
import json
import zipfile

import numpy as np
import pytest
from evo.core import geometry, metrics, sync
from evo.core.units import Unit
from evo.tools import file_interface

from rigidbench import estimators
from rigidbench.experiments import datasets
from rigidbench.experiments.cli import main
from rigidbench.experiments.trajectories import alignment, ape_rpe, associate, io
from rigidbench.experiments.trajectories.files import ape_of_files

RELATIVE = 1e-9
"""What the issue asks: every statistic to 1e-9 relative of evo's."""

PAIRS = {
    "kitti-orb": ("KITTI_00_gt.txt", "KITTI_00_ORB.txt", "kitti"),
    "kitti-sptam": ("KITTI_00_gt.txt", "KITTI_00_SPTAM.txt", "kitti"),
    "fr2-orb": ("fr2_desk_groundtruth.txt", "fr2_desk_ORB.txt", "tum"),
    "fr2-mono": ("fr2_desk_groundtruth.txt", "fr2_desk_ORB_kf_mono.txt", "tum"),
    "fr1-rgbdslam": ("freiburg1_xyz-groundtruth.txt", "freiburg1_xyz-rgbdslam.txt", "tum"),
    "fr1-mono": ("freiburg1_xyz-groundtruth.txt", "freiburg1_xyz-ORB_kf_mono.txt", "tum"),
}

JOINT = [name for name in estimators.names() if estimators.get(name).joint_optimum]
"""The estimators that minimise the one cost: Faugeras-Hebert's separate solve is not one (docs/design.md)."""

FITTED = ("se3", "sim3", "scale")
"""The modes an estimator fits; `none` and `origin` fit nothing."""

STORED = {"orb": ("KITTI_00_ORB.txt", 1.3034497145650266), "sptam": ("KITTI_00_SPTAM.txt", 3.738487907582613)}
"""evo's stored APE results (res_files/*_ape.zip, SE(3) Umeyama), with the RMSE the data README states."""

RPE_SETTINGS = {
    "1-frame": (1, "frames", False, False),
    "10-frames-all": (10, "frames", True, False),
    "1m": (1.0, "m", False, False),
    "1m-all-from-reference": (1.0, "m", True, True),
}
"""RPE deltas: by frames and by path length, consecutive and all pairs, pairs from the estimate and the reference."""

RPE_RELATIONS = ("translation_part", "rotation_angle_deg", "full_transformation", "point_distance")


@pytest.fixture(scope="module")
def folder():
    try:
        return datasets.TRAJECTORIES.require(datasets.data_dir())
    except datasets.MissingDataError as error:
        pytest.skip(str(error))


@functools.cache
def _evo_paired(pair: str):
    reference, estimate, format = PAIRS[pair]
    root = datasets.TRAJECTORIES.require(datasets.data_dir())
    if format == "kitti":
        return (
            file_interface.read_kitti_poses_file(root / reference),
            file_interface.read_kitti_poses_file(root / estimate),
        )
    ref = file_interface.read_tum_trajectory_file(root / reference)
    est = file_interface.read_tum_trajectory_file(root / estimate)
    return sync.associate_trajectories(ref, est)


@functools.cache
def _ours_paired(pair: str):
    reference, estimate, format = PAIRS[pair]
    root = datasets.TRAJECTORIES.require(datasets.data_dir())
    return associate.pair(io.read(root / reference, format), io.read(root / estimate, format))


@functools.cache
def _evo_aligned(pair: str, mode: str):
    ref, est = _evo_paired(pair)
    est = copy.deepcopy(est)
    if mode in ("se3", "sim3", "scale"):
        est.align(ref, correct_scale=mode != "se3", correct_only_scale=mode == "scale")
    elif mode == "origin":
        est.align_origin(ref)
    return ref, est


@functools.cache
def _evo_ape(pair: str, mode: str, relation: str) -> dict[str, float]:
    metric = metrics.APE(metrics.PoseRelation[relation])
    metric.process_data(_evo_aligned(pair, mode))
    return metric.get_all_statistics()


@functools.cache
def _evo_rpe(pair: str, mode: str, setting: str, relation: str) -> dict[str, float]:
    delta, unit, all_pairs, from_reference = RPE_SETTINGS[setting]
    metric = metrics.RPE(
        metrics.PoseRelation[relation],
        delta,
        Unit.frames if unit == "frames" else Unit.meters,
        ape_rpe.REL_DELTA_TOL,
        all_pairs,
        from_reference,
    )
    metric.process_data(_evo_aligned(pair, mode))
    return metric.get_all_statistics()


ROUNDING_UNITS = 8
"""A statistic also agrees when it is within this many units of rounding of the numbers it is computed from, eps
times their size: max |p| for metres, 1 for the dimensionless and radian relations, 180/pi for degrees. That floor is
below 1e-9 relative for every statistic but two kinds, each a small difference of large numbers: the RPE point
distance's min, | ||q_i - q_j|| - ||p_i - p_j|| | ~ 1e-6 m from positions of hundreds of metres on KITTI, whose
rounding (~1e-13 m) two computations share no more than their matrix products' order; and origin alignment's min,
the first pose's error, zero by construction and left at 1e-16 by rounding."""

SIZE = {"rotation_part": 1.0, "full_transformation": 1.0, "rotation_angle_rad": 1.0, "rotation_angle_deg": 180 / np.pi}


def _floor(relation: str, *trajectories) -> float:
    size = SIZE.get(relation) or max(float(np.abs(t.positions).max()) for t in trajectories)
    return ROUNDING_UNITS * np.finfo(float).eps * size


def _assert_close(ours: dict[str, float], evo: dict[str, float], what: str, floor: float) -> None:
    assert list(ours) == list(evo), what  # evo's names, in evo's order
    far = {k: (ours[k], evo[k]) for k in evo if abs(ours[k] - evo[k]) > max(RELATIVE * abs(evo[k]), floor)}
    assert not far, f"{what}: (ours, evo) beyond {RELATIVE:g} relative and {floor:.3g} absolute: {far}"


def _cases():
    for pair in PAIRS:
        for mode in alignment.MODES:
            for name in JOINT if mode in FITTED else [alignment.DEFAULT_ESTIMATOR]:
                yield pytest.param(pair, mode, name, id=f"{pair}-{mode}-{name}")


@pytest.mark.parametrize("pair", PAIRS)
def test_the_pairing_is_evos(folder, pair):
    ref, est = _ours_paired(pair)
    evo_ref, evo_est = _evo_paired(pair)
    np.testing.assert_array_equal(ref.poses[:, :3, 3], evo_ref.positions_xyz)
    np.testing.assert_array_equal(est.poses[:, :3, 3], evo_est.positions_xyz)
    # The rotations from the quaternions: scipy's and evo's formula, a few units of the last place apart.
    np.testing.assert_allclose(ref.poses, np.array(evo_ref.poses_se3), rtol=0, atol=4e-15)
    np.testing.assert_allclose(est.poses, np.array(evo_est.poses_se3), rtol=0, atol=4e-15)
    if ref.timestamps is not None:
        np.testing.assert_array_equal(ref.timestamps, evo_ref.timestamps)
        np.testing.assert_array_equal(est.timestamps, evo_est.timestamps)


@pytest.mark.slow
@pytest.mark.parametrize(("pair", "mode", "name"), list(_cases()))
def test_ape_statistics_are_evos(folder, pair, mode, name):
    ref, est = _ours_paired(pair)
    aligned, fit = alignment.align(ref, est, mode, name)
    for relation in ape_rpe.RELATIONS:
        ours = ape_rpe.ape(ref, aligned, fit, relation).statistics
        floor = _floor(relation, ref, aligned)
        _assert_close(ours, _evo_ape(pair, mode, relation), f"APE {relation}", floor)


@pytest.mark.slow
@pytest.mark.parametrize("setting", RPE_SETTINGS)
@pytest.mark.parametrize("mode", alignment.MODES)
@pytest.mark.parametrize("pair", PAIRS)
def test_rpe_statistics_are_evos(folder, pair, mode, setting):
    ref, est = _ours_paired(pair)
    aligned, fit = alignment.align(ref, est, mode)
    delta, unit, all_pairs, from_reference = RPE_SETTINGS[setting]
    for relation in RPE_RELATIONS:
        ours = ape_rpe.rpe(ref, aligned, fit, delta, unit, relation, all_pairs, from_reference).statistics
        floor = _floor(relation, ref, aligned)
        _assert_close(ours, _evo_rpe(pair, mode, setting, relation), f"RPE {relation}", floor)


@pytest.mark.parametrize("name", JOINT)
@pytest.mark.parametrize("pair", ["fr2-mono", "fr1-mono", "kitti-orb"])
def test_rpe_after_sim3_by_every_estimator_is_evos(folder, pair, name):
    # The RPE is blind to a rigid alignment but not to the scale, which depends on the estimator's rotation.
    ref, est = _ours_paired(pair)
    aligned, fit = alignment.align(ref, est, "sim3", name)
    ours = ape_rpe.rpe(ref, aligned, fit, 1.0, "m").statistics
    floor = _floor("translation_part", ref, aligned)
    _assert_close(ours, _evo_rpe(pair, "sim3", "1m", "translation_part"), "RPE after sim3", floor)


@pytest.mark.parametrize("name", JOINT)
@pytest.mark.parametrize("pair", PAIRS)
def test_the_scale_on_a_rotation_is_umeyamas(folder, pair, name):
    # tr(R^T Sigma_xy) / sigma_x^2 at Umeyama's R is his eq. (42), tr(D S) / sigma_x^2: evo's c to 1e-12.
    ref, est = _ours_paired(pair)
    R, _, c = geometry.umeyama_alignment(est.positions.T, ref.positions.T, with_scale=True)
    assert alignment.umeyama_scale(est.positions, ref.positions, R) == pytest.approx(c, rel=1e-12, abs=0)
    rotation = estimators.get(name).estimate(est.positions, ref.positions)[:3, :3]
    assert alignment.umeyama_scale(est.positions, ref.positions, rotation) == pytest.approx(c, rel=1e-12, abs=0)


def _stored_stats(folder, which: str) -> dict[str, float]:
    with zipfile.ZipFile(folder / "res_files" / f"{which}_ape.zip") as archive:
        return json.loads(archive.read("stats.json"))


@pytest.mark.parametrize("name", JOINT)
@pytest.mark.parametrize("which", STORED)
def test_the_stored_evo_ape_on_kitti_00(folder, which, name):
    estimate, rmse = STORED[which]
    stored = _stored_stats(folder, which)
    assert stored["rmse"] == rmse  # the zip holds what the data README says
    ours = ape_of_files(folder / "KITTI_00_gt.txt", folder / estimate, "kitti", "se3", name).statistics
    _assert_close(ours, {k: stored[k] for k in ours}, f"APE of {estimate} against evo's stored result", 0.0)


@pytest.mark.parametrize("name", JOINT)
@pytest.mark.parametrize("which", STORED)
def test_the_command_line_prints_the_stored_evo_ape(folder, which, name, capsys):
    estimate, rmse = STORED[which]
    argv = ["traj", "ape", str(folder / "KITTI_00_gt.txt"), str(folder / estimate), "--format", "kitti"]
    assert main([*argv, "--align", "se3", "--estimator", name, "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    assert list(printed["stats"]) == ["rmse", "mean", "median", "std", "min", "max", "sse"]
    assert printed["stats"]["rmse"] == pytest.approx(rmse, rel=RELATIVE, abs=0)
    assert printed["info"]["alignment"]["estimator"] == name


@pytest.mark.parametrize("pair", ["fr2-orb", "fr1-mono"])
def test_the_command_line_rpe_is_evos(folder, pair, capsys):
    reference, estimate, format = PAIRS[pair]
    argv = ["traj", "rpe", str(folder / reference), str(folder / estimate), "--format", format, "--align", "sim3"]
    assert main([*argv, "--delta", "1", "--unit", "m", "--relation", "angle_deg", "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)["stats"]
    _assert_close(printed, _evo_rpe(pair, "sim3", "1m", "rotation_angle_deg"), "traj rpe --json", 0.0)


def test_the_kitti_times_file_times_both_and_changes_nothing(folder, capsys):
    argv = ["traj", "ape", str(folder / "KITTI_00_gt.txt"), str(folder / "KITTI_00_ORB.txt"), "--format", "kitti"]
    assert main([*argv, "--align", "se3", "--times", str(folder / "KITTI_00_gt_times.txt"), "--json"]) == 0
    rmse = json.loads(capsys.readouterr().out)["stats"]["rmse"]
    assert rmse == pytest.approx(STORED["orb"][1], rel=RELATIVE, abs=0)


@pytest.mark.parametrize("seed", range(20))
def test_matching_timestamps_is_evos_ties_and_repeats_included(seed):
    rng = np.random.default_rng(seed)
    # Coarse stamps (multiples of 5 ms) repeat and tie; max_diff 0.01 s falls exactly on some differences.
    stamps_1 = np.sort(rng.integers(0, 200, rng.integers(1, 60)) * 0.005)
    stamps_2 = np.sort(rng.integers(0, 200, rng.integers(1, 60)) * 0.005)
    offset = float(rng.choice([0.0, 0.005, -0.0125]))
    expected = sync.matching_time_indices(stamps_1, stamps_2, 0.01, offset)
    ours = associate.matching_indices(stamps_1, stamps_2, 0.01, offset)
    assert [list(map(int, ours[0])), list(map(int, ours[1]))] == [list(expected[0]), list(expected[1])]
