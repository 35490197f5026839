"""The one ICP loop: any front-end supplies pairs, any registered estimator solves for the pose."""

from dataclasses import dataclass, field

import numpy as np

from rigidbench import estimators

from .base import CorrespondenceError, Frontend, check_cloud, check_pose, int_option, pose_change, real_option

MIN_PAIRS = 3


@dataclass(frozen=True)
class Iteration:
    pairs: int
    residual: float  # RMS pair distance at the pose the pairs were found with
    rotation_change_deg: float
    translation_change: float
    pose: np.ndarray = field(repr=False)


@dataclass(frozen=True)
class AlignResult:
    transform: np.ndarray  # the 4x4 pose mapping source into target
    converged: bool
    history: list[Iteration]
    initial: np.ndarray = field(repr=False)  # the pose the loop started from (after any global registration)
    ignored: tuple[str, ...] = ()  # what the front-end supplied that the estimator cannot use

    @property
    def iterations(self) -> int:
        return len(self.history)

    def __repr__(self) -> str:
        # The dataclass repr printed every iteration's record; the last one says how the loop ended.
        last = self.history[-1] if self.history else None
        final = f", pairs={last.pairs}, residual={last.residual:.4g}" if last else ""
        ignored = f", ignored={self.ignored}" if self.ignored else ""
        return f"AlignResult(iterations={self.iterations}, converged={self.converged}{final}{ignored})"


def run_icp(
    source: np.ndarray,
    target: np.ndarray,
    frontend: Frontend,
    *,
    estimator: str = "dq",
    init: np.ndarray | None = None,
    max_iterations: int = 100,
    tolerance: float = 1e-5,
) -> AlignResult:
    """Iterate pairs -> estimate until the pose changes by less than `tolerance` (radians, and translation
    relative to the target's extent) or `max_iterations` pass. `init`, when given, must be a rigid 4x4 transform
    (see `check_pose`); bad input raises InvalidInputError before any work is done."""
    max_iterations = int_option("ICP", "max_iterations", max_iterations, 1)
    tolerance = real_option("ICP", "tolerance", tolerance, lambda v: v > 0, "a finite number > 0")
    init = check_pose(init) if init is not None else None
    source, target = check_cloud(source, "source"), check_cloud(target, "target")
    solver = estimators.get(estimator)
    frontend.prepare(source, target)
    pose = init if init is not None else frontend.initial_pose(solver)
    pose = np.eye(4) if pose is None else pose
    start, extent = pose.copy(), float(np.ptp(target, axis=0).max())
    history, converged, ignored = [], False, set()
    for iteration in range(max_iterations):
        pairs = frontend.pairs(pose)
        if len(pairs) < MIN_PAIRS:
            raise CorrespondenceError(
                f"iteration {iteration}: {frontend.name} found {len(pairs)} pair(s), and an estimate needs at least "
                f"{MIN_PAIRS}; the gate may be too tight or the start too far from the answer"
            )
        inputs = pairs.estimator_inputs(solver.supports_directions)
        if pairs.model_directions is not None and not solver.supports_directions:
            ignored.add("directions")
        # An estimator that cannot weight pairs runs unweighted; the result says so rather than fail.
        if not solver.supports_weights and np.ptp(inputs.pop("point_weights")) > 0:
            ignored.add("weights")
        new_pose = solver.estimate(**inputs)
        change = new_pose @ np.linalg.inv(pose)
        rotation, translation = pose_change(change)
        residual = float(np.sqrt(np.mean(pairs.distances**2))) if len(pairs.distances) else float("nan")
        history.append(Iteration(len(pairs), residual, rotation, translation, new_pose))
        pose = new_pose
        frontend.observe(change)
        if np.radians(rotation) < tolerance and translation < tolerance * extent:
            converged = True
            break
    return AlignResult(pose, converged, history, start, tuple(sorted(ignored)))
