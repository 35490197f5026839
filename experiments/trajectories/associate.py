"""Pose-by-pose pairing of a reference and an estimate: by nearest timestamp as evo 1.38.1's
`sync.associate_trajectories` with `SyncMethod.nearest_time` (evo/core/sync.py:113, its matching
`matching_time_indices` at :42), or, without timestamps (KITTI), frame by frame."""

import numpy as np

from .errors import AssociationError
from .io import Trajectory

MAX_DIFF = 0.01
"""evo's default: stamps further apart than this many seconds are no match (evo/core/sync.py:118)."""


def matching_indices(
    stamps_1: np.ndarray, stamps_2: np.ndarray, max_diff: float = MAX_DIFF, offset_2: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """For each stamp of `stamps_1` (in order), the nearest of the sorted `stamps_2` + `offset_2`, kept when at
    most `max_diff` away: the indices of the kept pairs in each. evo's rule (evo/core/sync.py:75-110), ties
    included: a stamp outside [first - max_diff, last + max_diff] of `stamps_2` is skipped; of the neighbours
    around its right insertion point (clamped to the last), the upper wins only when strictly nearer."""
    shifted = stamps_2 + offset_2
    inside = (stamps_1 >= shifted[0] - max_diff) & (stamps_1 <= shifted[-1] + max_diff)
    upper = np.minimum(np.searchsorted(shifted, stamps_1, side="right"), len(shifted) - 1)
    diff_upper = shifted[upper] - stamps_1
    diff_lower = np.where(upper > 0, stamps_1 - shifted[np.maximum(upper - 1, 0)], np.inf)
    take_upper = (diff_upper <= max_diff) & (diff_upper < diff_lower)
    take_lower = ~take_upper & (diff_lower <= max_diff) & (diff_lower <= diff_upper)
    kept = inside & (take_upper | take_lower)
    return np.flatnonzero(kept), np.where(take_upper, upper, upper - 1)[kept]


def associate(
    reference: Trajectory, estimate: Trajectory, max_diff: float = MAX_DIFF, offset: float = 0.0
) -> tuple[Trajectory, Trajectory]:
    """The poses of `reference` and `estimate` (its stamps shifted by `offset`) with matching timestamps, as
    evo's `associate_trajectories(reference, estimate, max_diff=, offset_2=)`: each pose of the trajectory with
    fewer poses (the estimate on a tie) is matched to the nearest stamp of the other."""
    second_longer = len(estimate) > len(reference)
    short, long = (reference, estimate) if second_longer else (estimate, reference)
    indices_short, indices_long = matching_indices(
        short.timestamps, long.timestamps, max_diff, offset if second_longer else -offset
    )
    if indices_short.size == 0:
        raise AssociationError(
            f"no matching timestamps between {reference.path} and {estimate.path} within {max_diff} s (time "
            f"offset {offset} s): the reference spans {_span(reference)}, the estimate {_span(estimate)}"
        )
    short, long = short.subset(indices_short), long.subset(indices_long)
    return (short, long) if second_longer else (long, short)


def _span(trajectory: Trajectory) -> str:
    return f"{trajectory.timestamps[0]:.6f} to {trajectory.timestamps[-1]:.6f} s"


def pair(
    reference: Trajectory, estimate: Trajectory, max_diff: float = MAX_DIFF, offset: float = 0.0
) -> tuple[Trajectory, Trajectory]:
    """The two trajectories pose by pose: associated by timestamp when both have them, else frame by frame, which
    needs as many poses in each (evo pairs KITTI files this way: they carry no time)."""
    if reference.timestamps is not None and estimate.timestamps is not None:
        return associate(reference, estimate, max_diff, offset)
    if len(reference) != len(estimate):
        raise AssociationError(
            f"{reference.path} has {len(reference)} poses and {estimate.path} has {len(estimate)}: without "
            "timestamps on both (a TUM file, or --times for a KITTI one) the poses pair frame by frame, so their "
            "numbers must be equal"
        )
    return reference, estimate
