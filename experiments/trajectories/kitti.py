"""The KITTI odometry benchmark's drift, as the devkit's cpp/evaluate_odometry.cpp defines it, and kiss-icp's port.

    from rigidbench.experiments.trajectories.kitti import kitti_drift
    drift = kitti_drift(ground_truth, estimate)  # (N, 4, 4) each, one pose per frame
    drift.translation_percent, drift.rotation_deg_per_m

From every 10th frame, for each length of 100, 200, ..., 800 m of the ground truth's path, the segment ends at the
first frame past that length; its error is the motion of the estimate over the segment against the ground truth's,
divided by the length; the drift is the mean over all segments (`calcSequenceErrors` and `saveStats`). Followed:
the odometry benchmark's devkit_odometry.zip, cpp/evaluate_odometry.cpp, and kiss-icp 1.3.0's
cpp/kiss_icp/metrics/Metrics.cpp. Where they differ and what is chosen: docs/design.md, "Trajectory drift and
registration recall".
"""

from dataclasses import dataclass
from typing import Literal

import numpy as np

from .errors import TrajectoryError
from .registration_metrics import InvalidPoseError, check_poses

SEGMENT_LENGTHS_M = (100.0, 200.0, 300.0, 400.0, 500.0, 600.0, 700.0, 800.0)
STEP_FRAMES = 10  # the devkit's step_size: a segment starts at every 10th frame, one a second at 10 Hz
MIN_SEGMENTS_PER_LENGTH = 3  # saveErrorPlots writes a length's mean only when `num > 2.5`

DEGREES_PER_RADIAN = {"devkit": 180.0 / np.pi, "kiss-icp": 180.0 / 3.14}
"""The devkit's stats.txt is in rad/m and the benchmark reports deg/m: the exact conversion. kiss-icp's `SeqError`
divides by 3.14, which reads every rotation drift 0.05 % high."""


class KittiDriftError(InvalidPoseError):
    """Trajectories the drift cannot be computed for: different lengths, or a path without a 100 m segment."""


@dataclass(frozen=True)
class LengthDrift:
    length_m: float
    segments: int
    translation_percent: float
    rotation_deg_per_m: float


@dataclass(frozen=True)
class KittiDrift:
    translation_percent: float  # mean over all segments of |translation error| / length, in percent
    rotation_deg_per_m: float  # mean over all segments of rotation error angle / length
    segments: int
    per_length: tuple[LengthDrift, ...]  # the lengths with at least MIN_SEGMENTS_PER_LENGTH segments, as plotted
    compat: str

    def summary(self) -> str:
        """The two drifts, then the breakdown by segment length, as the benchmark's tables list them."""
        lines = [
            f"KITTI drift ({self.compat}), {self.segments} segments of {SEGMENT_LENGTHS_M[0]:g}-"
            f"{SEGMENT_LENGTHS_M[-1]:g} m",
            f"translation_percent {self.translation_percent:.10g}",
            f"rotation_deg_per_m  {self.rotation_deg_per_m:.10g}",
        ]
        lines += [
            f"  {d.length_m:5g} m: {d.translation_percent:.6g} %, {d.rotation_deg_per_m:.6g} deg/m ({d.segments})"
            for d in self.per_length
        ]
        return "\n".join(lines)

    def as_json(self) -> dict:
        """The drifts under the names `traj kitti --json` prints, with the breakdown and the mode beside them."""
        return {
            "translation_percent": self.translation_percent,
            "rotation_deg_per_m": self.rotation_deg_per_m,
            "info": {
                "compat": self.compat,
                "segments": self.segments,
                "per_length": [vars(drift) for drift in self.per_length],
            },
        }


def trajectory_distances(poses: np.ndarray) -> np.ndarray:
    """The path length from frame 0 to each frame, summing the steps between consecutive positions
    (`trajectoryDistances`)."""
    steps = np.linalg.norm(np.diff(poses[:, :3, 3], axis=0), axis=1)
    return np.concatenate([[0.0], np.cumsum(steps)])


