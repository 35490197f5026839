"""The KITTI odometry drift: the devkit's definition against a plain re-implementation, kiss-icp's port, and bad
input."""

import json
import math

import numpy as np
import pytest

from rigidbench.estimators.geometry import homogeneous, rotation_about
from rigidbench.experiments import datasets
from rigidbench.experiments.trajectories import io
from rigidbench.experiments.trajectories.kitti import KittiDriftError, kitti_drift
from rigidbench.experiments.trajectories.registration_metrics import InvalidPoseError


def _kitti(name: str) -> np.ndarray:
    path = datasets.data_dir() / "trajectories" / name
    if not path.is_file():
        pytest.skip(f"the shared trajectories are absent: no {path} (see ../shared/data/README.md, trajectories/)")
    return io.read_kitti(path).poses


def _devkit_by_hand(poses_gt, poses_result, to_degrees=180 / math.pi):
    """evaluate_odometry.cpp's calcSequenceErrors and saveStats written out in loops, in double precision."""
    dist = [0.0]
    for i in range(1, len(poses_gt)):
        dx, dy, dz = poses_gt[i - 1][:3, 3] - poses_gt[i][:3, 3]
        dist.append(dist[i - 1] + math.sqrt(dx * dx + dy * dy + dz * dz))
    t_sum = r_sum = 0.0
    count = 0
    for first_frame in range(0, len(poses_gt), 10):
        for length in (100, 200, 300, 400, 500, 600, 700, 800):
            last_frame = -1
            for i in range(first_frame, len(dist)):
                if dist[i] > dist[first_frame] + length:
                    last_frame = i
                    break
            if last_frame == -1:
                continue
            delta_gt = np.linalg.inv(poses_gt[first_frame]) @ poses_gt[last_frame]
            delta_result = np.linalg.inv(poses_result[first_frame]) @ poses_result[last_frame]
            error = np.linalg.inv(delta_result) @ delta_gt
            d = 0.5 * (error[0, 0] + error[1, 1] + error[2, 2] - 1.0)
            r_sum += math.acos(max(min(d, 1.0), -1.0)) / length
            t_sum += math.sqrt(error[0, 3] ** 2 + error[1, 3] ** 2 + error[2, 3] ** 2) / length
            count += 1
    return 100 * t_sum / count, to_degrees * r_sum / count


def _devkit_in_float(poses_gt, poses_result):
    """The same in the devkit's own arithmetic: its distances, errors and sums are C++ floats (the matrices double)."""
    f32 = np.float32
    steps = (poses_gt[:-1, :3, 3] - poses_gt[1:, :3, 3]).astype(f32)
    dist = np.concatenate([[f32(0)], np.cumsum(np.sqrt((steps * steps).sum(axis=1, dtype=f32)), dtype=f32)])
    t_sum = r_sum = f32(0)
    count = 0
    for first_frame in range(0, len(poses_gt), 10):
        for length in map(f32, (100, 200, 300, 400, 500, 600, 700, 800)):
            later = np.nonzero(dist[first_frame:] > f32(dist[first_frame] + length))[0]
            if not len(later):
                continue
            last_frame = first_frame + later[0]
            delta_gt = np.linalg.inv(poses_gt[first_frame]) @ poses_gt[last_frame]
            delta_result = np.linalg.inv(poses_result[first_frame]) @ poses_result[last_frame]
            error = np.linalg.inv(delta_result) @ delta_gt
            a, b, c = (f32(error[i, i]) for i in range(3))
            d = f32(0.5 * (float(a + b + c) - 1.0))  # `float d = 0.5*(a+b+c-1.0)`: a+b+c in float, the rest double
            dx, dy, dz = (f32(v) for v in error[:3, 3])
            r_sum = f32(r_sum + np.arccos(min(max(d, f32(-1)), f32(1))) / length)
            t_sum = f32(t_sum + np.sqrt(dx * dx + dy * dy + dz * dz) / length)
            count += 1
    return 100 * float(t_sum / f32(count)), math.degrees(float(r_sum / f32(count)))


@pytest.mark.parametrize("estimate", ["KITTI_00_ORB.txt", "KITTI_00_SPTAM.txt"])
def test_kiss_icp_compatibility_equals_its_sequence_error(estimate):
    from kiss_icp.metrics import sequence_error

    reference, poses = _kitti("KITTI_00_gt.txt"), _kitti(estimate)
    drift = kitti_drift(reference, poses, compat="kiss-icp")
    # sequence_error returns C++ floats: 1e-6 is well above their 6e-8 rounding.
    translation, rotation = sequence_error(reference, poses)
    assert drift.translation_percent == pytest.approx(translation, rel=1e-6)
    assert drift.rotation_deg_per_m == pytest.approx(rotation, rel=1e-6)


