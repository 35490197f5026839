"""Bad trajectory input: each case a clear error naming the file and line, or both files, or the delta."""

import re

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from rigidbench.experiments.cli import main
from rigidbench.experiments.trajectories import alignment, ape_rpe, associate, io
from rigidbench.experiments.trajectories.errors import AssociationError, DeltaError, TrajectoryFormatError

IDENTITY_KITTI = "1 0 0 0 0 1 0 0 0 0 1 0\n"


def _kitti_line(R: np.ndarray, t, digits: int = 9) -> str:
    return " ".join(f"{v:.{digits}f}" for v in np.hstack([R, np.reshape(t, (3, 1))]).ravel()) + "\n"


def _kitti(tmp_path, name: str, count: int = 5, step: float = 1.0) -> str:
    """A straight KITTI trajectory of `count` poses, `step` m apart along x, turning slowly about z."""
    lines = [_kitti_line(Rotation.from_rotvec([0, 0, 0.01 * i]).as_matrix(), [step * i, 0, 0]) for i in range(count)]
    path = tmp_path / name
    path.write_text("".join(lines))
    return path


def _tum(tmp_path, name: str, stamps, text: str = "") -> str:
    path = tmp_path / name
    path.write_text(text + "".join(f"{t:.6f} {i} {i % 2} 0 0 0 0 1\n" for i, t in enumerate(stamps)))
    return path


def _raises(error, *fragments: str):
    """pytest.raises(error) whose message holds every fragment, literally."""
    return pytest.raises(error, match=".*".join(re.escape(f) for f in fragments))


def test_a_line_with_the_wrong_number_of_columns(tmp_path):
    path = tmp_path / "short.txt"
    path.write_text(IDENTITY_KITTI + "1 0 0 0 0 1 0 0 0 0 1\n")
    with _raises(TrajectoryFormatError, f"{path}, line 2", "11 numbers", "KITTI line has 12"):
        io.read_kitti(path)


def test_a_tum_line_with_the_wrong_number_of_columns(tmp_path):
    path = _tum(tmp_path, "tum.txt", [0.0], text="# t x y z qx qy qz qw\n0.5 1 2 3 0 0 1\n")
    with _raises(TrajectoryFormatError, f"{path}, line 2", "7 numbers", "TUM line has 8"):
        io.read_tum(path)


def test_a_word_where_a_number_belongs(tmp_path):
    path = tmp_path / "word.txt"
    path.write_text(IDENTITY_KITTI + "1 0 0 0 0 1 0 zero 0 0 1 0\n")
    with _raises(TrajectoryFormatError, f"{path}, line 2", "'zero' is not a number"):
        io.read_kitti(path)


@pytest.mark.parametrize("bad", ["nan", "inf", "-inf"])
def test_a_nan_or_infinite_pose(tmp_path, bad):
    path = tmp_path / "nan.txt"
    path.write_text(IDENTITY_KITTI * 3 + f"1 0 0 {bad} 0 1 0 0 0 0 1 0\n")
    with _raises(TrajectoryFormatError, f"{path}, line 4", "NaN or infinite"):
        io.read_kitti(path)


def test_a_nan_in_a_tum_quaternion(tmp_path):
    path = _tum(tmp_path, "nan.txt", [0.0, 0.1])
    path.write_text(path.read_text() + "0.2 0 0 0 0 0 nan 1\n")
    with _raises(TrajectoryFormatError, f"{path}, line 3", "NaN or infinite"):
        io.read_tum(path)


def test_a_rotation_that_is_not_orthonormal(tmp_path):
    path = tmp_path / "sheared.txt"
    path.write_text(IDENTITY_KITTI + _kitti_line(np.eye(3) + 1e-4 * np.triu(np.ones((3, 3)), 1), [0, 0, 0]))
    with _raises(TrajectoryFormatError, f"{path}, line 2", "not orthonormal", "||R^T R - I|| = 0.000"):
        io.read_kitti(path)


def test_a_reflection_is_no_rotation(tmp_path):
    path = tmp_path / "mirror.txt"
    path.write_text(_kitti_line(np.diag([1.0, 1.0, -1.0]), [0, 0, 0]))
    with _raises(TrajectoryFormatError, f"{path}, line 1", "not orthonormal", "det R = -1"):
        io.read_kitti(path)


@pytest.mark.parametrize("digits", [6, 7, 9])
def test_a_rotation_rounded_to_the_digits_written_is_accepted(tmp_path, digits):
    # Rounding to d decimals moves R^T R - I by up to ~3 units of the last digit: that is no error.
    R = Rotation.from_rotvec([0.3, -0.2, 1.1]).as_matrix()
    path = tmp_path / "rounded.txt"
    path.write_text(_kitti_line(R, [1, 2, 3], digits) * 3)
    assert len(io.read_kitti(path)) == 3


