"""Trajectory files: KITTI poses (12 numbers a line, the row-major 3x4 [R|t]), TUM trajectories
(`t x y z qx qy qz qw`, Hamilton quaternion with the scalar last, `#` comment lines) and KITTI times files (one
time a line), read as evo 1.38.1's `file_interface.read_kitti_poses_file` and `read_tum_trajectory_file` read
them (evo/tools/file_interface.py:177 and :121), but checked: every malformed line is an error naming the file
and the line."""

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from .errors import AssociationError, TrajectoryFormatError

FLOAT32_UNIT = 2.0**-23
"""The spacing of float32 numbers just below 1: SLAM systems keep poses in float32 (ORB-SLAM2's cv::Mat CV_32F)
and print more digits than that carries, so no entry of a rotation is known better than this."""

ROUNDING_UNITS = 20
"""How many units of an entry's last reliable digit a rotation may be off orthonormal and still count as rounding.
Rounding each of the nine entries by at most half a unit u moves R^T R - I by at most 2 ||dR||_F <= 3u (Frobenius);
the float32 arithmetic that produced the entries adds a few units more (ORB-SLAM2's KITTI 00 estimate reaches 8
units, 9.5e-7). A rotation that is wrong rather than rounded (a scaled, sheared or unnormalised matrix) is off by
far more, 1e-3 and up."""

MOST_ROUNDING = 0.05
"""However few digits a line is written with, a rotation further than this from orthonormal is no rotation: a line
such as `0 0 0 0.5` (a quaternion of norm 0.5) shows no precision at all, and quaternions rounded to two decimals are
still within 1e-2 of unit norm."""


@dataclass(frozen=True)
class Trajectory:
    """N poses T_world_frame, (N, 4, 4) float64; their timestamps in seconds, (N,), or None (a KITTI file without
    a times file); and the file they were read from."""

    poses: np.ndarray
    timestamps: np.ndarray | None
    path: Path

    def __len__(self) -> int:
        return len(self.poses)

    @property
    def positions(self) -> np.ndarray:
        """The (N, 3) positions, the translation parts of the poses."""
        return self.poses[:, :3, 3]

    def with_poses(self, poses: np.ndarray) -> "Trajectory":
        return dataclasses.replace(self, poses=poses)

    def subset(self, indices: np.ndarray) -> "Trajectory":
        """The poses (and timestamps) at `indices`, in that order."""
        stamps = None if self.timestamps is None else self.timestamps[indices]
        return dataclasses.replace(self, poses=self.poses[indices], timestamps=stamps)


def _last_digit_unit(token: str) -> float:
    """The unit of the last digit a number is written with (0.9999994 -> 1e-7, 9.999978e-01 -> 1e-7); 0 for an
    integer such as 0 or 1, which is exact whatever precision the file keeps."""
    mantissa, _, exponent = token.lower().partition("e")
    if "." not in mantissa and not exponent:
        return 0.0
    decimals = len(mantissa.partition(".")[2])
    return 10.0 ** (int(exponent or 0) - decimals)


def _rounding_tolerance(tokens: list[str]) -> float:
    """How far from orthonormal (||R^T R - I||_F) or from unit norm (a quaternion) the entries `tokens` may be by
    rounding alone: ROUNDING_UNITS units of the coarser of their last printed digit and float32's, at most
    MOST_ROUNDING."""
    return min(MOST_ROUNDING, ROUNDING_UNITS * max(FLOAT32_UNIT, *(_last_digit_unit(t) for t in tokens)))


def _rows(path: Path, columns: int, layout: str) -> tuple[np.ndarray, list[int], list[list[str]]]:
    """The numbers of every data line (not empty, not a `#` comment), their 1-based line numbers and their
    tokens; a line with another count of numbers, a word or a NaN/inf is an error naming the file and line."""
    try:
        text = path.read_text(encoding="utf-8-sig")  # -sig: a byte-order mark, as evo skips one
    except OSError as error:
        raise TrajectoryFormatError(f"{path}: cannot be read ({error.strerror or error})") from None
    except UnicodeDecodeError as error:
        raise TrajectoryFormatError(f"{path}: not a text file ({error.reason} at byte {error.start})") from None
    rows, lines, tokens = [], [], []
    for number, line in enumerate(text.split("\n"), start=1):  # numbered by newline, as an editor numbers them
        words = line.split()
        if not words or line.startswith("#"):
            continue
        if len(words) != columns:
            raise TrajectoryFormatError(
                f"{path}, line {number}: {len(words)} numbers, but a {layout} line has {columns}"
            )
        try:
            values = [float(word) for word in words]
        except ValueError:
            bad = next(w for w in words if not _is_number(w))
            raise TrajectoryFormatError(f"{path}, line {number}: {bad!r} is not a number") from None
        if not all(np.isfinite(values)):
            raise TrajectoryFormatError(f"{path}, line {number}: a NaN or infinite number in a pose")
        rows.append(values)
        lines.append(number)
        tokens.append(words)
    if not rows:
        raise TrajectoryFormatError(f"{path}: no poses (an empty file, or only comments)")
    return np.array(rows, dtype=np.float64), lines, tokens