@pytest.mark.parametrize("estimate", ["KITTI_00_ORB.txt", "KITTI_00_SPTAM.txt"])
def test_the_devkit_mode_equals_the_devkit_written_out(estimate):
    reference, poses = _kitti("KITTI_00_gt.txt"), _kitti(estimate)
    drift = kitti_drift(reference, poses)
    translation, rotation = _devkit_by_hand(reference, poses)
    assert drift.translation_percent == pytest.approx(translation, rel=1e-12)
    assert drift.rotation_deg_per_m == pytest.approx(rotation, rel=1e-12)
    # The modes differ only in kiss-icp's 3.14 for pi, which reads the rotation drift 0.05 % high.
    kiss = kitti_drift(reference, poses, compat="kiss-icp")
    assert kiss.translation_percent == drift.translation_percent
    assert kiss.rotation_deg_per_m / drift.rotation_deg_per_m == pytest.approx(math.pi / 3.14, rel=1e-15)


@pytest.mark.parametrize("estimate", ["KITTI_00_ORB.txt", "KITTI_00_SPTAM.txt"])
def test_the_devkits_float_arithmetic_moves_the_drift_by_less_than_1e_4(estimate):
    # The exact mode is the devkit's definition in float64. The devkit's float arithmetic quantises a segment's
    # rotation error (its smallest nonzero angle is acos(1 - 6e-8) = 3.5e-4 rad) and moves KITTI 00's drift by 3e-6
    # to 9e-5 relative, below the digits its stats.txt prints (%f of the fraction). The devkit's functions compiled
    # with a double Matrix stand-in print 0.69973371 % and 0.00253352139 deg/m for ORB-SLAM2, as this emulation does.
    reference, poses = _kitti("KITTI_00_gt.txt"), _kitti(estimate)
    drift = kitti_drift(reference, poses)
    translation, rotation = _devkit_in_float(reference, poses)
    assert 1e-7 < abs(translation / drift.translation_percent - 1) < 2e-5
    assert 1e-6 < abs(rotation / drift.rotation_deg_per_m - 1) < 2e-4


def test_the_per_length_means_make_up_the_total():
    drift = kitti_drift(_kitti("KITTI_00_gt.txt"), _kitti("KITTI_00_ORB.txt"))
    assert [row.length_m for row in drift.per_length] == [100, 200, 300, 400, 500, 600, 700, 800]
    assert sum(row.segments for row in drift.per_length) == drift.segments == 3283
    weighted = sum(row.segments * row.translation_percent for row in drift.per_length) / drift.segments
    assert weighted == pytest.approx(drift.translation_percent, rel=1e-12)


def _straight_line(metres: int, scale: float = 1.0) -> np.ndarray:
    poses = np.tile(np.eye(4), (metres + 1, 1, 1))
    poses[:, 2, 3] = scale * np.arange(metres + 1.0)  # forward along the camera's z, one frame a metre
    return poses


def test_a_one_percent_scale_error_on_a_straight_line():
    drift = kitti_drift(_straight_line(1000), _straight_line(1000, scale=1.01))
    # A segment ends at the first frame *past* its length, here L + 1 m, but is divided by L: the devkit's drift of a
    # 1 % scale error is 1 % times the mean of (L + 1) / L over the segments, not 1 % exactly.
    counts = {length: len(range(0, 1001 - length - 1, 10)) for length in range(100, 801, 100)}
    expected = sum(n * (length + 1) / length for length, n in counts.items()) / sum(counts.values())
    assert drift.segments == sum(counts.values())
    assert drift.translation_percent == pytest.approx(expected, rel=1e-12)
    assert 1.0 < drift.translation_percent < 1.01
    assert drift.rotation_deg_per_m == 0
    assert [row.segments for row in drift.per_length] == list(counts.values())


def test_the_drift_ignores_the_estimates_own_origin():
    reference = _kitti("KITTI_00_gt.txt")[:1500]
    moved = homogeneous(rotation_about([0.2, 1, 0.1], 2.0), [30.0, -4.0, 7.0]) @ reference
    drift = kitti_drift(reference, moved)
    assert drift.translation_percent < 1e-9 and drift.rotation_deg_per_m < 1e-6