def test_the_tolerance_follows_the_digits_written(tmp_path):
    # 4 decimals allow 20 units of 1e-4; an error of 1e-3 is rounding there, but not with 9 decimals.
    R = Rotation.from_rotvec([0.0, 0.0, 0.5]).as_matrix() * (1 + 5e-4)
    coarse, fine = tmp_path / "coarse.txt", tmp_path / "fine.txt"
    coarse.write_text(_kitti_line(R, [0, 0, 0], 4))
    fine.write_text(_kitti_line(R, [0, 0, 0], 9))
    assert len(io.read_kitti(coarse)) == 1
    with _raises(TrajectoryFormatError, f"{fine}, line 1", "not orthonormal", "allows 2.38e-06"):
        io.read_kitti(fine)


def test_a_quaternion_far_from_unit_norm(tmp_path):
    path = _tum(tmp_path, "q.txt", [0.0])
    path.write_text(path.read_text() + "0.1 0 0 0 0 0 0 0.5\n")
    # One decimal would allow 20 units of 0.1: no rotation is that far off unit norm (io.MOST_ROUNDING).
    with _raises(TrajectoryFormatError, f"{path}, line 2", "quaternion has norm 0.5", "allows 0.05"):
        io.read_tum(path)


def test_decreasing_timestamps(tmp_path):
    path = _tum(tmp_path, "time.txt", [0.0, 0.1, 0.2, 0.15, 0.3], text="# comment\n")
    with _raises(TrajectoryFormatError, f"{path}, line 5", "0.15 is earlier than 0.2 on line 4", "must not decrease"):
        io.read_tum(path)


def test_repeated_timestamps_are_allowed(tmp_path):
    # TUM's fr2/desk ground truth repeats stamps; evo takes them as sorted.
    assert len(io.read_tum(_tum(tmp_path, "repeat.txt", [0.0, 0.1, 0.1, 0.2]))) == 4


@pytest.mark.parametrize("text", ["", "# only a comment\n\n"])
def test_an_empty_file(tmp_path, text):
    path = tmp_path / "empty.txt"
    path.write_text(text)
    with _raises(TrajectoryFormatError, f"{path}: no poses"):
        io.read_tum(path)


def test_a_times_file_of_another_length(tmp_path):
    poses, times = _kitti(tmp_path, "poses.txt", 5), tmp_path / "times.txt"
    times.write_text("0\n0.1\n0.2\n")
    with _raises(AssociationError, f"{times} has 3 times but {poses} has 5 poses"):
        io.with_times(io.read_kitti(poses), times)


def test_a_times_file_going_back(tmp_path):
    times = tmp_path / "times.txt"
    times.write_text("0\n0.1\n0.05\n")
    with _raises(TrajectoryFormatError, f"{times}, line 3", "earlier"):
        io.read_times(times)


def test_kitti_trajectories_of_different_lengths(tmp_path):
    ref, est = _kitti(tmp_path, "gt.txt", 5), _kitti(tmp_path, "est.txt", 4)
    with _raises(AssociationError, f"{ref} has 5 poses and {est} has 4", "must be equal"):
        associate.pair(io.read_kitti(ref), io.read_kitti(est))


def test_no_matching_timestamps(tmp_path):
    ref, est = _tum(tmp_path, "gt.txt", [0.0, 0.1, 0.2]), _tum(tmp_path, "est.txt", [5.0, 5.1])
    with _raises(AssociationError, f"no matching timestamps between {ref} and {est} within 0.01 s"):
        associate.pair(io.read_tum(ref), io.read_tum(est))


def _paired(tmp_path, count=5, step=1.0):
    ref = io.read_kitti(_kitti(tmp_path, "gt.txt", count, step))
    return ref, io.read_kitti(_kitti(tmp_path, "est.txt", count, step))


def test_a_delta_in_metres_longer_than_the_path(tmp_path):
    ref, est = _paired(tmp_path)
    aligned, fit = alignment.align(ref, est, "none")
    with _raises(DeltaError, f"delta 10 m selects no pair of poses of {est.path}", "4 m long, shorter than the delta"):
        ape_rpe.rpe(ref, aligned, fit, 10.0, "m")


def test_a_delta_in_frames_longer_than_the_trajectory(tmp_path):
    ref, est = _paired(tmp_path)
    aligned, fit = alignment.align(ref, est, "none")
    with _raises(DeltaError, f"delta 5 frames is longer than {ref.path}: it has 5 poses"):
        ape_rpe.rpe(ref, aligned, fit, 5, "frames", pairs_from_reference=True)