def _is_number(word: str) -> bool:
    try:
        float(word)
    except ValueError:
        return False
    return True


def _check_monotonic(path: Path, stamps: np.ndarray, lines: list[int]) -> None:
    # Equal stamps are allowed: TUM's fr2/desk ground truth repeats some, and evo's association takes them as sorted.
    back = np.flatnonzero(np.diff(stamps) < 0)
    if back.size:
        i = int(back[0]) + 1
        raise TrajectoryFormatError(
            f"{path}, line {lines[i]}: timestamp {stamps[i]:.9g} is earlier than {stamps[i - 1]:.9g} on line "
            f"{lines[i - 1]}; the timestamps must not decrease"
        )


def read_kitti(path: Path | str) -> Trajectory:
    """A KITTI pose file (evo/tools/file_interface.py:177): each line the row-major 3x4 [R|t], without
    timestamps. Each R must be orthonormal with determinant +1 to within its rounding (`ROUNDING_UNITS`)."""
    path = Path(path)
    rows, lines, tokens = _rows(path, 12, "KITTI")
    poses = np.tile(np.eye(4), (len(rows), 1, 1))
    poses[:, :3, :] = rows.reshape(-1, 3, 4)
    R = poses[:, :3, :3]
    off = np.linalg.norm(np.swapaxes(R, 1, 2) @ R - np.eye(3), axis=(1, 2))
    det = np.linalg.det(R)
    for i in np.flatnonzero((off > ROUNDING_UNITS * FLOAT32_UNIT) | (det < 0)):  # the least any line allows
        tolerance = _rounding_tolerance([tokens[i][k] for k in (0, 1, 2, 4, 5, 6, 8, 9, 10)])
        if off[i] > tolerance or det[i] < 0:
            raise TrajectoryFormatError(
                f"{path}, line {lines[i]}: the rotation is not orthonormal (||R^T R - I|| = {off[i]:.3g}, "
                f"det R = {det[i]:.6g}); rounding of the digits it carries allows {tolerance:.3g}"
            )
    return Trajectory(poses, None, path)


def read_tum(path: Path | str) -> Trajectory:
    """A TUM trajectory file (evo/tools/file_interface.py:121): `t x y z qx qy qz qw` a line, `#` comments. The
    rotation is the normalised quaternion's, as evo's `transformations.quaternion_matrix` normalises it; a
    quaternion whose norm is further from 1 than its rounding allows is an error, as are decreasing timestamps."""
    path = Path(path)
    rows, lines, tokens = _rows(path, 8, "TUM")
    norm = np.linalg.norm(rows[:, 4:], axis=1)
    for i in np.flatnonzero(np.abs(norm - 1) > ROUNDING_UNITS * FLOAT32_UNIT):  # the least any line allows
        tolerance = _rounding_tolerance(tokens[i][4:])
        if abs(norm[i] - 1) > tolerance:
            raise TrajectoryFormatError(
                f"{path}, line {lines[i]}: the quaternion has norm {norm[i]:.6g}, not 1: no rotation (rounding of "
                f"the digits it carries allows {tolerance:.3g})"
            )
    _check_monotonic(path, rows[:, 0], lines)
    poses = np.tile(np.eye(4), (len(rows), 1, 1))
    poses[:, :3, :3] = Rotation.from_quat(rows[:, 4:]).as_matrix()  # scipy's order is scalar last, as TUM's
    poses[:, :3, 3] = rows[:, 1:4]
    return Trajectory(poses, rows[:, 0].copy(), path)


def read_times(path: Path | str) -> np.ndarray:
    """A KITTI times file: one time in seconds a line, not decreasing."""
    path = Path(path)
    rows, lines, _ = _rows(path, 1, "times file")
    _check_monotonic(path, rows[:, 0], lines)
    return rows[:, 0].copy()


def with_times(trajectory: Trajectory, times_path: Path | str) -> Trajectory:
    """`trajectory` with the times of a KITTI times file, one for each of its poses."""
    stamps = read_times(times_path)
    if len(stamps) != len(trajectory):
        raise AssociationError(
            f"{times_path} has {len(stamps)} times but {trajectory.path} has {len(trajectory)} poses; a times file "
            "gives one time for each pose"
        )
    return dataclasses.replace(trajectory, timestamps=stamps)


READERS = {"kitti": read_kitti, "tum": read_tum}
"""The readers by the name `--format` gives them."""


def read(path: Path | str, format: str) -> Trajectory:
    """The trajectory in `path`, a file of `format` ('kitti' or 'tum')."""
    if format not in READERS:
        raise TrajectoryFormatError(f"{path}: unknown format {format!r}; the formats are {', '.join(READERS)}")
    return READERS[format](path)