def test_different_lengths_are_refused():
    with pytest.raises(KittiDriftError, match="the reference has 1001 poses and the estimate 1000: the devkit"):
        kitti_drift(_straight_line(1000), _straight_line(999))


def test_a_path_shorter_than_the_shortest_segment_is_refused():
    with pytest.raises(KittiDriftError, match=r"the reference path is 100.0 m long: no segment of 100 m fits"):
        kitti_drift(_straight_line(100), _straight_line(100))


def test_nan_and_non_rigid_poses_are_refused_naming_the_frame():
    reference, estimate = _straight_line(300), _straight_line(300)
    estimate[17, 1, 3] = np.nan
    with pytest.raises(InvalidPoseError, match="estimate pose 17 is not finite"):
        kitti_drift(reference, estimate)
    estimate[17, 1, 3] = 0
    estimate[40, :3, :3] *= 1.01
    orthonormal = r"estimate pose 40: the rotation block is not orthonormal \(\|R\^T R - I\| ="
    with pytest.raises(InvalidPoseError, match=orthonormal):
        kitti_drift(reference, estimate)
    reference[3, :3, :3] = np.diag([1, 1, -1])
    with pytest.raises(InvalidPoseError, match="reference pose 3: the rotation block is a reflection"):
        kitti_drift(reference, _straight_line(300))
    with pytest.raises(InvalidPoseError, match=r"reference: expected 4x4 poses, got an array of shape \(301, 3, 4\)"):
        kitti_drift(reference[:, :3], estimate)
    with pytest.raises(ValueError, match="unknown compat 'evo': choose one of devkit, kiss-icp"):
        kitti_drift(reference, estimate, compat="evo")


@pytest.mark.parametrize("compat", ["devkit", "kiss-icp"])
def test_the_command_line_prints_the_drift_of_the_library_and_of_kiss_icp(compat, capsys):
    from kiss_icp.metrics import sequence_error

    from rigidbench.experiments.cli import main

    reference, estimate = _kitti("KITTI_00_gt.txt"), _kitti("KITTI_00_ORB.txt")
    folder = datasets.data_dir() / "trajectories"
    argv = ["traj", "kitti", str(folder / "KITTI_00_gt.txt"), str(folder / "KITTI_00_ORB.txt"), "--compat", compat]
    assert main([*argv, "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    drift = kitti_drift(reference, estimate, compat=compat)
    assert (printed["translation_percent"], printed["rotation_deg_per_m"]) == (
        drift.translation_percent,
        drift.rotation_deg_per_m,
    )
    if compat == "kiss-icp":
        # kiss-icp returns floats: 6e-8 relative is their rounding.
        assert printed["translation_percent"] == pytest.approx(sequence_error(reference, estimate)[0], rel=1e-6)
        assert printed["rotation_deg_per_m"] == pytest.approx(sequence_error(reference, estimate)[1], rel=1e-6)


def test_the_command_line_names_both_files_when_their_lengths_differ(tmp_path, capsys):
    from rigidbench.experiments.cli import main

    folder = datasets.data_dir() / "trajectories"
    _kitti("KITTI_00_ORB.txt")
    short = tmp_path / "short.txt"
    short.write_text("".join((folder / "KITTI_00_ORB.txt").read_text().splitlines(keepends=True)[:4000]))
    assert main(["traj", "kitti", str(folder / "KITTI_00_gt.txt"), str(short)]) == 2
    message = capsys.readouterr().err
    assert "KITTI_00_gt.txt" in message and "short.txt" in message and "4541" in message and "4000" in message


@pytest.mark.parametrize("estimate", ["KITTI_00_ORB.txt", "KITTI_00_SPTAM.txt"])
def test_kiss_icps_absolute_trajectory_error_is_the_se3_ape(estimate):
    """kiss_icp.metrics.absolute_trajectory_error: Umeyama without scale on the positions, then the rmse of the
    error poses' rotation angle (rad) and translation (m); returned as floats, hence 1e-6 relative."""
    from kiss_icp.metrics import absolute_trajectory_error

    from rigidbench.experiments.trajectories.files import ape_of_files

    folder = datasets.data_dir() / "trajectories"
    rotation, translation = absolute_trajectory_error(_kitti("KITTI_00_gt.txt"), _kitti(estimate))
    files = (folder / "KITTI_00_gt.txt", folder / estimate, "kitti", "se3")
    assert ape_of_files(*files).statistics["rmse"] == pytest.approx(translation, rel=1e-6)
    assert ape_of_files(*files, relation="angle_rad").statistics["rmse"] == pytest.approx(rotation, rel=1e-6)