def last_frames(distances: np.ndarray, first_frames: np.ndarray, length: float) -> np.ndarray:
    """For each first frame, the first frame whose path length exceeds the first's by more than `length`, or -1
    (`lastFrameFromSegmentLength`). The distances never decrease, so that frame is where a strict search inserts
    the target."""
    last = np.searchsorted(distances, distances[first_frames] + length, side="right")
    return np.where(last < len(distances), last, -1)


def rotation_error(pose_error: np.ndarray) -> np.ndarray:
    """The angle of pose errors (..., 4, 4) in radians from the trace alone, clipped (`rotationError`).

    Not the atan2 of `registration_metrics.rotation_angle`: the poses are orthonormal only to the digits written
    (1e-7), which the two formulas read differently; on KITTI 00 ORB-SLAM2 the atan2 moves the rotation drift by
    2.7e-5 relative, more than the 1e-6 to which kiss-icp is matched.
    """
    trace = pose_error[..., 0, 0] + pose_error[..., 1, 1] + pose_error[..., 2, 2]
    return np.arccos(np.clip(0.5 * (trace - 1.0), -1.0, 1.0))


def translation_error(pose_error: np.ndarray) -> np.ndarray:
    """The length of the pose errors' translation (`translationError`)."""
    return np.linalg.norm(pose_error[..., :3, 3], axis=-1)


def kitti_drift(
    reference_poses: np.ndarray, estimated_poses: np.ndarray, *, compat: Literal["devkit", "kiss-icp"] = "devkit"
) -> KittiDrift:
    """The KITTI drift of `estimated_poses` against `reference_poses` (the ground truth, whose path sets the
    segments), both (N, 4, 4) in one frame each.

    compat="devkit" computes the devkit's definition in float64 (the devkit stores distances and errors in float);
    compat="kiss-icp" is kiss_icp.metrics.sequence_error: the same in double but with 3.14 for pi.
    """
    if compat not in DEGREES_PER_RADIAN:
        raise TrajectoryError(f"unknown compat {compat!r}: choose one of {', '.join(DEGREES_PER_RADIAN)}")
    reference = check_poses(reference_poses, "reference")
    estimate = check_poses(estimated_poses, "estimate")
    if reference.ndim != 3 or estimate.ndim != 3:
        raise KittiDriftError(f"expected (N, 4, 4) trajectories, got {reference.shape} and {estimate.shape}")
    if len(reference) != len(estimate):
        raise KittiDriftError(
            f"the reference has {len(reference)} poses and the estimate {len(estimate)}: the devkit evaluates one "
            "estimated pose per ground-truth frame"
        )
    distances = trajectory_distances(reference)
    firsts = np.arange(0, len(reference), STEP_FRAMES)
    columns = []
    for length in SEGMENT_LENGTHS_M:
        ends = last_frames(distances, firsts, length)
        found = ends >= 0
        columns.append((np.full(found.sum(), length), firsts[found], ends[found]))
    lengths, first, last = (np.concatenate(column) for column in zip(*columns, strict=True))
    if not len(lengths):
        raise KittiDriftError(
            f"the reference path is {distances[-1]:.1f} m long: no segment of {SEGMENT_LENGTHS_M[0]:g} m fits, so "
            "there is no segment to average (the devkit and kiss-icp divide by zero and report NaN)"
        )
    # Matrix::inv and Eigen's inverse() are general inverses: with rotations orthonormal to 1e-7 the transpose
    # would move the errors by more than the 1e-6 the comparison with kiss-icp allows.
    delta_reference = np.linalg.inv(reference[first]) @ reference[last]
    delta_estimate = np.linalg.inv(estimate[first]) @ estimate[last]
    pose_error = np.linalg.inv(delta_estimate) @ delta_reference
    t_err = translation_error(pose_error) / lengths
    r_err = rotation_error(pose_error) / lengths
    to_degrees = DEGREES_PER_RADIAN[compat]
    per_length = tuple(
        LengthDrift(length, int(mask.sum()), 100 * float(t_err[mask].mean()), to_degrees * float(r_err[mask].mean()))
        for length in SEGMENT_LENGTHS_M
        if (mask := lengths == length).sum() >= MIN_SEGMENTS_PER_LENGTH
    )
    return KittiDrift(100 * float(t_err.mean()), to_degrees * float(r_err.mean()), len(lengths), per_length, compat)