@pytest.mark.parametrize(("delta", "unit"), [(0, "frames"), (-1.0, "m"), (1.5, "frames")])
def test_a_delta_that_is_no_delta(tmp_path, delta, unit):
    ref, est = _paired(tmp_path)
    aligned, fit = alignment.align(ref, est, "none")
    with _raises(DeltaError, f"delta {delta:g} {unit}: a delta is a positive number"):
        ape_rpe.rpe(ref, aligned, fit, delta, unit)


def test_the_command_line_names_the_file_and_line_and_exits_2(tmp_path, capsys):
    ref = _kitti(tmp_path, "gt.txt", 3)
    est = tmp_path / "est.txt"
    est.write_text(IDENTITY_KITTI + "1 0 0 0 0 1 0 0 0 0 1 nan\n" + IDENTITY_KITTI)
    assert main(["traj", "ape", str(ref), str(est), "--format", "kitti", "--align", "se3"]) == 2
    assert f"rigidbench: {est}, line 2: a NaN or infinite number" in capsys.readouterr().err


def test_the_command_line_rpe_with_too_long_a_delta_exits_2(tmp_path, capsys):
    ref, est = _kitti(tmp_path, "gt.txt", 4), _kitti(tmp_path, "est.txt", 4)
    assert main(["traj", "rpe", str(ref), str(est), "--format", "kitti", "--delta", "100", "--unit", "m"]) == 2
    assert "delta 100 m selects no pair of poses" in capsys.readouterr().err


def test_an_exact_copy_has_no_error_in_any_mode(tmp_path):
    # A curve, not a line: the positions of a straight path do not fix the rotation of an alignment.
    lines = [
        _kitti_line(Rotation.from_rotvec([0, 0, 0.1 * i]).as_matrix(), [i, np.sin(i), 0.1 * i * i]) for i in range(8)
    ]
    (tmp_path / "curve.txt").write_text("".join(lines))
    ref = est = io.read_kitti(tmp_path / "curve.txt")
    for mode in alignment.MODES:
        aligned, fit = alignment.align(ref, est, mode)
        for relation in ape_rpe.RELATIONS:
            assert ape_rpe.ape(ref, aligned, fit, relation).statistics["max"] < 1e-8, (mode, relation)  # 9 digits
        assert ape_rpe.rpe(ref, aligned, fit, 2.0, "m", all_pairs=True).statistics["max"] < 1e-8, mode


def test_a_times_file_for_a_tum_file_is_refused(tmp_path, capsys):
    ref, est, times = _tum(tmp_path, "gt.txt", [0.0, 0.1]), _tum(tmp_path, "est.txt", [0.0, 0.1]), tmp_path / "t.txt"
    times.write_text("0\n0.1\n")
    assert main(["traj", "ape", str(ref), str(est), "--format", "tum", "--times", str(times)]) == 2
    assert f"{times}: a times file times KITTI poses" in capsys.readouterr().err


def test_an_unknown_estimator_is_refused_in_every_mode(tmp_path, capsys):
    ref, est = _kitti(tmp_path, "gt.txt", 3), _kitti(tmp_path, "est.txt", 3)
    assert main(["traj", "ape", str(ref), str(est), "--format", "kitti", "--estimator", "dqq"]) == 2
    assert "dqq" in capsys.readouterr().err


@pytest.mark.parametrize("case", ["missing", "folder", "binary"])
def test_a_path_that_is_no_readable_text_file(tmp_path, case):
    path = tmp_path / "poses.txt"
    if case == "folder":
        path.mkdir()
    elif case == "binary":
        path.write_bytes(b"1 0 0 0 \xff\xfe\x00 0 1 0 0 0 0 1 0\n")
    expected = {"missing": "cannot be read", "folder": "cannot be read", "binary": "not a text file"}[case]
    with _raises(TrajectoryFormatError, str(path), expected):
        io.read_kitti(path)


def test_a_trajectory_along_a_line_fixes_no_rigid_alignment(tmp_path, capsys):
    straight = tmp_path / "straight.txt"
    straight.write_text("".join(f"{i}.0 {i} 0 0 0 0 0 1\n" for i in range(10)))
    argv = ["traj", "ape", str(straight), str(straight), "--format", "tum"]
    assert main([*argv, "--align", "se3"]) == 2
    assert "straight.txt: its 10 paired positions do not fix a se3 alignment" in capsys.readouterr().err
    assert main([*argv, "--align", "origin"]) == 0
