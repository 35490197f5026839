"""The metrics of two trajectory files, as `rigidbench traj ape|rpe` computes them: read, pair, align, measure."""

from pathlib import Path

from . import ape_rpe, associate, io
from .alignment import DEFAULT_ESTIMATOR, align
from .ape_rpe import PoseError
from .associate import MAX_DIFF
from .errors import TrajectoryError
from .io import Trajectory

RELATION_NAMES = {
    "trans_part": "translation_part",
    "trans": "translation_part",
    "rot_part": "rotation_part",
    "angle_deg": "rotation_angle_deg",
    "angle_rad": "rotation_angle_rad",
    "full": "full_transformation",
    "point_distance": "point_distance",
}
"""evo's command-line names of the pose relations (evo/cli/common_ape_rpe.py:89), and `trans` for the first."""


def paired(
    reference: Path,
    estimate: Path,
    format: str,
    times: Path | None = None,
    max_diff: float = MAX_DIFF,
    offset: float = 0.0,
) -> tuple[Trajectory, Trajectory]:
    """The two files read and paired pose by pose; a KITTI times file, given, times the frames of both."""
    if times is not None and format != "kitti":
        raise TrajectoryError(f"{times}: a times file times KITTI poses; a {format} file carries its own timestamps")
    ref, est = io.read(reference, format), io.read(estimate, format)
    if times is not None:
        ref, est = io.with_times(ref, times), io.with_times(est, times)
    return associate.pair(ref, est, max_diff, offset)


def ape_of_files(
    reference: Path,
    estimate: Path,
    format: str,
    mode: str = "none",
    estimator: str = DEFAULT_ESTIMATOR,
    relation: str = "trans_part",
    times: Path | None = None,
    max_diff: float = MAX_DIFF,
    offset: float = 0.0,
) -> PoseError:
    """evo_ape REF EST: the APE of the estimate aligned in `mode` by `estimator`."""
    ref, est = paired(reference, estimate, format, times, max_diff, offset)
    aligned, alignment = align(ref, est, mode, estimator)
    return ape_rpe.ape(ref, aligned, alignment, RELATION_NAMES.get(relation, relation))


def rpe_of_files(
    reference: Path,
    estimate: Path,
    format: str,
    delta: float,
    unit: str = "frames",
    mode: str = "none",
    estimator: str = DEFAULT_ESTIMATOR,
    relation: str = "trans_part",
    all_pairs: bool = False,
    pairs_from_reference: bool = False,
    times: Path | None = None,
    max_diff: float = MAX_DIFF,
    offset: float = 0.0,
) -> PoseError:
    """evo_rpe REF EST: the RPE of the estimate aligned in `mode` by `estimator`, pairs a delta apart."""
    ref, est = paired(reference, estimate, format, times, max_diff, offset)
    aligned, alignment = align(ref, est, mode, estimator)
    return ape_rpe.rpe(
        ref, aligned, alignment, delta, unit, RELATION_NAMES.get(relation, relation), all_pairs, pairs_from_reference
    )
