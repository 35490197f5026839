"""The errors of trajectory metrics: each names the file and line, or the frame, a user can act on."""


class TrajectoryError(ValueError):
    """A trajectory, a pair of them or a metric's parameters cannot give the metric asked for."""


class TrajectoryFormatError(TrajectoryError):
    """A trajectory file is malformed; the message names the file and the line (1-based) and what was expected."""


class AssociationError(TrajectoryError):
    """Two trajectories cannot be paired pose by pose: no matching timestamps, or lengths that differ without
    timestamps; the message names both files."""


class DeltaError(TrajectoryError):
    """An RPE delta that selects no pair of poses, such as one longer than the path."""
